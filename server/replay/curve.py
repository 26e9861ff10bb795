"""The scene of a 1-D task with no MuJoCo model: a car riding ``z = height(x)``.

``qpos[:, 0]`` is the car's ``x``; the landscape is a strip in the ``x-z`` plane, with a red
flag on the left peak and a green one on the right, as in the clips (``trainer.render.curve``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from server.replay.scene import HeightFn, ghost_opacity


def curve_pose(height: HeightFn, x: float) -> tuple[np.ndarray, np.ndarray]:
    """The car's pose at ``x``: on the curve ``z = height(x)`` in the ``x-z`` plane, along it.

    Returns:
        ``position`` ``(3,)`` and ``wxyz`` ``(4,)``: a rotation by ``-atan(h'(x))`` about ``y``,
        which turns ``+x`` into the tangent ``(cos a, 0, sin a)``.
    """
    eps = 1e-5
    z0, z, z1 = np.asarray(height(np.array([x - eps, x, x + eps])), dtype=np.float64)
    angle = float(np.arctan2(z1 - z0, 2 * eps))
    wxyz = np.array([np.cos(angle / 2), 0.0, -np.sin(angle / 2), 0.0])
    return np.array([x, 0.0, z]), wxyz


@dataclass(frozen=True, eq=False)
class CurveAsset:
    """A 1-D task: a car on ``z = height(x)``, ``qpos[:, 0] = x``."""

    height: HeightFn
    x_range: tuple[float, float]
    nq: None = None
    strip_half_width: float = 0.15
    samples: int = 200

    @property
    def spacing(self) -> float:
        return 3.0 * self.strip_half_width

    @property
    def car_size(self) -> np.ndarray:
        length = 0.1 * (self.x_range[1] - self.x_range[0])
        return np.array([length, 0.6 * length, 0.4 * length])

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        xs = np.linspace(*self.x_range, self.samples)
        zs = np.asarray(self.height(xs))
        center = np.array([xs.mean(), 0.0, (zs.min() + zs.max()) / 2])
        span = self.x_range[1] - self.x_range[0]
        return center + np.array([0.0, -1.3 * span, 0.3 * span]), center

    def landscape(self) -> tuple[np.ndarray, np.ndarray]:
        """The ground as a triangle strip ``(vertices, faces)``, ``y`` in ``+-half width``."""
        xs = np.linspace(*self.x_range, self.samples)
        zs = np.asarray(self.height(xs), dtype=np.float64)
        w = self.strip_half_width
        near = np.stack([xs, np.full_like(xs, -w), zs], axis=1)
        far = np.stack([xs, np.full_like(xs, w), zs], axis=1)
        vertices = np.concatenate([near, far]).astype(np.float32)
        i = np.arange(self.samples - 1)
        n = self.samples
        faces = np.concatenate(
            [np.stack([i, i + 1, i + n + 1], 1), np.stack([i, i + n + 1, i + n], 1)]
        )
        return vertices, faces.astype(np.uint32)

    def copy(
        self,
        scene: viser.SceneApi,
        root: str,
        qpos: np.ndarray,
        *,
        offset: np.ndarray,
        ghost: bool,
        static: bool,
    ) -> CurveCopy:
        return CurveCopy(self, scene, root, qpos, offset=offset, ghost=ghost, static=static)


_GROUND = (196, 176, 140)
_CAR = (40, 90, 160)
_FLAGS = ((220, 50, 50), (40, 160, 70))  # left peak red, right peak green, as in the clips


class CurveCopy:
    """One candidate of a 1-D task: a box riding the landscape."""

    def __init__(
        self,
        asset: CurveAsset,
        scene: viser.SceneApi,
        root: str,
        qpos: np.ndarray,
        *,
        offset: np.ndarray,
        ghost: bool,
        static: bool,
    ) -> None:
        """Add the landscape and flags (if ``static``) and the car."""
        self.offset, self.ghost = np.asarray(offset, dtype=np.float64), ghost
        self._height = asset.height
        self.x = np.clip(np.asarray(qpos, dtype=np.float64)[:, 0], *asset.x_range)
        self.rows = int(self.x.shape[0])
        self._root = scene.add_frame(root, show_axes=False, position=offset)
        if static:
            vertices, faces = asset.landscape()
            scene.add_mesh_simple(f"{root}/land", vertices, faces, color=_GROUND, side="double")
            pole = 0.15 * (asset.x_range[1] - asset.x_range[0])
            for k, (x, color) in enumerate(zip(asset.x_range, _FLAGS, strict=True)):
                z = float(np.asarray(asset.height(np.array([x])))[0])
                scene.add_cylinder(
                    f"{root}/pole{k}",
                    0.03 * pole,
                    pole,
                    (60, 60, 60),
                    position=(x, 0, z + pole / 2),
                )
                scene.add_box(
                    f"{root}/flag{k}", color, (0.3 * pole, 0.01, 0.2 * pole),
                    position=(x - np.sign(x) * 0.15 * pole, 0, z + 0.9 * pole),
                )  # fmt: skip
        size = asset.car_size
        self.car = scene.add_frame(f"{root}/car", show_axes=False)
        scene.add_box(
            f"{root}/car/body",
            _CAR,
            size,
            opacity=ghost_opacity(1.0, ghost),
            position=(0, 0, size[2] / 2),
        )

    def show(self, step: int) -> None:
        position, wxyz = curve_pose(self._height, float(self.x[min(max(step, 0), self.rows - 1)]))
        self.car.position = position
        self.car.wxyz = wxyz

    def anchor(self, step: int) -> np.ndarray:
        return np.asarray(self._root.position) + np.asarray(self.car.position)

    def remove(self) -> None:
        self._root.remove()
