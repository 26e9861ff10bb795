"""``MujocoRenderer``: frames of a MuJoCo model from stored qpos, headless.

Import through ``trainer.render`` (it chooses the GL backend before ``mujoco`` is imported).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from types import TracebackType
from typing import Self

import mujoco
import numpy as np

from trainer.render.base import RenderSettings

logger = logging.getLogger(__name__)


class MujocoRenderer:
    """Renders qpos rows of one model with a free camera; owns a ``mujoco.Renderer``.

    Use as a context manager (or call :meth:`close`): the GL context is freed on exit.
    One instance renders any number of clips, one after the other, in one thread.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        settings: RenderSettings,
        *,
        track_body: str | None = None,
    ) -> None:
        """Create the GL context and scene.

        Args:
            model: The model. Its offscreen buffer is grown to the frame size if needed and
                its ``vis.quality.offsamples`` set to ``settings.multisamples``.
            settings: Frame size, scene flags and camera.
            track_body: Body whose position the camera's lookat follows when the camera
                has no fixed lookat; ``None`` means body 1, the model's root body.
        """
        self.settings = settings
        self.model = model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, settings.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, settings.height)
        model.vis.quality.offsamples = settings.multisamples  # read when the context is made
        self._data = mujoco.MjData(model)
        self._renderer = mujoco.Renderer(model, height=settings.height, width=settings.width)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = settings.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = settings.reflections

        cam = settings.camera
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = cam.distance
        self._camera.elevation = cam.elevation
        self._camera.azimuth = cam.azimuth
        self._track_id = -1
        if cam.tracking:
            self._track_id = self._body_id(track_body)
            mujoco.mj_forward(model, self._data)  # at qpos0: the lookat's default height
            self._camera.lookat[:] = self._data.xpos[self._track_id]
        else:
            self._camera.lookat[:] = cam.lookat

    def _body_id(self, name: str | None) -> int:
        if name is None:
            if self.model.nbody < 2:
                raise ValueError("the model has no body besides the world to track")
            return 1
        body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body_id < 0:
            raise ValueError(f"no body named {name!r} in the model")
        return body_id

    def frames(self, qpos: np.ndarray) -> Iterator[np.ndarray]:
        """Yield one ``(height, width, 3)`` uint8 frame per row of ``qpos`` ``(n, nq)``."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != self.model.nq:
            raise ValueError(f"qpos must be (n, {self.model.nq}), got {qpos.shape}")
        data, camera = self._data, self._camera
        follow_height = self.settings.camera.follow_height
        for row in qpos:
            data.qpos[:] = row
            mujoco.mj_forward(self.model, data)
            if self._track_id >= 0:
                body = data.xpos[self._track_id]
                camera.lookat[:2] = body[:2]
                if follow_height:
                    camera.lookat[2] = body[2]
            self._renderer.update_scene(data, camera=camera)
            yield self._renderer.render()

    def close(self) -> None:
        """Free the GL context; safe to call twice."""
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
