"""Clips and poster frames from stored qpos, rendered headless.

Importing this package chooses the GL backend (:func:`trainer.gl.configure_gl`) before it
imports ``mujoco``; import it before anything else imports ``mujoco``.
"""

from trainer.gl import configure_gl

GL_BACKEND = configure_gl()

from trainer.render.base import (  # noqa: E402
    TRACKING_SIDE_VIEW,
    CameraSettings,
    Renderer,
    RenderSettings,
    clip_indices,
    clip_seconds,
)
from trainer.render.batch import ClipJob, build_renderer, render_batch  # noqa: E402
from trainer.render.clip import ClipInfo, render_clip, write_clip  # noqa: E402
from trainer.render.curve import CurveRenderer  # noqa: E402
from trainer.render.scene import MujocoRenderer  # noqa: E402

__all__ = [
    "GL_BACKEND",
    "TRACKING_SIDE_VIEW",
    "CameraSettings",
    "ClipInfo",
    "ClipJob",
    "CurveRenderer",
    "MujocoRenderer",
    "RenderSettings",
    "Renderer",
    "build_renderer",
    "clip_indices",
    "clip_seconds",
    "render_batch",
    "render_clip",
    "write_clip",
]
