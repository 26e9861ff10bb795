"""Repository functions: all reads and writes of the store go through here.

Every function takes a :class:`~sqlalchemy.orm.Session` first and works inside the caller's
transaction (``with factory.begin() as session:``), so the caller decides what is atomic. They
return frozen records, never ORM rows. Counts and effective verdicts are computed by queries
over one row per judgement, never kept by hand (STYLE.md 8).
"""

from __future__ import annotations

import copy
import functools
import logging
from collections.abc import Callable, Sequence
from typing import Any, TypeVar, cast

from sqlalchemy import ColumnElement, CursorResult, delete, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, aliased

from trainer.store.convert import (
    candidate_record,
    episode_record,
    labeler_record,
    run_record,
    verdict_record,
)
from trainer.store.models import (
    Base,
    CandidateRow,
    EpisodeRow,
    LabelerRow,
    RunRow,
    SelectionRow,
    VerdictRow,
    utcnow,
)
from trainer.store.records import (
    CandidateCreate,
    CandidateRecord,
    EpisodeRecord,
    LabelerRecord,
    RunRecord,
    VerdictCreate,
    VerdictRecord,
)
from trainer.types import (
    CandidateSource,
    EpisodeState,
    LabelerKind,
    RunState,
    SelectionReason,
    Verdict,
)

logger = logging.getLogger(__name__)

RowT = TypeVar("RowT", bound=Base)


class NotFoundError(LookupError):
    """The row a function was asked to change does not exist."""


class IdempotencyConflictError(ValueError):
    """An idempotency key was reused for a different judgement."""


class IdempotencyRaceError(RuntimeError):
    """Another transaction stored the same idempotency key after this one looked it up.

    Only on backends whose writers run concurrently (PostgreSQL): both transactions find no
    stored key, and the second insert fails on the key's unique constraint once the first
    commits. The transaction can no longer write: roll it back and run it again, and the
    retry finds the stored verdict.
    """


VERDICT_KEY_CONSTRAINT = "uq_verdicts_idempotency_key"


def _violates(error: IntegrityError, constraint: str, *, column: str) -> bool:
    """Whether ``error`` is a violation of ``constraint`` (a unique key on ``column``).

    PostgreSQL names the constraint; SQLite names only the column, as ``table.column``.
    """
    name = getattr(getattr(error.orig, "diag", None), "constraint_name", None)
    return name == constraint if name is not None else column in str(error.orig)


def add_in_savepoint(session: Session, row: Base) -> IntegrityError | None:
    """Add and flush ``row`` inside a savepoint; the database's refusal, if it refused it.

    For "look, then add" writes that a concurrent transaction may race. On PostgreSQL both
    can miss each other's row, and the second insert fails on the unique key when the first
    commits; any error aborts a PostgreSQL transaction, but rolling back to the savepoint
    keeps it usable, so the caller can look again (at READ COMMITTED it now sees the row).
    SQLite's writers are serialized (``BEGIN IMMEDIATE``), so there the race cannot happen.
    """
    try:
        # The row is added inside the savepoint: begin_nested() flushes pending rows first.
        with session.begin_nested():
            session.add(row)
            session.flush()
    except IntegrityError as error:
        return error
    return None


def get_or_add(
    session: Session, look: Callable[[], RowT | None], make: Callable[[], RowT]
) -> tuple[RowT, bool]:
    """The row ``look()`` finds, else ``make()`` added (:func:`add_in_savepoint`); and
    whether it was added. A concurrent transaction that adds it first wins: its row is
    returned, found by a second ``look()``; if even that finds none, the refusal is raised."""
    row = look()
    if row is not None:
        return row, False
    new = make()
    error = add_in_savepoint(session, new)
    if error is None:
        return new, True
    row = look()
    if row is None:
        raise error
    return row, False


def _require(session: Session, model: type[RowT], row_id: int) -> RowT:
    row = session.get(model, row_id)
    if row is None:
        raise NotFoundError(f"{model.__tablename__} id {row_id} does not exist")
    return row


# --- runs ---------------------------------------------------------------------------------


def create_run(
    session: Session, *, task: str, seed: int, config: dict[str, Any], artifacts_dir: str
) -> RunRecord:
    """Add a run in state ``created``."""
    row = RunRow(
        task=task,
        seed=seed,
        config=copy.deepcopy(config),
        state=RunState.CREATED,
        artifacts_dir=str(artifacts_dir),
    )
    session.add(row)
    session.flush()
    logger.info("created run %d (task %s, seed %d)", row.id, task, seed)
    return run_record(row)


def get_run(session: Session, run_id: int) -> RunRecord | None:
    """The run with this id, or None."""
    row = session.get(RunRow, run_id)
    return None if row is None else run_record(row)


def list_runs(session: Session) -> list[RunRecord]:
    """All runs, oldest first."""
    rows = session.scalars(select(RunRow).order_by(RunRow.id))
    return [run_record(row) for row in rows]


def set_run_state(session: Session, run_id: int, state: RunState) -> RunRecord:
    """Move a run to ``state``.

    Raises:
        NotFoundError: No run has this id.
    """
    row = _require(session, RunRow, run_id)
    row.state = RunState(state)
    row.updated_at = utcnow()
    session.flush()
    return run_record(row)


# --- episodes -----------------------------------------------------------------------------


def create_episode(
    session: Session, run_id: int, index: int, *, state: EpisodeState
) -> EpisodeRecord:
    """Add episode ``index`` to a run; a duplicate index raises ``IntegrityError``."""
    row = EpisodeRow(run_id=run_id, index=index, state=EpisodeState(state))
    if row.state is EpisodeState.SELECTED:
        row.finished_at = utcnow()
    session.add(row)
    session.flush()
    return episode_record(row)


def get_episode(session: Session, run_id: int, index: int) -> EpisodeRecord | None:
    """Episode ``index`` of a run, or None."""
    row = session.scalar(
        select(EpisodeRow).where(EpisodeRow.run_id == run_id, EpisodeRow.index == index)
    )
    return None if row is None else episode_record(row)


def get_episode_by_id(session: Session, episode_id: int) -> EpisodeRecord | None:
    """The episode with this id, or None."""
    row = session.get(EpisodeRow, episode_id)
    return None if row is None else episode_record(row)


def list_episodes(session: Session, run_id: int) -> list[EpisodeRecord]:
    """The episodes of a run, by index."""
    rows = session.scalars(
        select(EpisodeRow).where(EpisodeRow.run_id == run_id).order_by(EpisodeRow.index)
    )
    return [episode_record(row) for row in rows]


def set_episode_state(
    session: Session,
    episode_id: int,
    state: EpisodeState,
    *,
    stats: dict[str, Any] | None = None,
    checkpoint_path: str | None = None,
) -> EpisodeRecord:
    """Move an episode to ``state``; stats and checkpoint are overwritten only when given.

    Reaching ``selected`` sets ``finished_at``.

    Raises:
        NotFoundError: No episode has this id.
    """
    row = _require(session, EpisodeRow, episode_id)
    row.state = EpisodeState(state)
    if stats is not None:
        row.stats = copy.deepcopy(stats)
    if checkpoint_path is not None:
        row.checkpoint_path = str(checkpoint_path)
    if row.state is EpisodeState.SELECTED:
        row.finished_at = utcnow()
    session.flush()
    return episode_record(row)


def last_selected_episode(session: Session, run_id: int) -> EpisodeRecord | None:
    """The run's highest-index episode in state ``selected`` (where a resume starts from)."""
    row = session.scalar(
        select(EpisodeRow)
        .where(EpisodeRow.run_id == run_id, EpisodeRow.state == EpisodeState.SELECTED)
        .order_by(EpisodeRow.index.desc())
        .limit(1)
    )
    return None if row is None else episode_record(row)


# --- candidates ---------------------------------------------------------------------------


def add_candidates(
    session: Session, episode_id: int, candidates: Sequence[CandidateCreate]
) -> list[CandidateRecord]:
    """Add a batch of candidates to an episode, in the caller's transaction.

    If any row is refused (e.g. a duplicate index), ``IntegrityError`` propagates and the
    caller's transaction rolls back, so the batch appears whole or not at all.
    """
    rows = [
        CandidateRow(
            episode_id=episode_id,
            index=c.index,
            source=CandidateSource(c.source),
            traj_path=c.traj_path,
            length=c.length,
            true_basic_cost=float(c.true_basic_cost),
            true_target_cost=float(c.true_target_cost),
            learned_cost=None if c.learned_cost is None else float(c.learned_cost),
            clip_path=c.clip_path,
            poster_path=c.poster_path,
        )
        for c in candidates
    ]
    session.add_all(rows)
    session.flush()
    return [candidate_record(row) for row in rows]


def delete_episode_candidates(session: Session, episode_id: int) -> int:
    """Delete an episode's candidates with their verdicts and selections; return the count.

    For an episode being redone after a crash. Deletes explicitly rather than relying on
    ``ON DELETE CASCADE``, so it does not depend on the backend enforcing foreign keys.
    """
    candidate_ids = select(CandidateRow.id).where(CandidateRow.episode_id == episode_id)
    session.execute(delete(VerdictRow).where(VerdictRow.candidate_id.in_(candidate_ids)))
    session.execute(
        delete(SelectionRow).where(
            (SelectionRow.candidate_id.in_(candidate_ids)) | (SelectionRow.episode_id == episode_id)
        )
    )
    result = session.execute(delete(CandidateRow).where(CandidateRow.episode_id == episode_id))
    count = int(cast(CursorResult[Any], result).rowcount)
    # Bulk deletes bypass the identity map; drop stale objects of this session.
    session.expire_all()
    logger.info("deleted %d candidates of episode %d", count, episode_id)
    return count


def get_candidate(session: Session, candidate_id: int) -> CandidateRecord | None:
    """The candidate with this id, or None."""
    row = session.get(CandidateRow, candidate_id)
    return None if row is None else candidate_record(row)


def list_candidates(session: Session, episode_id: int) -> list[CandidateRecord]:
    """The candidates of an episode, by index."""
    rows = session.scalars(
        select(CandidateRow)
        .where(CandidateRow.episode_id == episode_id)
        .order_by(CandidateRow.index)
    )
    return [candidate_record(row) for row in rows]


def set_candidate_clip(
    session: Session, candidate_id: int, *, clip_path: str, poster_path: str
) -> CandidateRecord:
    """Record the rendered clip and poster frame of a candidate.

    Raises:
        NotFoundError: No candidate has this id.
    """
    row = _require(session, CandidateRow, candidate_id)
    row.clip_path = str(clip_path)
    row.poster_path = str(poster_path)
    session.flush()
    return candidate_record(row)


# --- labelers and verdicts ----------------------------------------------------------------


def get_or_create_labeler(
    session: Session, name: str, *, kind: LabelerKind, role: str = "labeler"
) -> LabelerRecord:
    """The labeler called ``name``, added with ``kind`` and ``role`` if there is none.

    An existing labeler is returned as stored, even if ``kind`` or ``role`` differ.
    """
    row, added = get_or_add(
        session,
        lambda: session.scalar(select(LabelerRow).where(LabelerRow.name == name)),
        lambda: LabelerRow(name=name, kind=LabelerKind(kind), role=role),
    )
    if added:
        logger.info("created labeler %d (%s, %s, %s)", row.id, name, kind, role)
        return labeler_record(row)
    if row.kind != kind or row.role != role:
        logger.warning(
            "labeler %s exists as %s/%s, not %s/%s", name, row.kind, row.role, kind, role
        )
    return labeler_record(row)


def get_labeler(session: Session, labeler_id: int) -> LabelerRecord | None:
    """The labeler with this id, or None."""
    row = session.get(LabelerRow, labeler_id)
    return None if row is None else labeler_record(row)


def add_verdicts(
    session: Session, verdicts: Sequence[VerdictCreate], *, keys_looked_up: bool = False
) -> list[VerdictRecord]:
    """Store judgements, one row each, in the caller's transaction; return them in order.

    A verdict whose idempotency key is already stored (earlier, or earlier in this batch) is
    not added again: the stored row is returned in its place, so a client may retry safely.
    ``keys_looked_up`` says the caller has already found none of the keys stored, in this
    transaction (the verdict route, which answers replays itself): the lookup is skipped,
    and a key stored meanwhile still fails on its UNIQUE constraint.

    Raises:
        IdempotencyConflictError: A stored key belongs to a different judgement.
        IdempotencyRaceError: A concurrent transaction stored one of the keys first (not on
            SQLite): roll back and retry.
        IntegrityError: From the database, e.g. an unknown candidate or labeler.
    """
    keys = {v.idempotency_key for v in verdicts if v.idempotency_key is not None}
    by_key: dict[str, VerdictRow] = {}
    if keys and not keys_looked_up:
        stored = session.scalars(select(VerdictRow).where(VerdictRow.idempotency_key.in_(keys)))
        by_key = {row.idempotency_key: row for row in stored if row.idempotency_key}
    rows: list[VerdictRow] = []
    for v in verdicts:
        row = by_key.get(v.idempotency_key) if v.idempotency_key is not None else None
        if row is not None:
            if (row.candidate_id, row.labeler_id, Verdict(row.verdict)) != (
                v.candidate_id,
                v.labeler_id,
                Verdict(v.verdict),
            ):
                raise IdempotencyConflictError(
                    f"idempotency key {v.idempotency_key!r} is stored for another verdict"
                )
            rows.append(row)
            continue
        row = VerdictRow(
            candidate_id=v.candidate_id,
            labeler_id=v.labeler_id,
            verdict=Verdict(v.verdict),
            response_ms=v.response_ms,
            idempotency_key=v.idempotency_key,
        )
        session.add(row)
        if v.idempotency_key is not None:
            by_key[v.idempotency_key] = row
        rows.append(row)
    try:
        session.flush()
    except IntegrityError as error:
        if keys and _violates(error, VERDICT_KEY_CONSTRAINT, column="verdicts.idempotency_key"):
            raise IdempotencyRaceError(
                "a concurrent request stored one of these idempotency keys first; retry"
            ) from error
        raise
    return [verdict_record(row) for row in rows]


@functools.cache  # one immutable expression, built once instead of on every query
def is_latest_verdict() -> ColumnElement[bool]:
    """``VerdictRow`` is its labeler's latest verdict on its candidate: no later row exists.

    One covering seek in ``ix_verdicts_candidate_labeler`` per row; grouping an episode's
    verdicts by (candidate, labeler) for their latest ids made SQLite sort them in a temporary
    B-tree (EXPLAIN QUERY PLAN), which was the slower plan.
    """
    later = aliased(VerdictRow)
    return ~(
        select(later.id)  # the rowid: the index covers the seek
        .where(
            later.candidate_id == VerdictRow.candidate_id,
            later.labeler_id == VerdictRow.labeler_id,
            later.id > VerdictRow.id,
        )
        .exists()
    )


def effective_verdicts(session: Session, episode_id: int) -> dict[int, dict[int, Verdict]]:
    """Each labeler's latest verdict on each candidate of an episode.

    Returns:
        ``candidate_id -> {labeler_id -> verdict}``; candidates with no verdict are absent.
    """
    rows = session.execute(
        select(VerdictRow.candidate_id, VerdictRow.labeler_id, VerdictRow.verdict)
        .join(CandidateRow, CandidateRow.id == VerdictRow.candidate_id)
        .where(CandidateRow.episode_id == episode_id, is_latest_verdict())
    )
    result: dict[int, dict[int, Verdict]] = {}
    for candidate_id, labeler_id, verdict in rows:
        result.setdefault(candidate_id, {})[labeler_id] = Verdict(verdict)
    return result


def count_verdicts(session: Session, episode_id: int) -> dict[Verdict, int]:
    """How many effective verdicts of each kind an episode has (every kind present, maybe 0)."""
    rows = session.execute(
        select(VerdictRow.verdict, func.count())
        .join(CandidateRow, CandidateRow.id == VerdictRow.candidate_id)
        .where(CandidateRow.episode_id == episode_id, is_latest_verdict())
        .group_by(VerdictRow.verdict)
    )
    counts = dict.fromkeys(Verdict, 0)
    for verdict, count in rows:
        counts[Verdict(verdict)] = int(count)
    return counts


# --- selections ---------------------------------------------------------------------------


def record_selection(
    session: Session, episode_id: int, members: Sequence[tuple[int, SelectionReason]]
) -> None:
    """Record ``(candidate_id, reason)`` pairs as members of the episode's selected set."""
    session.add_all(
        SelectionRow(episode_id=episode_id, candidate_id=candidate_id, reason=SelectionReason(r))
        for candidate_id, r in members
    )
    session.flush()


def selected_candidates(
    session: Session, episode_id: int
) -> list[tuple[CandidateRecord, SelectionReason]]:
    """The members of an episode's selected set with the reason for each, by candidate index.

    Members from other episodes (if any) sort by their episode's index first.
    """
    rows = session.execute(
        select(CandidateRow, SelectionRow.reason)
        .join(SelectionRow, SelectionRow.candidate_id == CandidateRow.id)
        .join(EpisodeRow, EpisodeRow.id == CandidateRow.episode_id)
        .where(SelectionRow.episode_id == episode_id)
        .order_by(EpisodeRow.index, CandidateRow.index)
    )
    return [(candidate_record(row), SelectionReason(reason)) for row, reason in rows]
