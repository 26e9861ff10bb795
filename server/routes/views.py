"""Builders of response models from store records, shared by the routers."""

from __future__ import annotations

from sqlalchemy.orm import Session

from server.auth import Principal
from server.schemas import (
    CandidatePublic,
    EpisodeBrief,
    EpisodePublic,
    LabelingPublic,
    RunPublic,
    VerdictCounts,
    VerdictPublic,
)
from trainer.store import (
    CandidateRecord,
    EpisodeRecord,
    LabelingStatus,
    RunRecord,
    VerdictRecord,
    effective_verdicts,
    labelers_per_candidate,
    labeling_status,
    list_episodes,
    selection_reasons,
)
from trainer.types import Verdict


def run_public(session: Session, run: RunRecord) -> RunPublic:
    episodes = list_episodes(session, run.id)
    last = episodes[-1] if episodes else None
    return RunPublic(
        id=run.id,
        task=run.task,
        seed=run.seed,
        state=run.state,
        budget=str(run.config.get("budget", "")),
        labelers_per_candidate=labelers_per_candidate(session, run.id),
        config=run.config,
        created_at=run.created_at,
        updated_at=run.updated_at,
        current_episode=None if last is None else EpisodeBrief(index=last.index, state=last.state),
    )


def labeling_public(status: LabelingStatus) -> LabelingPublic:
    return LabelingPublic(
        candidates=status.candidates,
        judged=status.judged,
        accepted=status.accepted,
        rejected=status.rejected,
        max_rejections=status.max_rejections,
        labelers_per_candidate=status.required,
        closed=status.closed,
        complete=status.complete,
    )


def episode_status(session: Session, episode: EpisodeRecord) -> LabelingStatus:
    required = labelers_per_candidate(session, episode.run_id)
    return labeling_status(session, episode.id, required=required)


def episode_public(session: Session, episode: EpisodeRecord, who: Principal) -> EpisodePublic:
    return EpisodePublic(
        id=episode.id,
        run_id=episode.run_id,
        index=episode.index,
        state=episode.state,
        started_at=episode.started_at,
        finished_at=episode.finished_at,
        labeling=labeling_public(episode_status(session, episode)),
        stats=episode.stats if who.is_admin else None,
    )


def candidates_public(
    session: Session,
    episode: EpisodeRecord,
    candidates: list[CandidateRecord],
    who: Principal,
) -> list[CandidatePublic]:
    given = effective_verdicts(session, episode.id)
    reasons = selection_reasons(session, episode.id)
    required = labelers_per_candidate(session, episode.run_id)
    out = []
    for c in candidates:
        mine = given.get(c.id, {})
        base = f"/api/candidates/{c.id}"
        out.append(
            CandidatePublic(
                id=c.id,
                episode_id=c.episode_id,
                run_id=episode.run_id,
                index=c.index,
                source=c.source,
                length=c.length,
                clip_url=f"{base}/clip.mp4" if c.clip_path else None,
                poster_url=f"{base}/poster.jpg" if c.poster_path else None,
                steps_url=f"{base}/steps",
                my_verdict=mine.get(who.labeler_id),
                verdicts=VerdictCounts(
                    accept=sum(v is Verdict.ACCEPT for v in mine.values()),
                    reject=sum(v is Verdict.REJECT for v in mine.values()),
                ),
                judged=len(mine) >= required,
                selection=reasons.get(c.id),
                true_basic_cost=c.true_basic_cost if who.is_admin else None,
                true_target_cost=c.true_target_cost if who.is_admin else None,
                learned_cost=c.learned_cost if who.is_admin else None,
                trajectory_url=f"{base}/trajectory.npz" if who.is_admin else None,
            )
        )
    return out


def verdict_public(record: VerdictRecord) -> VerdictPublic:
    key = record.idempotency_key
    return VerdictPublic(
        id=record.id,
        candidate_id=record.candidate_id,
        labeler_id=record.labeler_id,
        verdict=record.verdict,
        response_ms=record.response_ms,
        # Stored as "<labeler id>:<key>" so that keys are per labeler; the client sees its own.
        idempotency_key=None if key is None else key.split(":", 1)[1],
        created_at=record.created_at,
    )
