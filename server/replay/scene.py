"""Scene assets and copies: the protocols, and the MuJoCo ones (1-D tasks: ``curve.py``).

An *asset* is what does not depend on the candidate: a MuJoCo model's geoms, or a 1-D
landscape. A *copy* is one candidate drawn from an asset into one viser scene (a client's
``client.scene``, or the server's in tests): a root frame, static geometry if asked for, one
frame per moving body, and :meth:`show` to pose them at a step.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
import viser

from server.replay.geoms import GeomVisual, bounds, forward_poses, model_geoms

logger = logging.getLogger(__name__)

HeightFn = Callable[[np.ndarray], np.ndarray]
GHOST_OPACITY = 0.35
"""Opacity of the overlaid copies in ghost layout (the first candidate stays opaque)."""


class SceneCopy(Protocol):
    """One candidate drawn into a viser scene."""

    rows: int
    """Number of qpos rows (``T + 1``)."""
    offset: np.ndarray
    """``(3,)`` where the copy's root frame sits."""
    ghost: bool
    """Drawn see-through, overlaid on the first copy."""

    def show(self, step: int) -> None:
        """Pose the copy at ``step`` (clamped to its last row)."""
        ...

    def anchor(self, step: int) -> np.ndarray:
        """``(3,)`` world point a following camera tracks (the root body)."""
        ...

    def remove(self) -> None:
        """Remove everything the copy added to the scene."""
        ...


class SceneAsset(Protocol):
    """What a task's replay draws, built once and shared by every client."""

    @property
    def nq(self) -> int | None:
        """Width a qpos row must have (``None``: at least one column)."""
        ...

    @property
    def spacing(self) -> float:
        """Distance between side-by-side copies, along ``y``."""
        ...

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """A default camera ``(position, look_at)`` for one copy at the origin."""
        ...

    def copy(
        self,
        scene: viser.SceneApi,
        root: str,
        qpos: np.ndarray,
        *,
        offset: np.ndarray,
        ghost: bool,
        static: bool,
    ) -> SceneCopy:
        """Draw one candidate under the scene node ``root``."""
        ...


def ghost_opacity(alpha: float, ghost: bool) -> float | None:
    """A node's opacity, ``None`` for opaque (viser's default)."""
    value = alpha * (GHOST_OPACITY if ghost else 1.0)
    return None if value >= 1.0 else value


def _cell_size(width: float) -> float:
    """A round grid cell size giving about 10-100 cells across ``width``."""
    return float(10.0 ** np.floor(np.log10(max(width, 1e-6) / 10.0)))


def add_geom(
    scene: viser.SceneApi, name: str, geom: GeomVisual, *, ghost: bool = False
) -> viser.SceneNodeHandle:
    """Add one geom as a viser node at its pose in its parent's frame."""
    opacity = ghost_opacity(geom.opacity, ghost)
    pose = {"position": geom.pos, "wxyz": geom.quat}
    color, size = geom.rgb255, geom.size
    if geom.kind == "plane":
        width, height = 2.0 * size[0], 2.0 * size[1]
        cell = _cell_size(max(width, height))
        return scene.add_grid(
            name, width, height, plane="xy", cell_size=cell, section_size=10 * cell,
            plane_color=color, plane_opacity=geom.opacity, **pose,
        )  # fmt: skip
    if geom.kind == "sphere":
        return scene.add_icosphere(
            name, float(size[0]), color, subdivisions=2, opacity=opacity, **pose
        )
    if geom.kind == "ellipsoid":
        scale = (float(size[0]), float(size[1]), float(size[2]))
        return scene.add_icosphere(name, 1.0, color, scale=scale, opacity=opacity, **pose)
    if geom.kind == "box":
        return scene.add_box(name, color, 2.0 * size, opacity=opacity, **pose)
    if geom.kind == "cylinder":
        # viser's cylinder lies along z, like MuJoCo's.
        return scene.add_cylinder(
            name, float(size[0]), 2.0 * float(size[1]), color, opacity=opacity, **pose
        )
    if geom.vertices is None or geom.faces is None:
        raise ValueError(f"geom {geom.geom_id} ({geom.kind}) has no triangles")
    return scene.add_mesh_simple(
        name, geom.vertices, geom.faces, color=color, opacity=opacity, **pose
    )


@dataclass(frozen=True, eq=False)
class MujocoAsset:
    """A MuJoCo model and its visible geoms."""

    model: mujoco.MjModel
    geoms: tuple[GeomVisual, ...]
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> MujocoAsset:
        geoms = model_geoms(model)
        low, high = bounds(model, geoms)
        return cls(model=model, geoms=tuple(geoms), low=low, high=high)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def spacing(self) -> float:
        return float(1.3 * max(self.high[1] - self.low[1], 0.2))

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        center = (self.low + self.high) / 2.0
        extent = float(max(np.max(self.high - self.low), 0.1))
        return center + extent * np.array([0.0, -1.2, 0.9]), center

    def copy(
        self,
        scene: viser.SceneApi,
        root: str,
        qpos: np.ndarray,
        *,
        offset: np.ndarray,
        ghost: bool,
        static: bool,
    ) -> MujocoCopy:
        return MujocoCopy(self, scene, root, qpos, offset=offset, ghost=ghost, static=static)


class MujocoCopy:
    """One candidate of a MuJoCo task: a frame per moving body, posed from ``mj_forward``."""

    def __init__(
        self,
        asset: MujocoAsset,
        scene: viser.SceneApi,
        root: str,
        qpos: np.ndarray,
        *,
        offset: np.ndarray,
        ghost: bool,
        static: bool,
    ) -> None:
        """Compute every row's body poses and add the nodes (static ones if ``static``)."""
        self.offset, self.ghost = np.asarray(offset, dtype=np.float64), ghost
        self.xpos, self.xquat = forward_poses(asset.model, qpos)
        self.rows = int(self.xpos.shape[0])
        self._root = scene.add_frame(root, show_axes=False, position=offset)
        self.bodies: dict[int, viser.FrameHandle] = {}
        for geom in asset.geoms:
            if geom.body_id == 0:
                # Planes of every side-by-side copy would overlap and flicker: draw one.
                if static and (geom.kind != "plane" or not np.any(offset)):
                    add_geom(scene, f"{root}/world/g{geom.geom_id}", geom, ghost=ghost)
                continue
            if geom.body_id not in self.bodies:
                self.bodies[geom.body_id] = scene.add_frame(
                    f"{root}/b{geom.body_id}", show_axes=False
                )
            add_geom(scene, f"{root}/b{geom.body_id}/g{geom.geom_id}", geom, ghost=ghost)
        self._track = 1 if asset.model.nbody > 1 else 0

    def show(self, step: int) -> None:
        i = min(max(step, 0), self.rows - 1)
        for body, handle in self.bodies.items():
            handle.position = self.xpos[i, body]
            handle.wxyz = self.xquat[i, body]

    def anchor(self, step: int) -> np.ndarray:
        i = min(max(step, 0), self.rows - 1)
        return np.asarray(self._root.position) + self.xpos[i, self._track]

    def remove(self) -> None:
        self._root.remove()  # removes the children with it
