"""Episodes of a run: list, get with labeling progress and stats, close the labeling."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status
from sqlalchemy.orm import Session

from server.auth import Principal
from server.deps import Admin, CurrentPrincipal, Id, Reader, Writer, not_found
from server.routes.views import episode_public, episode_status
from server.schemas import EpisodePublic
from trainer.store import EpisodeRecord, close_episode, get_episode_by_id, get_run, list_episodes
from trainer.types import EpisodeState

router = APIRouter(prefix="/api", tags=["episodes"])


def visible_episode(session: Session, episode_id: int, who: Principal) -> EpisodeRecord:
    """The episode, if the principal may see its run; 404 otherwise."""
    episode = get_episode_by_id(session, episode_id)
    if episode is None or not who.may_see(episode.run_id):
        raise not_found("episode", episode_id)
    return episode


@router.get(
    "/runs/{run_id}/episodes", response_model=list[EpisodePublic], summary="List a run's episodes"
)
def list_all(run_id: Id, reader: Reader, who: CurrentPrincipal) -> list[EpisodePublic]:
    """Episode 0 holds the demonstrations; the others are the transfer's episodes."""
    with reader.begin() as session:
        if get_run(session, run_id) is None or not who.may_see(run_id):
            raise not_found("run", run_id)
        return [episode_public(session, e, who) for e in list_episodes(session, run_id)]


@router.get("/episodes/{episode_id}", response_model=EpisodePublic, summary="Get an episode")
def get(episode_id: Id, reader: Reader, who: CurrentPrincipal) -> EpisodePublic:
    with reader.begin() as session:
        return episode_public(session, visible_episode(session, episode_id, who), who)


@router.post(
    "/episodes/{episode_id}/close",
    response_model=EpisodePublic,
    responses={409: {"description": "The episode does not await verdicts, or has none yet"}},
    summary="Close an episode's labeling",
)
def close(episode_id: Id, writer: Writer, admin: Admin) -> EpisodePublic:
    """The worker goes on with the verdicts given so far; unjudged candidates are skipped.

    Refused (409) unless the episode awaits verdicts and at least one candidate has one.
    """
    with writer.begin() as session:
        episode = visible_episode(session, episode_id, admin)
        if episode.state is not EpisodeState.AWAITING_VERDICTS:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                detail=f"episode {episode_id} is {episode.state.value}, not awaiting verdicts",
            )
        labeling = episode_status(session, episode)
        if labeling.accepted + labeling.rejected == 0:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                detail=f"episode {episode_id} has no verdicts yet: the selected set would be empty",
            )
        close_episode(session, episode_id, closed_by=admin.labeler_id)
        return episode_public(session, episode, admin)
