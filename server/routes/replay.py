"""The 3D replay: where a browser opens the viser view of one or more candidates."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Request, status
from pydantic import BaseModel, Field

from server.auth import principal_of
from server.deps import CurrentPrincipal, Reader
from server.routes.candidates import visible_candidate

router = APIRouter(prefix="/api", tags=["replay"])


class ReplayLink(BaseModel):
    """The viser page showing the candidates (side by side or as ghosts)."""

    url: str = Field(
        examples=["http://127.0.0.1:8081/?websocket=ws://127.0.0.1:8081/candidates/12,15"]
    )
    candidate_ids: list[int]


@router.get(
    "/replay",
    response_model=ReplayLink,
    responses={
        404: {"description": "A candidate is unknown, or not one of your runs"},
        503: {"description": "The 3D replay is off"},
    },
    summary="Link to the 3D replay of candidates",
)
def replay_link(
    request: Request,
    reader: Reader,
    who: CurrentPrincipal,
    candidates: Annotated[str, Query(pattern=r"^\d{1,12}(,\d{1,12}){0,3}$", examples=["12,15"])],
) -> ReplayLink:
    """One to four candidate ids, comma-separated; each must be one you may see (else 404).

    The link carries a grant that lives an hour: the replay shows through it only candidates
    of your runs, for as long as your token is not revoked."""
    replay = getattr(request.app.state, "replay", None)
    if replay is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, detail="the 3D replay is off")
    ids = [int(part) for part in candidates.split(",")]
    with reader.begin() as session:
        for candidate_id in ids:
            visible_candidate(session, candidate_id, who)
    grant = replay.grant(functools.partial(may_see_candidate, reader, who.labeler_id))
    return ReplayLink(url=replay.url_for(ids, grant=grant), candidate_ids=ids)


def may_see_candidate(reader, labeler_id: int, candidate_id: int) -> bool:
    """Whether the labeler, as the store has them now (not revoked, their grants), may see
    the candidate: the check behind a replay link's grant."""
    from trainer.store import get_labeler

    with reader.begin() as session:
        labeler = get_labeler(session, labeler_id)
        if labeler is None or labeler.revoked_at is not None:
            return False
        try:
            visible_candidate(session, candidate_id, principal_of(session, labeler))
        except HTTPException:
            return False
    return True


def replay_loader(reader, data_dir: Path):
    """``load_candidate`` for :class:`server.replay.ReplayServer`: a candidate's stored qpos."""
    from server.replay import ReplayItem
    from trainer.store import get_candidate, get_episode_by_id, get_run
    from trainer.tasks import get_task
    from trainer.types import Trajectory

    def load(candidate_id: int) -> ReplayItem:
        with reader.begin() as session:
            candidate = get_candidate(session, candidate_id)
            episode = (
                None if candidate is None else get_episode_by_id(session, candidate.episode_id)
            )
            run = None if episode is None else get_run(session, episode.run_id)
        if candidate is None or run is None:
            raise KeyError(candidate_id)
        traj = Trajectory.load(str(data_dir / run.artifacts_dir / candidate.traj_path))
        return ReplayItem.from_trajectory(
            run.task, traj, dt=get_task(run.task).dt, label=f"#{candidate_id}"
        )

    return load
