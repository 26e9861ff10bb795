"""Copies of ORM rows as frozen records, so that no ORM object leaves the repository."""

from __future__ import annotations

import copy
from typing import Any

from sqlalchemy import Row

from trainer.store.models import CandidateRow, EpisodeRow, LabelerRow, RunRow, VerdictRow
from trainer.store.records import (
    CandidateRecord,
    EpisodeRecord,
    LabelerRecord,
    RunRecord,
    VerdictRecord,
)
from trainer.types import CandidateSource, EpisodeState, LabelerKind, RunState, Verdict


def run_record(row: RunRow) -> RunRecord:
    """A detached copy of ``row``, enums as enums."""
    return RunRecord(
        id=row.id,
        task=row.task,
        seed=row.seed,
        config=copy.deepcopy(row.config),
        state=RunState(row.state),
        artifacts_dir=row.artifacts_dir,
        created_at=row.created_at,
        updated_at=row.updated_at,
    )


def episode_record(row: EpisodeRow) -> EpisodeRecord:
    """A detached copy of ``row``, enums as enums."""
    return EpisodeRecord(
        id=row.id,
        run_id=row.run_id,
        index=row.index,
        state=EpisodeState(row.state),
        stats=copy.deepcopy(row.stats),
        checkpoint_path=row.checkpoint_path,
        started_at=row.started_at,
        finished_at=row.finished_at,
    )


def candidate_record(row: CandidateRow) -> CandidateRecord:
    """A detached copy of ``row``, enums as enums."""
    return CandidateRecord(
        id=row.id,
        episode_id=row.episode_id,
        index=row.index,
        source=CandidateSource(row.source),
        traj_path=row.traj_path,
        length=row.length,
        true_basic_cost=row.true_basic_cost,
        true_target_cost=row.true_target_cost,
        learned_cost=row.learned_cost,
        clip_path=row.clip_path,
        poster_path=row.poster_path,
        created_at=row.created_at,
    )


def labeler_record(row: LabelerRow) -> LabelerRecord:
    """A detached copy of ``row``, enums as enums."""
    return LabelerRecord(
        id=row.id,
        name=row.name,
        kind=LabelerKind(row.kind),
        role=row.role,
        token_hash=row.token_hash,
        created_at=row.created_at,
        revoked_at=row.revoked_at,
    )


def verdict_record(row: VerdictRow | Row[Any]) -> VerdictRecord:
    """A detached copy of ``row`` (an ORM object or a plain row of its columns), enums as
    enums."""
    return VerdictRecord(
        id=row.id,
        candidate_id=row.candidate_id,
        labeler_id=row.labeler_id,
        verdict=Verdict(row.verdict),
        created_at=row.created_at,
        response_ms=row.response_ms,
        idempotency_key=row.idempotency_key,
    )
