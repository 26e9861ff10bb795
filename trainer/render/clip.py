"""Encode frames into an H.264 MP4 plus a poster frame, each file appearing atomically."""

from __future__ import annotations

import collections
import itertools
import logging
import os
import uuid
from collections.abc import Generator, Iterable, Sized
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np

from trainer.render.base import Renderer, RenderSettings, clip_indices

logger = logging.getLogger(__name__)

# Frames go to ffmpeg in bursts of this many: one frame per write wakes ffmpeg's threads
# for every frame, which costs about a quarter of its CPU time at 240x240 (see
# benchmarks/RESULTS.md). 16 frames of 240x240 are 2.8 MB.
_FRAMES_PER_WRITE = 16


@dataclass(frozen=True)
class ClipInfo:
    """What was written for one clip."""

    frames: int
    """Number of video frames."""
    width: int
    """Frame width in pixels."""
    height: int
    """Frame height in pixels."""
    bytes: int
    """Size of the MP4 file."""
    seconds: float
    """Play time, ``frames / fps``."""


def _temp_path(path: Path) -> Path:
    """A unique hidden name beside ``path`` with the same suffix (ffmpeg and imageio go by it)."""
    return path.with_name(f".{path.stem}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def _check_frame(frame: np.ndarray, shape: tuple[int, ...]) -> None:
    if frame.shape != shape or frame.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 {shape}, got {frame.dtype} {frame.shape}")


class _PosterPicker:
    """Keeps frame ``index``, or with no index the middle frame of a stream of unknown length."""

    def __init__(self, index: int | None) -> None:
        self._index = index
        self._kept: np.ndarray | None = None
        # Without an index: frames count//2 .. count-1, so the middle one is first at the end.
        self._pending: collections.deque[np.ndarray] = collections.deque()

    def offer(self, position: int, frame: np.ndarray) -> None:
        if self._index is None:
            self._pending.append(frame.copy())
            while len(self._pending) > position + 1 - (position + 1) // 2:
                self._pending.popleft()
        elif position == self._index or self._kept is None:
            self._kept = frame.copy()

    @property
    def poster(self) -> np.ndarray:
        return self._pending[0] if self._index is None else self._kept


def _open_encoder(
    path: Path, *, width: int, height: int, fps: int, crf: int, preset: str, x264_params: str
) -> Generator[None, np.ndarray | None, None]:
    """A primed imageio-ffmpeg writer: ``send`` it frames, then ``close`` it."""
    # One encoder thread: pools run a worker per core. fast_bilinear: the cheapest chroma
    # subsampling for RGB -> yuv420p, about 0.1 ms a frame less than the default.
    params = ["-crf", str(crf), "-preset", preset, "-threads", "1"]
    params += ["-sws_flags", "fast_bilinear", "-movflags", "+faststart"]
    if x264_params:
        params += ["-x264-params", x264_params]
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p",
        quality=None,
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=params,
    )
    writer.send(None)
    return writer


def write_clip(
    frames: Iterable[np.ndarray],
    *,
    mp4_path: Path,
    poster_path: Path,
    fps: int,
    crf: int,
    preset: str = "superfast",
    x264_params: str = "",
    poster_index: int | None = None,
) -> ClipInfo:
    """Encode ``frames`` to H.264 MP4 and save a poster frame from the middle.

    Both files are written under temporary names beside their targets and moved into place
    with ``os.replace`` (poster first, then the clip), so a reader never sees half a file. If
    anything fails, including the ``frames`` iterator raising, the temporary files are removed
    and no final file is created or changed.

    Args:
        frames: ``(H, W, 3)`` uint8 frames, all of one size (``H`` and ``W`` even).
        mp4_path: Where the clip goes.
        poster_path: Where the poster goes; its suffix (``.jpg``, ``.png``) picks the format.
        fps: Frames per second.
        crf: H.264 constant rate factor.
        preset: libx264 speed preset.
        x264_params: Extra ``-x264-params``, ``key=value:key=value``.
        poster_index: Which frame is the poster; default the middle one.

    Returns:
        The clip's :class:`ClipInfo`.
    """
    mp4_path, poster_path = Path(mp4_path), Path(poster_path)
    tmp_mp4, tmp_poster = _temp_path(mp4_path), _temp_path(poster_path)
    if poster_index is None and isinstance(frames, Sized):
        poster_index = len(frames) // 2
    picker = _PosterPicker(poster_index)
    iterator = iter(frames)
    writer = None
    try:
        first = next(iterator, None)
        if first is None:
            raise ValueError("a clip needs at least one frame")
        shape = first.shape
        _check_frame(first, (shape[0], shape[1], 3))
        height, width = shape[:2]
        writer = _open_encoder(
            tmp_mp4,
            width=width,
            height=height,
            fps=fps,
            crf=crf,
            preset=preset,
            x264_params=x264_params,
        )
        # Copied in, so a renderer may reuse its frame buffer; rawvideo frames just concatenate.
        burst = np.empty((_FRAMES_PER_WRITE, *shape), np.uint8)
        count = 0
        for frame in itertools.chain([first], iterator):
            _check_frame(frame, shape)
            burst[count % _FRAMES_PER_WRITE] = frame
            if count % _FRAMES_PER_WRITE == _FRAMES_PER_WRITE - 1:
                writer.send(burst)  # returns once ffmpeg has it all: burst is free again
            picker.offer(count, frame)
            count += 1
        if count % _FRAMES_PER_WRITE:
            writer.send(burst[: count % _FRAMES_PER_WRITE])
        writer.close()
        writer = None
        if not tmp_mp4.exists() or tmp_mp4.stat().st_size == 0:
            raise RuntimeError(f"ffmpeg wrote no output for {mp4_path}")
        extra = {"quality": 90} if poster_path.suffix.lower() in (".jpg", ".jpeg") else {}
        iio.imwrite(tmp_poster, picker.poster, **extra)
        size = tmp_mp4.stat().st_size
        os.replace(tmp_poster, poster_path)
        os.replace(tmp_mp4, mp4_path)
    except BaseException:
        if writer is not None:
            writer.close()
        tmp_mp4.unlink(missing_ok=True)
        tmp_poster.unlink(missing_ok=True)
        raise
    logger.debug("wrote %s: %d frames, %d bytes", mp4_path, count, size)
    return ClipInfo(frames=count, width=width, height=height, bytes=size, seconds=count / fps)


def render_clip(
    renderer: Renderer,
    qpos: np.ndarray,
    *,
    dt: float,
    mp4_path: Path,
    poster_path: Path,
    settings: RenderSettings,
) -> ClipInfo:
    """Render the clip of one qpos record and write it with :func:`write_clip`.

    Args:
        renderer: Any :class:`Renderer` built for ``settings``.
        qpos: ``(T + 1, nq)`` positions, the trajectory's record.
        dt: Seconds between rows of ``qpos`` (the environment's control step).
        mp4_path: Where the clip goes.
        poster_path: Where the poster goes.
        settings: Clip timing and encoding.

    Returns:
        The clip's :class:`ClipInfo`.
    """
    qpos = np.asarray(qpos)
    indices = clip_indices(qpos.shape[0], dt, settings)
    return write_clip(
        renderer.frames(qpos[indices]),
        mp4_path=mp4_path,
        poster_path=poster_path,
        fps=settings.fps,
        crf=settings.crf,
        preset=settings.preset,
        x264_params=settings.x264_params,
        poster_index=len(indices) // 2,
    )
