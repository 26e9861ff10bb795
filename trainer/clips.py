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
    from trainer.render import ClipJob, render_batch

    clips = episode_dir / "clips"
    clips.mkdir(parents=True, exist_ok=True)
    jobs = [
        ClipJob(
            mp4_path=clips / f"{c.index:04d}.mp4",
            poster_path=clips / f"{c.index:04d}.jpg",
            dt=task.dt,
            qpos_path=artifacts / c.traj_path,
            renderer_factory=task.renderer,
        )
        for c in candidates
    ]
    render_batch(jobs, processes=processes)
    return [
        (str(j.mp4_path.relative_to(artifacts)), str(j.poster_path.relative_to(artifacts)))
        for j in jobs
    ]
