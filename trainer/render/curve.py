"""``CurveRenderer``: a car on a 1-D landscape ``y = height_fn(x)``, drawn with plain numpy.

For mountain-car tasks, which have no MuJoCo model: ``qpos[:, 0]`` is the car's ``x``.
The landscape, sky and flags are drawn once; each frame copies them and fills the car's
polygons inside their bounding boxes, so a frame costs a few tens of microseconds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import numpy as np

from trainer.render.base import RenderSettings

HeightFn = Callable[[np.ndarray], np.ndarray]

_SKY = (235, 242, 250)
_GROUND = (196, 176, 140)
_OUTLINE = (90, 70, 50)
_CAR = (40, 90, 160)
_WHEEL = (30, 30, 30)
_POLE = (60, 60, 60)
_FLAG_COLORS = ((220, 50, 50), (40, 160, 70))  # left peak red, right peak green
_SAMPLES = 512


def _find_peaks(xs: np.ndarray, ys: np.ndarray, count: int = 2) -> list[float]:
    """The ``count`` highest local maxima of a sampled curve (ends included), left to right."""
    left = np.r_[-np.inf, ys[:-1]]
    right = np.r_[ys[1:], -np.inf]
    maxima = np.flatnonzero((ys >= left) & (ys > right))
    best = maxima[np.argsort(ys[maxima])[::-1][:count]]
    return sorted(float(xs[i]) for i in best)


def _fill_convex(img: np.ndarray, verts: np.ndarray, color: tuple[int, int, int]) -> None:
    """Fill a convex polygon, ``verts`` ``(k, 2)`` in pixel ``(col, row)`` coordinates."""
    height, width = img.shape[:2]
    c0, r0 = np.floor(verts.min(axis=0)).astype(int)
    c1, r1 = np.ceil(verts.max(axis=0)).astype(int)
    c0, r0, c1, r1 = max(c0, 0), max(r0, 0), min(c1, width), min(r1, height)
    if c0 >= c1 or r0 >= r1:
        return
    cols, rows = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
    nxt = np.roll(verts, -1, axis=0)
    # Inside a convex polygon, the cross product of each edge with (point - edge start)
    # has the same sign for every edge.
    cross = (nxt[:, 0, None, None] - verts[:, 0, None, None]) * (rows - verts[:, 1, None, None]) - (
        nxt[:, 1, None, None] - verts[:, 1, None, None]
    ) * (cols - verts[:, 0, None, None])
    inside = np.all(cross >= 0, axis=0) | np.all(cross <= 0, axis=0)
    img[r0:r1, c0:c1][inside] = color


def _fill_disk(img: np.ndarray, center: np.ndarray, radius: float, color: tuple[int, ...]) -> None:
    height, width = img.shape[:2]
    c0, r0 = np.floor(center - radius).astype(int)
    c1, r1 = np.ceil(center + radius).astype(int)
    c0, r0, c1, r1 = max(c0, 0), max(r0, 0), min(c1, width), min(r1, height)
    if c0 >= c1 or r0 >= r1:
        return
    cols, rows = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
    inside = (cols - center[0]) ** 2 + (rows - center[1]) ** 2 <= radius**2
    img[r0:r1, c0:c1][inside] = color


class CurveRenderer:
    """Draws a car riding ``y = height_fn(x)`` over ``x_range``, with a flag on each peak."""

    def __init__(
        self,
        height_fn: HeightFn,
        x_range: tuple[float, float],
        settings: RenderSettings,
        *,
        peaks: Sequence[float] | None = None,
    ) -> None:
        """Draw the static background once.

        Args:
            height_fn: Vectorized landscape height, ``(n,)`` x values to ``(n,)`` heights.
            x_range: ``(x_min, x_max)`` shown, the car's reachable interval.
            settings: Frame size (the camera and scene flags do not apply).
            peaks: Where to plant the flags; default: the two highest local maxima.
        """
        x_min, x_max = map(float, x_range)
        if not x_max > x_min:
            raise ValueError(f"x_range must be increasing, got {x_range}")
        self.settings = settings
        self._height_fn = height_fn
        self._x_range = (x_min, x_max)
        xs = np.linspace(x_min, x_max, _SAMPLES)
        ys = np.asarray(height_fn(xs), dtype=np.float64)
        span = x_max - x_min
        self._car_length = 0.12 * span
        self._flag_height = 0.15 * span
        self.peaks = list(peaks) if peaks is not None else _find_peaks(xs, ys)

        # One uniform scale for x and y, so slopes look as steep as they are.
        width, height = settings.width, settings.height
        margin = 0.05 * min(width, height)
        y_low, y_high = float(ys.min()), float(ys.max()) + self._flag_height
        y_span = max(y_high - y_low, 1e-9)
        self._scale = min((width - 2 * margin) / span, (height - 2 * margin) / y_span)
        self._col0 = (width - span * self._scale) / 2 - x_min * self._scale
        self._row0 = (height + y_span * self._scale) / 2 + y_low * self._scale
        self._background = self._draw_background()

    def _to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World ``(k, 2)`` ``(x, y)`` to pixel ``(col, row)``, rows growing downward."""
        return np.stack(
            [self._col0 + points[:, 0] * self._scale, self._row0 - points[:, 1] * self._scale],
            axis=1,
        )

    def _draw_background(self) -> np.ndarray:
        width, height = self.settings.width, self.settings.height
        img = np.empty((height, width, 3), dtype=np.uint8)
        img[:] = _SKY
        x_min, x_max = self._x_range
        col_x = (np.arange(width) + 0.5 - self._col0) / self._scale
        col_x = np.clip(col_x, x_min, x_max)
        ground_row = self._row0 - np.asarray(self._height_fn(col_x), dtype=np.float64) * self._scale
        slope = np.gradient(ground_row)  # pixels per column
        rows = np.arange(height)[:, None] + 0.5
        img[rows > ground_row[None, :]] = _GROUND
        # Perpendicular distance to the curve ~ vertical distance * cos(slope angle).
        outline = np.abs(rows - ground_row[None, :]) / np.sqrt(1 + slope**2)[None, :] < 1.2
        img[outline] = _OUTLINE
        for x_peak, color in zip(self.peaks, _FLAG_COLORS * len(self.peaks), strict=False):
            self._draw_flag(img, x_peak, color)
        return img

    def _draw_flag(self, img: np.ndarray, x_peak: float, color: tuple[int, int, int]) -> None:
        base = float(self._height_fn(np.array([x_peak]))[0])
        pole_w = max(0.004 * (self._x_range[1] - self._x_range[0]), 0.6 / self._scale)
        top = base + self._flag_height
        pole = np.array(
            [[x_peak - pole_w, base], [x_peak + pole_w, base], [x_peak + pole_w, top],
             [x_peak - pole_w, top]]
        )  # fmt: skip
        _fill_convex(img, self._to_pixels(pole), _POLE)
        # The pennant points inward, towards the middle of the range.
        sign = 1.0 if x_peak <= np.mean(self._x_range) else -1.0
        size = 0.4 * self._flag_height
        pennant = np.array(
            [[x_peak, top], [x_peak, top - size], [x_peak + sign * 1.2 * size, top - size / 2]]
        )
        _fill_convex(img, self._to_pixels(pennant), color)

    def _draw_car(self, img: np.ndarray, x: float) -> None:
        eps = 1e-4 * (self._x_range[1] - self._x_range[0])
        heights = np.asarray(self._height_fn(np.array([x - eps, x, x + eps])), dtype=np.float64)
        angle = np.arctan2(heights[2] - heights[0], 2 * eps)
        tangent = np.array([np.cos(angle), np.sin(angle)])
        normal = np.array([-np.sin(angle), np.cos(angle)])
        ground = np.array([x, heights[1]])
        length, wheel = self._car_length, 0.14 * self._car_length
        body_h = 0.4 * length
        corners = np.array([[-0.5, 0.0], [0.5, 0.0], [0.5, 1.0], [-0.5, 1.0]])
        body = (
            ground
            + (corners[:, :1] * length) * tangent
            + (wheel + corners[:, 1:] * body_h) * normal
        )
        _fill_convex(img, self._to_pixels(body), _CAR)
        for offset in (-0.3, 0.3):
            center = ground + offset * length * tangent + wheel * normal
            _fill_disk(img, self._to_pixels(center[None])[0], wheel * self._scale, _WHEEL)

    def frames(self, qpos: np.ndarray) -> Iterator[np.ndarray]:
        """Yield one ``(height, width, 3)`` uint8 frame per row; ``qpos[:, 0]`` is ``x``."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] < 1:
            raise ValueError(f"qpos must be (n, nq >= 1), got {qpos.shape}")
        for x in np.clip(qpos[:, 0], *self._x_range):
            img = self._background.copy()
            self._draw_car(img, float(x))
            yield img
