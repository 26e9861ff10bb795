"""Renderer factories for the stock environments, usable as ``ClipJob.renderer_factory``.

Each takes :class:`RenderSettings` and returns a :class:`Renderer`, e.g.
``"trainer.render.presets:half_cheetah"``. Arm tasks get a fixed camera, whatever
``settings.camera`` says; locomotion tasks follow their root body with it.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import mujoco
import numpy as np

from trainer.render.base import CameraSettings, RenderSettings
from trainer.render.curve import CurveRenderer
from trainer.render.scene import MujocoRenderer

REACHER_CAMERA = CameraSettings(distance=0.9, elevation=-90.0, azimuth=90.0, lookat=(0, 0, 0))
"""Top-down over Reacher's arena (walls at +-0.32 m)."""

ANT_CAMERA = CameraSettings(distance=6.0, elevation=-50.0, azimuth=90.0)
"""Oblique, following the ant's torso, looking along ``+y``."""

MOUNTAIN_CAR_X_RANGE = (-1.2, 0.6)
"""gymnasium's MountainCar position bounds."""


def gymnasium_asset(name: str) -> Path:
    """Path of an XML file bundled with gymnasium's MuJoCo environments."""
    spec = importlib.util.find_spec("gymnasium.envs.mujoco")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("gymnasium[mujoco] is not installed")
    path = Path(next(iter(spec.submodule_search_locations))) / "assets" / name
    if not path.exists():
        raise FileNotFoundError(path)
    return path


def _following_torso(xml: str, settings: RenderSettings) -> MujocoRenderer:
    """A planar walker of gymnasium's, side view following its torso."""
    model = mujoco.MjModel.from_xml_path(str(gymnasium_asset(xml)))
    return MujocoRenderer(model, settings, track_body="torso")


def half_cheetah(settings: RenderSettings) -> MujocoRenderer:
    """HalfCheetah-v5, side view following the torso."""
    return _following_torso("half_cheetah.xml", settings)


def hopper(settings: RenderSettings) -> MujocoRenderer:
    """Hopper-v5, side view following the torso."""
    return _following_torso("hopper.xml", settings)


def walker2d(settings: RenderSettings) -> MujocoRenderer:
    """Walker2d-v5, side view following the torso."""
    return _following_torso("walker2d_v5.xml", settings)


def humanoid(settings: RenderSettings) -> MujocoRenderer:
    """Humanoid-v5, side view following the torso."""
    return _following_torso("humanoid.xml", settings)


def ant(settings: RenderSettings) -> MujocoRenderer:
    """Ant-v5, oblique view from behind and above, following the torso.

    Seen from the side, running towards or away from the camera hardly shows; from 50 degrees
    above, with the floor's checker sliding under the ant, every planar heading does. The
    camera looks along ``+y`` (azimuth 90), the target direction, so the target gait runs
    up the frame and the others left, right and down.
    """
    model = mujoco.MjModel.from_xml_path(str(gymnasium_asset("ant.xml")))
    return MujocoRenderer(
        model, dataclasses.replace(settings, camera=ANT_CAMERA), track_body="torso"
    )


def reacher(settings: RenderSettings) -> MujocoRenderer:
    """Reacher-v5, fixed top-down view of the whole arena."""
    model = mujoco.MjModel.from_xml_path(str(gymnasium_asset("reacher.xml")))
    return MujocoRenderer(model, dataclasses.replace(settings, camera=REACHER_CAMERA))


def mountain_car_height(x: np.ndarray) -> np.ndarray:
    """gymnasium's MountainCar landscape, ``0.45 sin(3x) + 0.55``."""
    return 0.45 * np.sin(3 * x) + 0.55


def mountain_car(settings: RenderSettings) -> CurveRenderer:
    """gymnasium's MountainCar landscape; flags at the left edge and at the right peak."""
    return CurveRenderer(mountain_car_height, MOUNTAIN_CAR_X_RANGE, settings)
