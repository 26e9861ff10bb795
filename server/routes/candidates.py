"""Candidates of an episode: state, clip and poster files (range requests), per-step data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fastapi import APIRouter, HTTPException, status
from fastapi.responses import FileResponse
from sqlalchemy.orm import Session

from server.auth import Principal
from server.deps import CurrentPrincipal, Id, Reader, SettingsDep, not_found
from server.routes.episodes import visible_episode
from server.routes.views import candidates_public, verdict_public
from server.schemas import CandidatePublic, StepsPublic, VerdictPublic
from trainer.store import (
    CandidateRecord,
    RunRecord,
    candidate_verdicts,
    get_candidate,
    get_episode_by_id,
    get_run,
    list_candidates,
)

router = APIRouter(prefix="/api", tags=["candidates"])


def visible_candidate(
    session: Session, candidate_id: int, who: Principal
) -> tuple[CandidateRecord, RunRecord]:
    """The candidate and its run, if the principal may see the run; 404 otherwise."""
    candidate = get_candidate(session, candidate_id)
    episode = None if candidate is None else get_episode_by_id(session, candidate.episode_id)
    run = None if episode is None else get_run(session, episode.run_id)
    if candidate is None or run is None or not who.may_see(run.id):
        raise not_found("candidate", candidate_id)
    return candidate, run


def artifact(data_dir: Path, run: RunRecord, relative: str | None, what: str) -> Path:
    """A file of the run's artifacts; 404 if it is not there (yet)."""
    if relative is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"this candidate has no {what}")
    root = (data_dir / run.artifacts_dir).resolve()
    path = (root / relative).resolve()
    if not path.is_relative_to(root) or not path.is_file():
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"the {what} file is missing")
    return path


@router.get(
    "/episodes/{episode_id}/candidates",
    response_model=list[CandidatePublic],
    summary="List an episode's candidates",
)
def list_all(episode_id: Id, reader: Reader, who: CurrentPrincipal) -> list[CandidatePublic]:
    """With your verdict, everyone's counts, and where the clip and poster are."""
    with reader.begin() as session:
        episode = visible_episode(session, episode_id, who)
        return candidates_public(session, episode, list_candidates(session, episode_id), who)


@router.get("/candidates/{candidate_id}", response_model=CandidatePublic, summary="Get one")
def get(candidate_id: Id, reader: Reader, who: CurrentPrincipal) -> CandidatePublic:
    with reader.begin() as session:
        candidate, _ = visible_candidate(session, candidate_id, who)
        episode = get_episode_by_id(session, candidate.episode_id)
        assert episode is not None
        return candidates_public(session, episode, [candidate], who)[0]


@router.get(
    "/candidates/{candidate_id}/verdicts",
    response_model=list[VerdictPublic],
    summary="Verdict history of a candidate",
)
def verdicts(candidate_id: Id, reader: Reader, who: CurrentPrincipal) -> list[VerdictPublic]:
    """Every judgement, changes included, oldest first: yours, or everyone's for an admin."""
    with reader.begin() as session:
        visible_candidate(session, candidate_id, who)
        mine = None if who.is_admin else who.labeler_id
        return [
            verdict_public(v) for v in candidate_verdicts(session, candidate_id, labeler_id=mine)
        ]


@router.get(
    "/candidates/{candidate_id}/clip.mp4",
    response_class=FileResponse,
    responses={200: {"content": {"video/mp4": {}}}, 206: {"description": "A byte range"}},
    summary="The candidate's clip (H.264 MP4; Range requests seek)",
)
def clip(candidate_id: Id, reader: Reader, who: CurrentPrincipal, settings: SettingsDep):
    with reader.begin() as session:
        candidate, run = visible_candidate(session, candidate_id, who)
    path = artifact(settings.data_dir, run, candidate.clip_path, "clip")
    return FileResponse(path, media_type="video/mp4")


@router.get(
    "/candidates/{candidate_id}/poster.jpg",
    response_class=FileResponse,
    responses={200: {"content": {"image/jpeg": {}}}},
    summary="The candidate's poster frame",
)
def poster(candidate_id: Id, reader: Reader, who: CurrentPrincipal, settings: SettingsDep):
    with reader.begin() as session:
        candidate, run = visible_candidate(session, candidate_id, who)
    path = artifact(settings.data_dir, run, candidate.poster_path, "poster")
    return FileResponse(path, media_type="image/jpeg")


@router.get(
    "/candidates/{candidate_id}/steps",
    response_model=StepsPublic,
    summary="Per-step data of a candidate (for plots and the 3D replay)",
)
def steps(
    candidate_id: Id, reader: Reader, who: CurrentPrincipal, settings: SettingsDep
) -> StepsPublic:
    """Observations, actions, qpos, qvel and the learned cost; never the true costs."""
    from trainer.tasks import get_task

    with reader.begin() as session:
        candidate, run = visible_candidate(session, candidate_id, who)
    path = artifact(settings.data_dir, run, candidate.traj_path, "trajectory")
    with np.load(path) as data:
        learned = data["learned_costs"].tolist() if "learned_costs" in data else None
        return StepsPublic(
            candidate_id=candidate_id,
            length=candidate.length,
            dt=get_task(run.task).dt,
            obs=data["obs"].tolist(),
            actions=data["actions"].tolist(),
            qpos=data["qpos"].tolist(),
            qvel=data["qvel"].tolist(),
            learned_costs=learned,
        )
