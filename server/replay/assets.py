"""Scene assets by task name: a curve scene for 1-D tasks, else the task's MuJoCo model."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import mujoco

from server.replay.curve import CurveAsset
from server.replay.scene import MujocoAsset, SceneAsset

logger = logging.getLogger(__name__)


def _mountaincar() -> CurveAsset:
    from trainer.tasks import mountaincar

    return CurveAsset(mountaincar.height, (-mountaincar.X_MAX, mountaincar.X_MAX))


CURVE_TASKS: dict[str, Callable[[], CurveAsset]] = {"mountaincar-two-peaks": _mountaincar}
"""Tasks without a MuJoCo model, and how to draw them."""


def mujoco_model(name: str) -> mujoco.MjModel:
    """The model of a Winnow task, or of a gymnasium environment id (``"HalfCheetah-v5"``)."""
    import gymnasium as gym

    from trainer.tasks.base import get_task

    try:
        env = get_task(name).make_env()
    except KeyError:
        try:
            env = gym.make(name)
        except gym.error.Error as exc:
            raise KeyError(f"no task or gymnasium environment named {name!r}") from exc
    try:
        model = getattr(env.unwrapped, "model", None)
    finally:
        env.close()
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"{name!r} has no MuJoCo model and no curve scene")
    return model


def load_asset(name: str) -> SceneAsset:
    """Build the scene asset of a task (a curve scene, else its MuJoCo model's geoms)."""
    curve = CURVE_TASKS.get(name)
    if curve is not None:
        return curve()
    return MujocoAsset.from_model(mujoco_model(name))


class AssetCache:
    """Assets by task name, each built once (thread safe)."""

    def __init__(self, loader: Callable[[str], SceneAsset] = load_asset) -> None:
        self._loader = loader
        self._assets: dict[str, SceneAsset] = {}
        self._lock = threading.Lock()

    def get(self, name: str) -> SceneAsset:
        with self._lock:
            if name not in self._assets:
                logger.info("building the replay scene of %s", name)
                self._assets[name] = self._loader(name)
            return self._assets[name]
