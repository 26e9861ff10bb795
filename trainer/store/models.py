"""Declarative ORM models: the schema of the store.

Constraints (unique, foreign keys, NOT NULL, cheap checks) live here, in the schema, so that
a bad row is refused by the database whichever process writes it (STYLE.md 8). Enums are
stored as their string values, with a CHECK constraint listing the allowed ones.
"""

from __future__ import annotations

import enum
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    CheckConstraint,
    DateTime,
    Dialect,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy import Enum as SAEnum
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from trainer.types import (
    CandidateSource,
    EpisodeState,
    LabelerKind,
    RunState,
    SelectionReason,
    Verdict,
)

# Named constraints, so that migrations and PostgreSQL error messages can refer to them.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

LABELER_ROLES = ("admin", "labeler")
ENUM_LENGTH = 32

# Keys (and seeds) are 64-bit on every backend, as the API's ids are: BIGINT on PostgreSQL,
# whose INTEGER is 32-bit and fails a lookup of a larger id with "integer out of range".
# SQLite keeps INTEGER, which is 64-bit there and makes a primary key the rowid.
ID = BigInteger().with_variant(Integer(), "sqlite")


def utcnow() -> datetime:
    """The current time, timezone-aware, in UTC."""
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend.

    SQLite has no time zone type and hands back naive datetimes; values are stored in UTC and
    tagged as UTC on the way out. Naive datetimes are refused on the way in.
    """

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}: pass a timezone-aware one")
        value = value.astimezone(UTC)
        # SQLite stores the text as is; drop the offset so that stored values sort as text.
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


def enum_column(enum_cls: type[enum.Enum], name: str) -> SAEnum:
    """A column type storing ``enum_cls`` by value, as VARCHAR plus a CHECK constraint."""
    if any(len(str(member.value)) > ENUM_LENGTH for member in enum_cls):
        raise ValueError(f"a value of {enum_cls.__name__} is longer than {ENUM_LENGTH}")
    return SAEnum(
        enum_cls,
        name=name,
        native_enum=False,
        create_constraint=True,
        validate_strings=True,
        # Room for values added later, so a new member needs no column change on PostgreSQL.
        length=ENUM_LENGTH,
        values_callable=lambda members: [str(member.value) for member in members],
    )


class Base(DeclarativeBase):
    """Declarative base; its ``metadata`` holds every table of the store."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map: dict[Any, Any] = {datetime: UTCDateTime()}  # noqa: RUF012


class RunRow(Base):
    """One training run of one task with one seed and a frozen config."""

    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    task: Mapped[str] = mapped_column(String(200))
    seed: Mapped[int] = mapped_column(ID)
    # The frozen config the worker ran with, as JSON (STYLE.md 5).
    config: Mapped[dict[str, Any]] = mapped_column(JSON)
    state: Mapped[RunState] = mapped_column(enum_column(RunState, "run_state"))
    artifacts_dir: Mapped[str] = mapped_column(String(1000))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    __table_args__ = (CheckConstraint("task <> ''", name="task_not_empty"),)


class EpisodeRow(Base):
    """Episode ``index`` of a run; index 0 holds the demonstrations ``B_0``."""

    __tablename__ = "episodes"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    run_id: Mapped[int] = mapped_column(ID, ForeignKey("runs.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    state: Mapped[EpisodeState] = mapped_column(enum_column(EpisodeState, "episode_state"))
    stats: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    checkpoint_path: Mapped[str | None] = mapped_column(String(1000))
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None] = mapped_column()

    __table_args__ = (
        UniqueConstraint("run_id", "index"),
        CheckConstraint('"index" >= 0', name="index_non_negative"),
    )


class CandidateRow(Base):
    """One trajectory of an episode: a demonstration or a sample of the policy."""

    __tablename__ = "candidates"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    episode_id: Mapped[int] = mapped_column(ID, ForeignKey("episodes.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    source: Mapped[CandidateSource] = mapped_column(enum_column(CandidateSource, "source"))
    # Path of the trajectory .npz, relative to the run's artifacts_dir.
    traj_path: Mapped[str] = mapped_column(String(1000))
    length: Mapped[int] = mapped_column(Integer)
    # True returns: for evaluation and the emulator only, never for the learner.
    true_basic_cost: Mapped[float] = mapped_column(Float)
    true_target_cost: Mapped[float] = mapped_column(Float)
    # C_theta(tau) = sum_t c_theta(s_t, a_t), when computed.
    learned_cost: Mapped[float | None] = mapped_column(Float)
    clip_path: Mapped[str | None] = mapped_column(String(1000))
    poster_path: Mapped[str | None] = mapped_column(String(1000))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    __table_args__ = (
        UniqueConstraint("episode_id", "index"),
        CheckConstraint('"index" >= 0', name="index_non_negative"),
        CheckConstraint("length >= 0", name="length_non_negative"),
        CheckConstraint("traj_path <> ''", name="traj_path_not_empty"),
        # Ids of a thrown-away batch are never reused (SQLite reuses the highest rowid
        # otherwise), so a late verdict on one cannot land on a candidate of the redone batch.
        {"sqlite_autoincrement": True},
    )


class LabelerRow(Base):
    """Someone (or something) that gives verdicts: a person or the emulator."""

    __tablename__ = "labelers"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    kind: Mapped[LabelerKind] = mapped_column(enum_column(LabelerKind, "labeler_kind"))
    role: Mapped[str] = mapped_column(String(20))
    token_hash: Mapped[str | None] = mapped_column(String(200), unique=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column()

    __table_args__ = (
        CheckConstraint(
            "role IN (" + ", ".join(f"'{role}'" for role in LABELER_ROLES) + ")", name="role"
        ),
        CheckConstraint("name <> ''", name="name_not_empty"),
    )


class VerdictRow(Base):
    """One judgement of one labeler on one candidate.

    A labeler changing their mind adds a row; their effective verdict is their latest row
    (highest id). Rows are never updated, so every judgement is kept (STYLE.md 8).
    """

    __tablename__ = "verdicts"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    candidate_id: Mapped[int] = mapped_column(ID, ForeignKey("candidates.id", ondelete="CASCADE"))
    # RESTRICT: a labeler with verdicts is revoked, never deleted.
    labeler_id: Mapped[int] = mapped_column(ID, ForeignKey("labelers.id", ondelete="RESTRICT"))
    verdict: Mapped[Verdict] = mapped_column(enum_column(Verdict, "verdict"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    response_ms: Mapped[float | None] = mapped_column(Float)
    idempotency_key: Mapped[str | None] = mapped_column(String(200), unique=True)

    __table_args__ = (
        Index("ix_verdicts_candidate_labeler", "candidate_id", "labeler_id"),
        CheckConstraint("response_ms IS NULL OR response_ms >= 0", name="response_ms"),
    )


class SelectionRow(Base):
    """Membership of a candidate in the selected set ``B_i`` of an episode."""

    __tablename__ = "selections"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    episode_id: Mapped[int] = mapped_column(ID, ForeignKey("episodes.id", ondelete="CASCADE"))
    candidate_id: Mapped[int] = mapped_column(
        ID, ForeignKey("candidates.id", ondelete="CASCADE"), index=True
    )
    reason: Mapped[SelectionReason] = mapped_column(
        enum_column(SelectionReason, "selection_reason")
    )

    __table_args__ = (UniqueConstraint("episode_id", "candidate_id"),)


class RunGrantRow(Base):
    """A labeler may see and judge the candidates of a run (admins see every run)."""

    __tablename__ = "run_grants"

    id: Mapped[int] = mapped_column(ID, primary_key=True)
    run_id: Mapped[int] = mapped_column(ID, ForeignKey("runs.id", ondelete="CASCADE"))
    labeler_id: Mapped[int] = mapped_column(ID, ForeignKey("labelers.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    __table_args__ = (UniqueConstraint("run_id", "labeler_id"),)


class RunLabelingRow(Base):
    """How people label a run: how many labelers each candidate needs before it is judged.

    A table of its own, so that a store made before it existed gains it without a migration;
    a run without a row needs one labeler per candidate.
    """

    __tablename__ = "run_labeling"

    run_id: Mapped[int] = mapped_column(
        ID, ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True
    )
    labelers_per_candidate: Mapped[int] = mapped_column(Integer)

    __table_args__ = (
        CheckConstraint("labelers_per_candidate >= 1", name="labelers_per_candidate_positive"),
    )


class EpisodeClosureRow(Base):
    """An admin closed an episode: the worker goes on with the verdicts it has."""

    __tablename__ = "episode_closures"

    episode_id: Mapped[int] = mapped_column(
        ID, ForeignKey("episodes.id", ondelete="CASCADE"), primary_key=True
    )
    closed_by: Mapped[int | None] = mapped_column(
        ID, ForeignKey("labelers.id", ondelete="SET NULL")
    )
    closed_at: Mapped[datetime] = mapped_column(default=utcnow)
