"""Render many clips in worker processes, one renderer per worker reused across its jobs.

Workers are started with ``spawn``: a forked child would inherit the parent's GL state and
threads, which MuJoCo's GL contexts do not survive. Rendering never runs in the caller's
thread, so a training loop calling :func:`render_batch` only waits.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import os
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing.util import Finalize
from pathlib import Path

import numpy as np

from trainer.render.base import Renderer, RenderSettings
from trainer.render.clip import ClipInfo, render_clip

logger = logging.getLogger(__name__)

RendererFactory = Callable[[RenderSettings], Renderer]


@dataclass(frozen=True, eq=False)
class ClipJob:
    """One clip to render: where the qpos is, how to build the renderer, where to write.

    Give exactly one of ``qpos`` / ``qpos_path`` and one of ``renderer_factory`` /
    ``model_xml``. Everything here pickles, so jobs travel to worker processes.
    """

    mp4_path: Path
    """Where the clip goes."""
    poster_path: Path
    """Where the poster frame goes (``.jpg`` or ``.png``)."""
    dt: float
    """Seconds between qpos rows (the environment's control step)."""
    qpos: np.ndarray | None = None
    """``(T + 1, nq)`` positions."""
    qpos_path: Path | None = None
    """A ``.npz`` holding a ``qpos`` array (as ``Trajectory.save`` writes it)."""
    renderer_factory: str | None = None
    """``"module:function"``; the function takes ``RenderSettings`` and returns a Renderer."""
    model_xml: Path | None = None
    """A MuJoCo XML file, rendered by ``MujocoRenderer`` with ``track_body``."""
    track_body: str | None = None
    """Body the camera follows with ``model_xml`` (default: the root body)."""
    settings: RenderSettings = field(default_factory=RenderSettings)
    """Size, timing, camera and encoding."""

    def __post_init__(self) -> None:
        if (self.qpos is None) == (self.qpos_path is None):
            raise ValueError("give exactly one of qpos and qpos_path")
        if (self.renderer_factory is None) == (self.model_xml is None):
            raise ValueError("give exactly one of renderer_factory and model_xml")
        if self.renderer_factory is not None and ":" not in self.renderer_factory:
            raise ValueError(
                f"renderer_factory must be 'module:function', got {self.renderer_factory!r}"
            )
        if self.dt <= 0:
            raise ValueError(f"dt must be positive, got {self.dt}")

    @property
    def renderer_key(self) -> Hashable:
        """Jobs with equal keys can share one renderer."""
        source = self.renderer_factory or str(self.model_xml)
        return (source, self.track_body, self.settings)

    def load_qpos(self) -> np.ndarray:
        """The ``(T + 1, nq)`` qpos, from the job or from its ``.npz``."""
        if self.qpos is not None:
            return self.qpos
        with np.load(self.qpos_path) as arrays:
            return arrays["qpos"]


def resolve_factory(spec: str) -> RendererFactory:
    """Import ``"package.module:function"`` (the function may be a dotted attribute)."""
    module_name, _, attr = spec.partition(":")
    target = importlib.import_module(module_name)
    for part in attr.split("."):
        target = getattr(target, part)
    if not callable(target):
        raise TypeError(f"{spec} is not callable")
    return target


def build_renderer(job: ClipJob) -> Renderer:
    """A new renderer for ``job`` (in the calling process)."""
    if job.renderer_factory is not None:
        return resolve_factory(job.renderer_factory)(job.settings)
    import mujoco

    from trainer.render.scene import MujocoRenderer

    model = mujoco.MjModel.from_xml_path(str(job.model_xml))
    return MujocoRenderer(model, job.settings, track_body=job.track_body)


# Per worker process: renderers kept for the life of the process, closed when it exits.
_renderers: dict[Hashable, Renderer] = {}


def _close_renderers() -> None:
    for renderer in _renderers.values():
        close = getattr(renderer, "close", None)
        if close is not None:
            close()
    _renderers.clear()


def _init_worker() -> None:
    # One rasterizer thread for llvmpipe (Mesa's CPU GL): the pool already has a worker per
    # core. Not 0 (rasterize in the caller): measured here, two processes with 0 took turns
    # instead of running side by side (half the throughput each).
    os.environ.setdefault("LP_NUM_THREADS", "1")
    Finalize(None, _close_renderers, exitpriority=10)


def _render_job(job: ClipJob) -> ClipInfo:
    renderer = _renderers.get(job.renderer_key)
    if renderer is None:
        renderer = _renderers[job.renderer_key] = build_renderer(job)
    return render_clip(
        renderer,
        job.load_qpos(),
        dt=job.dt,
        mp4_path=job.mp4_path,
        poster_path=job.poster_path,
        settings=job.settings,
    )


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def render_batch(jobs: Sequence[ClipJob], *, processes: int | None = None) -> list[ClipInfo]:
    """Render ``jobs`` in a pool of ``spawn``-started worker processes.

    Each worker builds a renderer the first time it meets a ``renderer_key`` and reuses it
    for later jobs. If any job fails, the jobs not yet started are cancelled and the error
    is raised here (clips already written stay: they are a cache of the qpos).

    Args:
        jobs: The clips to render.
        processes: Worker count; default one per available core, never more than jobs.

    Returns:
        One :class:`ClipInfo` per job, in the order of ``jobs``.
    """
    if not jobs:
        return []
    workers = max(1, min(processes or available_cores(), len(jobs)))
    context = multiprocessing.get_context("spawn")
    logger.info("rendering %d clips in %d processes", len(jobs), workers)
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker) as pool:
        futures: list[Future[ClipInfo]] = [pool.submit(_render_job, job) for job in jobs]
        try:
            return [future.result() for future in futures]
        except BaseException:
            for future in futures:
                future.cancel()
            raise
