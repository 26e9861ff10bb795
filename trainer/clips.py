"""Clips of an episode's candidates, rendered from their stored qpos off the training thread."""

from __future__ import annotations

from pathlib import Path

from trainer.store import CandidateCreate
from trainer.tasks import Task


def render_episode_clips(
    task: Task,
    episode_dir: Path,
    candidates: list[CandidateCreate],
    artifacts: Path,
    *,
    processes: int | None = None,
) -> list[tuple[str, str]]:
    """Render one MP4 and one poster per candidate in worker processes.

    Returns:
        ``(clip_path, poster_path)`` per candidate, relative to ``artifacts``.
    """
    from trainer.render import render_batch

    jobs = _jobs(task, episode_dir, [(c.index, c.traj_path) for c in candidates], artifacts)
    render_batch(jobs, processes=processes)
    return [
        (str(j.mp4_path.relative_to(artifacts)), str(j.poster_path.relative_to(artifacts)))
        for j in jobs
    ]


def rerender_episode(
    factory,
    data_dir: Path,
    run_id: int,
    episode_index: int,
    *,
    settings=None,
    processes: int | None = None,
) -> int:
    """Render an episode's clips again from stored qpos (e.g. at another size).

    Returns:
        The number of clips written. Raises ``LookupError`` for an unknown run or episode.
    """
    from trainer.render import render_batch
    from trainer.store import get_episode, get_run, list_candidates, set_candidate_clip
    from trainer.tasks import get_task

    with factory.begin() as session:
        run = get_run(session, run_id)
        if run is None:
            raise LookupError(f"no run {run_id}")
        episode = get_episode(session, run_id, episode_index)
        if episode is None:
            raise LookupError(f"run {run_id} has no episode {episode_index}")
        candidates = list_candidates(session, episode.id)
    task = get_task(run.task)
    artifacts = data_dir / run.artifacts_dir
    episode_dir = artifacts / "episodes" / str(episode_index)
    items = [(c.index, c.traj_path) for c in candidates]
    jobs = _jobs(task, episode_dir, items, artifacts, settings=settings)
    render_batch(jobs, processes=processes)
    with factory.begin() as session:
        for c, job in zip(candidates, jobs, strict=True):
            set_candidate_clip(
                session,
                c.id,
                clip_path=str(job.mp4_path.relative_to(artifacts)),
                poster_path=str(job.poster_path.relative_to(artifacts)),
            )
    return len(jobs)


def _jobs(
    task: Task, episode_dir: Path, items: list[tuple[int, str]], artifacts: Path, *, settings=None
):
    """One clip job per ``(index, traj_path)``: ``clips/NNNN.mp4`` and ``.jpg`` poster."""
    from trainer.render import ClipJob, RenderSettings

    clips = episode_dir / "clips"
    clips.mkdir(parents=True, exist_ok=True)
    return [
        ClipJob(
            mp4_path=clips / f"{index:04d}.mp4",
            poster_path=clips / f"{index:04d}.jpg",
            dt=task.dt,
            qpos_path=artifacts / traj_path,
            renderer_factory=task.renderer,
            settings=settings or RenderSettings(),
        )
        for index, traj_path in items
    ]
