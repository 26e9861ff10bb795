"""Repository functions for labelers' tokens and their grants on runs.

Tokens are never stored: only their SHA-256 hash is (see ``token_hash`` in the server), so a
copy of the store gives no one access. A revoked labeler keeps its rows and verdicts.
"""

from __future__ import annotations

import logging

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from trainer.store.convert import labeler_record
from trainer.store.models import LABELER_ROLES, LabelerRow, RunGrantRow, RunRow, utcnow
from trainer.store.records import LabelerRecord
from trainer.store.repository import NotFoundError, add_in_savepoint, get_or_add
from trainer.types import LabelerKind

logger = logging.getLogger(__name__)


class NameTakenError(ValueError):
    """Another labeler already has this name."""


def create_labeler(
    session: Session,
    name: str,
    *,
    role: str,
    token_hash: str,
    kind: LabelerKind = LabelerKind.HUMAN,
) -> LabelerRecord:
    """Add a labeler who signs in with the token whose hash is ``token_hash``.

    Raises:
        NameTakenError: A labeler called ``name`` exists.
        ValueError: ``role`` is not one of ``LABELER_ROLES``.
    """
    if role not in LABELER_ROLES:
        raise ValueError(f"role must be one of {', '.join(LABELER_ROLES)}, got {role!r}")
    if session.scalar(select(LabelerRow.id).where(LabelerRow.name == name)) is not None:
        raise NameTakenError(f"a labeler called {name!r} exists")
    row = LabelerRow(name=name, kind=LabelerKind(kind), role=role, token_hash=token_hash)
    # A concurrent transaction may take the name after the look above (on PostgreSQL).
    if add_in_savepoint(session, row) is not None:
        raise NameTakenError(f"a labeler called {name!r} exists")
    logger.info("created %s %d (%s)", role, row.id, name)
    return labeler_record(row)


def labeler_by_token_hash(session: Session, token_hash: str) -> LabelerRecord | None:
    """The labeler whose live (not revoked) token has this hash, or None."""
    row = session.scalar(
        select(LabelerRow).where(
            LabelerRow.token_hash == token_hash, LabelerRow.revoked_at.is_(None)
        )
    )
    return None if row is None else labeler_record(row)


def list_labelers(session: Session) -> list[LabelerRecord]:
    """Every labeler, revoked ones included, oldest first."""
    return [labeler_record(r) for r in session.scalars(select(LabelerRow).order_by(LabelerRow.id))]


def count_admins(session: Session) -> int:
    """How many admins have a live token."""
    return int(
        session.scalar(
            select(func.count())
            .select_from(LabelerRow)
            .where(LabelerRow.role == "admin", LabelerRow.revoked_at.is_(None))
        )
        or 0
    )


def set_token_hash(session: Session, labeler_id: int, token_hash: str) -> LabelerRecord:
    """Give a labeler a new token (the old one stops working); un-revokes it.

    Raises:
        NotFoundError: No labeler has this id.
    """
    row = session.get(LabelerRow, labeler_id)
    if row is None:
        raise NotFoundError(f"labelers id {labeler_id} does not exist")
    row.token_hash = token_hash
    row.revoked_at = None
    session.flush()
    return labeler_record(row)


def revoke_labeler(session: Session, labeler_id: int) -> LabelerRecord:
    """Revoke a labeler's token; its verdicts stay.

    Raises:
        NotFoundError: No labeler has this id.
    """
    row = session.get(LabelerRow, labeler_id)
    if row is None:
        raise NotFoundError(f"labelers id {labeler_id} does not exist")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    row.token_hash = None
    session.flush()
    return labeler_record(row)


def grant_run(session: Session, labeler_id: int, run_id: int) -> None:
    """Let a labeler see and judge a run (granting twice is a no-op).

    Raises:
        NotFoundError: No such labeler or run.
    """
    if session.get(LabelerRow, labeler_id) is None:
        raise NotFoundError(f"labelers id {labeler_id} does not exist")
    if session.get(RunRow, run_id) is None:
        raise NotFoundError(f"runs id {run_id} does not exist")
    get_or_add(
        session,
        lambda: session.scalar(
            select(RunGrantRow).where(
                RunGrantRow.labeler_id == labeler_id, RunGrantRow.run_id == run_id
            )
        ),
        lambda: RunGrantRow(labeler_id=labeler_id, run_id=run_id),
    )


def revoke_grant(session: Session, labeler_id: int, run_id: int) -> bool:
    """Take a run away from a labeler; returns whether there was a grant."""
    result = session.execute(
        delete(RunGrantRow).where(
            RunGrantRow.labeler_id == labeler_id, RunGrantRow.run_id == run_id
        )
    )
    return bool(result.rowcount)  # type: ignore[attr-defined]


def granted_run_ids(session: Session, labeler_id: int) -> set[int]:
    """The ids of the runs granted to a labeler."""
    rows = session.scalars(select(RunGrantRow.run_id).where(RunGrantRow.labeler_id == labeler_id))
    return set(rows)


def has_grant(session: Session, labeler_id: int, run_id: int) -> bool:
    """Whether a run is granted to a labeler."""
    return (
        session.scalar(
            select(RunGrantRow.id).where(
                RunGrantRow.labeler_id == labeler_id, RunGrantRow.run_id == run_id
            )
        )
        is not None
    )
