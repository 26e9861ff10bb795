"""Settings, the ``Renderer`` seam and the clip's frame schedule (no GL, no mujoco import)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class CameraSettings:
    """A free camera: fixed, or with its lookat following one body.

    ``distance``, ``elevation`` and ``azimuth`` place the camera around the lookat point as in
    MuJoCo's ``mjvCamera`` (degrees; elevation ``-90`` looks straight down, azimuth ``90``
    looks along ``+y``, i.e. at the ``x-z`` plane from the side).
    """

    distance: float = 3.0
    """Camera distance from the lookat point, in metres."""
    elevation: float = -15.0
    """Camera elevation in degrees, negative looks down."""
    azimuth: float = 90.0
    """Camera azimuth in degrees."""
    lookat: tuple[float, float, float] | None = None
    """A fixed lookat point; ``None`` follows the tracked body."""
    follow_height: bool = False
    """Follow the tracked body's height too (else the height it has at ``qpos0``)."""

    def __post_init__(self) -> None:
        if self.distance <= 0:
            raise ValueError(f"distance must be positive, got {self.distance}")
        if self.lookat is not None:
            if len(self.lookat) != 3:
                raise ValueError(f"lookat must be (x, y, z), got {self.lookat}")
            # A tuple of floats whatever was passed, so settings stay hashable (renderer keys).
            object.__setattr__(self, "lookat", tuple(float(v) for v in self.lookat))

    @property
    def tracking(self) -> bool:
        """Whether the lookat follows a body."""
        return self.lookat is None


TRACKING_SIDE_VIEW = CameraSettings()
"""The default: a side view following the root body, for locomotion tasks."""


@dataclass(frozen=True)
class RenderSettings:
    """How clips are rendered and encoded; defaults are what Winnow shows people.

    Clip timing: a trajectory of ``n`` qpos rows, ``dt`` seconds apart, lasts ``n * dt``
    seconds. Its clip lasts that long clamped to ``[min_seconds, max_seconds]``: long episodes
    are subsampled (played faster), short ones are played at real time, or slowed down so that
    a clip never lasts less than ``min_seconds``.
    """

    width: int = 240
    """Frame width in pixels (even, for yuv420p)."""
    height: int = 240
    """Frame height in pixels (even, for yuv420p)."""
    fps: int = 30
    """Frames per second of the clip."""
    max_seconds: float = 8.0
    """Longest clip; longer episodes are subsampled to last this long."""
    min_seconds: float = 2.0
    """Shortest clip; shorter episodes are slowed down to last this long."""
    shadows: bool = False
    """MuJoCo's mjRND_SHADOW scene flag (with reflections, off is ~10x faster on a CPU)."""
    reflections: bool = False
    """MuJoCo's mjRND_REFLECTION scene flag (see ``shadows``)."""
    multisamples: int = 0
    """MSAA samples per pixel (MuJoCo's default is 4; 0 is ~2.7x faster on a CPU, edges jaggier)."""
    crf: int = 28
    """H.264 constant rate factor, 0 (lossless) to 51 (worst)."""
    preset: str = "superfast"
    """libx264 speed preset (superfast: ~0.5 ms of CPU per 240x240 frame)."""
    x264_params: str = "subme=0:mbtree=1:rc-lookahead=10"
    """Extra libx264 options: full-pel motion search, and the macroblock tree (~25% smaller)."""
    camera: CameraSettings = field(default_factory=CameraSettings)
    """The camera; task renderers for arm tasks use their own fixed view."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if value <= 0 or value % 2:
                raise ValueError(f"{name} must be a positive even number, got {value}")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        if not 0 < self.min_seconds <= self.max_seconds:
            raise ValueError("need 0 < min_seconds <= max_seconds")
        if not 0 <= self.multisamples <= 16:
            raise ValueError(f"multisamples must be in [0, 16], got {self.multisamples}")
        if not 0 <= self.crf <= 51:
            raise ValueError(f"crf must be in [0, 51], got {self.crf}")


@runtime_checkable
class Renderer(Protocol):
    """Turns a qpos record into frames."""

    def frames(self, qpos: np.ndarray) -> Iterator[np.ndarray]:
        """Yield one ``(H, W, 3)`` uint8 frame per row of ``qpos`` ``(n, nq)``, in order."""
        ...


def clip_seconds(rows: int, dt: float, settings: RenderSettings) -> float:
    """How long the clip of ``rows`` qpos rows, ``dt`` seconds apart, lasts."""
    return min(max(rows * dt, settings.min_seconds), settings.max_seconds)


def clip_indices(rows: int, dt: float, settings: RenderSettings) -> np.ndarray:
    """Which qpos row each clip frame shows.

    Frames are spread evenly from the first row to the last, so the clip always shows the
    start and the end; rows repeat when the clip is slowed down and are skipped when it is
    sped up (see :class:`RenderSettings` for the timing rule).

    Args:
        rows: Number of qpos rows, ``T + 1`` for a trajectory of ``T`` steps.
        dt: Seconds between consecutive rows (the environment's control step).
        settings: Clip timing (``fps``, ``min_seconds``, ``max_seconds``).

    Returns:
        ``(frames,)`` int64 row indices, non-decreasing.
    """
    if rows < 1:
        raise ValueError("need at least one qpos row")
    if dt <= 0:
        raise ValueError(f"dt must be positive, got {dt}")
    frames = max(1, round(clip_seconds(rows, dt, settings) * settings.fps))
    return np.rint(np.linspace(0, rows - 1, frames)).astype(np.int64)
