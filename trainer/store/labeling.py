"""Repository functions for people labeling a run: required labelers, closing, progress.

Counts come from queries over one row per judgement (STYLE.md 8): a candidate's verdict is
the majority of its labelers' effective (latest) verdicts, a tie rejecting (``majority``,
the one rule the worker selects by as well).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import case, func, select
from sqlalchemy.orm import Session

from trainer.emulator import max_rejections
from trainer.store.convert import candidate_record, verdict_record
from trainer.store.models import (
    CandidateRow,
    EpisodeClosureRow,
    EpisodeRow,
    LabelerRow,
    RunLabelingRow,
    SelectionRow,
    VerdictRow,
    utcnow,
)
from trainer.store.records import CandidateRecord, VerdictRecord
from trainer.store.repository import (
    NotFoundError,
    effective_verdicts,
    get_or_add,
    is_latest_verdict,
)
from trainer.types import CandidateSource, EpisodeState, SelectionReason, Verdict

DEFAULT_LABELERS_PER_CANDIDATE = 1


@dataclass(frozen=True)
class LabelingStatus:
    """Where the labeling of one episode's batch stands.

    Attributes:
        candidates: Size ``K`` of the batch.
        judged: Candidates with at least ``required`` effective verdicts.
        accepted: Candidates whose verdict (the majority of their labelers') is accept.
        rejected: Candidates whose verdict is reject; at most ``max_rejections``.
        required: Labelers each candidate needs (a run setting).
        closed: An admin closed the episode.
    """

    candidates: int
    judged: int
    accepted: int
    rejected: int
    max_rejections: int
    required: int
    closed: bool

    @property
    def complete(self) -> bool:
        """Every candidate has its verdicts (an empty batch never completes)."""
        return self.candidates > 0 and self.judged == self.candidates


@dataclass(frozen=True)
class VerdictEntry:
    """One stored judgement with where it belongs, for exports and histories."""

    verdict: VerdictRecord
    labeler_name: str
    episode_index: int
    candidate_index: int


def majority(verdicts: Mapping[int, Verdict]) -> Verdict | None:
    """The verdict of a candidate from its labelers': majority, a tie rejects, none is None."""
    if not verdicts:
        return None
    rejects = sum(v is Verdict.REJECT for v in verdicts.values())
    return Verdict.REJECT if 2 * rejects >= len(verdicts) else Verdict.ACCEPT


def set_labelers_per_candidate(session: Session, run_id: int, count: int) -> None:
    """How many labelers each candidate of the run needs (>= 1)."""
    if count < 1:
        raise ValueError(f"labelers_per_candidate must be >= 1, got {count}")
    row, added = get_or_add(
        session,
        lambda: session.get(RunLabelingRow, run_id),
        lambda: RunLabelingRow(run_id=run_id, labelers_per_candidate=count),
    )
    if not added:
        row.labelers_per_candidate = count
        session.flush()


def labelers_per_candidate(session: Session, run_id: int) -> int:
    """The run's setting, or 1 for a run that has none."""
    row = session.get(RunLabelingRow, run_id)
    return DEFAULT_LABELERS_PER_CANDIDATE if row is None else row.labelers_per_candidate


def _batch_started(session: Session, episode_id: int) -> datetime | None:
    return session.scalar(
        select(func.min(CandidateRow.created_at)).where(CandidateRow.episode_id == episode_id)
    )


def close_episode(session: Session, episode_id: int, *, closed_by: int | None) -> None:
    """Close an episode's labeling: the worker goes on with the verdicts given so far.

    Raises:
        NotFoundError: No episode has this id.
    """
    if session.get(EpisodeRow, episode_id) is None:
        raise NotFoundError(f"episodes id {episode_id} does not exist")
    row, added = get_or_add(
        session,
        lambda: session.get(EpisodeClosureRow, episode_id),
        lambda: EpisodeClosureRow(episode_id=episode_id, closed_by=closed_by),
    )
    if not added:
        # A closure of an earlier, thrown-away batch of this episode, or a concurrent one.
        row.closed_by = closed_by
        row.closed_at = utcnow()
        session.flush()


def is_closed(session: Session, episode_id: int) -> bool:
    """Whether the episode's current batch was closed.

    A worker that redoes an interrupted episode adds a new batch under the same episode id; a
    closure older than the batch belongs to the batch thrown away and does not count.
    """
    closed_at = session.scalar(
        select(EpisodeClosureRow.closed_at).where(EpisodeClosureRow.episode_id == episode_id)
    )
    return _closes_current_batch(session, episode_id, closed_at)


def _closes_current_batch(session: Session, episode_id: int, closed_at: datetime | None) -> bool:
    """A closure at ``closed_at`` (None: none) closes the episode's current batch."""
    if closed_at is None:
        return False
    started = _batch_started(session, episode_id)
    return started is not None and closed_at >= started


def generated_candidate_ids(session: Session, episode_id: int) -> list[int]:
    """The ids of the candidates of an episode that are shown for verdicts, by index."""
    return list(
        session.scalars(
            select(CandidateRow.id)
            .where(
                CandidateRow.episode_id == episode_id,
                CandidateRow.source == CandidateSource.GENERATED,
            )
            .order_by(CandidateRow.index)
        )
    )


def labeling_status(
    session: Session,
    episode_id: int,
    *,
    required: int,
    changes: Mapping[tuple[int, int], Verdict] | None = None,
) -> LabelingStatus:
    """Progress of an episode's labeling, optionally as if ``changes`` were stored.

    Args:
        required: Labelers each candidate needs.
        changes: ``(candidate_id, labeler_id) -> verdict`` to apply on top of the stored
            effective verdicts, to check a request before storing it.
    """
    ids = generated_candidate_ids(session, episode_id)
    given = effective_verdicts(session, episode_id)
    for (candidate_id, labeler_id), verdict in (changes or {}).items():
        given.setdefault(candidate_id, {})[labeler_id] = verdict
    verdicts = [majority(given.get(i, {})) for i in ids]
    return LabelingStatus(
        candidates=len(ids),
        judged=sum(len(given.get(i, {})) >= required for i in ids),
        accepted=sum(v is Verdict.ACCEPT for v in verdicts),
        rejected=sum(v is Verdict.REJECT for v in verdicts),
        max_rejections=max_rejections(len(ids)),
        required=required,
        closed=is_closed(session, episode_id),
    )


def rejections_after(
    session: Session, episode_id: int, changes: Mapping[tuple[int, int], Verdict]
) -> tuple[int, int]:
    """``(candidates, rejected)`` of an episode's batch as if ``changes`` were stored.

    The same count as ``labeling_status(...).rejected``, for the verdict route's check of
    each request: the candidates that ``changes`` leaves alone are counted in one query
    (a correlated tally per candidate), and only the changed ones' effective verdicts are read.
    """
    changed = {candidate_id for candidate_id, _ in changes}
    tally = (
        select(
            (func.count() > 0)
            & (
                2 * func.sum(case((VerdictRow.verdict == Verdict.REJECT, 1), else_=0))
                >= func.count()
            )
        )
        .where(VerdictRow.candidate_id == CandidateRow.id, is_latest_verdict())
        .correlate(CandidateRow)
        .scalar_subquery()
    )
    generated = (
        CandidateRow.episode_id == episode_id,
        CandidateRow.source == CandidateSource.GENERATED,
    )
    candidates = session.scalar(select(func.count()).where(*generated)) or 0
    rejected = (
        session.scalar(
            select(func.count()).where(*generated, CandidateRow.id.not_in(changed), tally)
        )
        or 0
    )
    given: dict[int, dict[int, Verdict]] = {}
    rows = session.execute(
        select(VerdictRow.candidate_id, VerdictRow.labeler_id, VerdictRow.verdict).where(
            VerdictRow.candidate_id.in_(changed), is_latest_verdict()
        )
    )
    for candidate_id, labeler_id, verdict in rows:
        given.setdefault(candidate_id, {})[labeler_id] = Verdict(verdict)
    # The caller changes generated candidates only (a demonstration takes no verdicts).
    for (candidate_id, labeler_id), verdict in changes.items():
        given.setdefault(candidate_id, {})[labeler_id] = verdict
    rejected += sum(majority(v) is Verdict.REJECT for v in given.values())
    return int(candidates), int(rejected)


def candidate_verdicts(
    session: Session, candidate_id: int, *, labeler_id: int | None = None
) -> list[VerdictRecord]:
    """Every judgement on a candidate (one labeler's only, if given), oldest first."""
    query = select(VerdictRow).where(VerdictRow.candidate_id == candidate_id)
    if labeler_id is not None:
        query = query.where(VerdictRow.labeler_id == labeler_id)
    return [verdict_record(r) for r in session.scalars(query.order_by(VerdictRow.id))]


def selection_reasons(session: Session, episode_id: int) -> dict[int, SelectionReason]:
    """``candidate_id -> reason`` for the members of an episode's selected set."""
    rows = session.execute(
        select(SelectionRow.candidate_id, SelectionRow.reason).where(
            SelectionRow.episode_id == episode_id
        )
    )
    return {cid: SelectionReason(reason) for cid, reason in rows}


def run_candidates(session: Session, run_id: int) -> list[tuple[int, CandidateRecord]]:
    """``(episode_index, candidate)`` for every candidate of a run, by episode and index."""
    rows = session.execute(
        select(EpisodeRow.index, CandidateRow)
        .join(CandidateRow, CandidateRow.episode_id == EpisodeRow.id)
        .where(EpisodeRow.run_id == run_id)
        .order_by(EpisodeRow.index, CandidateRow.index)
    )
    return [(index, candidate_record(row)) for index, row in rows]


def run_verdicts(session: Session, run_id: int) -> list[VerdictEntry]:
    """Every judgement given in a run, changes included, oldest first."""
    rows = session.execute(
        select(VerdictRow, LabelerRow.name, EpisodeRow.index, CandidateRow.index)
        .join(CandidateRow, CandidateRow.id == VerdictRow.candidate_id)
        .join(EpisodeRow, EpisodeRow.id == CandidateRow.episode_id)
        .join(LabelerRow, LabelerRow.id == VerdictRow.labeler_id)
        .where(EpisodeRow.run_id == run_id)
        .order_by(VerdictRow.id)
    )
    return [
        VerdictEntry(verdict_record(v), name, episode_index, candidate_index)
        for v, name, episode_index, candidate_index in rows
    ]


def verdicts_by_keys(session: Session, keys: set[str]) -> dict[str, VerdictRecord]:
    """The stored verdicts with these idempotency keys, by key."""
    if not keys:
        return {}
    # Plain rows, not ORM objects: this runs on every verdict request.
    columns = VerdictRow.__table__.columns
    rows = session.execute(select(*columns).where(VerdictRow.idempotency_key.in_(keys)))
    return {row.idempotency_key: verdict_record(row) for row in rows if row.idempotency_key}


def lock_episodes(session: Session, episode_ids: set[int]) -> None:
    """Lock episode rows until the transaction ends (``FOR UPDATE``; SQLite's
    ``BEGIN IMMEDIATE`` already serializes writers), so that two concurrent batches cannot
    both pass the half-rejected check. Rows are locked in id order, so that two batches
    spanning the same episodes cannot deadlock."""
    if episode_ids and session.get_bind().dialect.name != "sqlite":
        session.execute(
            select(EpisodeRow.id)
            .where(EpisodeRow.id.in_(episode_ids))
            .order_by(EpisodeRow.id)
            .with_for_update()
        )


@dataclass(frozen=True)
class VerdictTarget:
    """What a verdict request needs to know of its candidate, from one query."""

    candidate_id: int
    source: CandidateSource
    episode_id: int
    run_id: int
    episode_state: EpisodeState
    closed: bool
    """The episode's current batch was closed (see ``is_closed``)."""


def verdict_target(session: Session, candidate_id: int) -> VerdictTarget | None:
    """The candidate's source, episode, run and closure, or None for an unknown id."""
    row = session.execute(
        select(
            CandidateRow.source,
            EpisodeRow.id,
            EpisodeRow.run_id,
            EpisodeRow.state,
            EpisodeClosureRow.closed_at,
        )
        .join(EpisodeRow, EpisodeRow.id == CandidateRow.episode_id)
        .outerjoin(EpisodeClosureRow, EpisodeClosureRow.episode_id == EpisodeRow.id)
        .where(CandidateRow.id == candidate_id)
    ).first()
    if row is None:
        return None
    source, episode_id, run_id, state, closed_at = row
    closed = _closes_current_batch(session, episode_id, closed_at)  # no query without closure
    return VerdictTarget(
        candidate_id, CandidateSource(source), episode_id, run_id, EpisodeState(state), closed
    )
