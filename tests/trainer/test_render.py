"""Clips from stored qpos: timing, encoding, atomic writes, renderers, the process pool."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

# Before anything imports mujoco: trainer.render picks the headless GL backend.
from trainer import gl
from trainer.render import (
    ClipJob,
    CurveRenderer,
    RenderSettings,
    clip_indices,
    presets,
    render_batch,
    render_clip,
    write_clip,
)
from trainer.types import Trajectory

SETTINGS = RenderSettings()
FACTORIES = "trainer.render.presets"


def decode(path: Path) -> tuple[dict, np.ndarray]:
    """All frames of an MP4, ``(n, H, W, 3)``, with imageio-ffmpeg's reader."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    width, height = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]
    return meta, np.stack(frames)


def moving_square(count: int, size: int = 64) -> Iterator[np.ndarray]:
    for i in range(count):
        frame = np.full((size, size, 3), 30, np.uint8)
        frame[20:40, i % (size - 20) : i % (size - 20) + 20] = (250, 200, 40)
        yield frame


def rollout_qpos(env_id: str, steps: int, seed: int = 0) -> tuple[np.ndarray, float]:
    """``(steps + 1, nq)`` qpos of a random-action rollout, and the env's ``dt``."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    data = env.unwrapped.data
    rows = [data.qpos.copy()]
    for _ in range(steps):
        env.step(env.action_space.sample())
        rows.append(data.qpos.copy())
    dt = env.unwrapped.dt
    env.close()
    return np.array(rows), dt


# ---- GL choice ---------------------------------------------------------------------------


def test_configure_gl_keeps_the_users_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    assert gl.configure_gl() == "egl"
    assert gl.os.environ["PYOPENGL_PLATFORM"] == "egl"


@pytest.mark.parametrize(
    ("gpu", "libs", "expected"),
    [
        (False, {"OSMesa", "EGL"}, "osmesa"),
        (False, {"EGL"}, "egl"),
        (True, {"OSMesa", "EGL"}, "egl"),
    ],
)
def test_configure_gl_picks_osmesa_on_a_cpu_machine(
    monkeypatch: pytest.MonkeyPatch, gpu: bool, libs: set[str], expected: str
) -> None:
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(gl, "_has_gpu", lambda: gpu)
    monkeypatch.setattr(gl, "_has_library", lambda name: name in libs)
    assert gl.configure_gl() == expected
    assert gl.os.environ["MUJOCO_GL"] == expected
    assert gl.os.environ["PYOPENGL_PLATFORM"] == expected


# ---- settings and timing -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("rows", "dt", "frames"),
    [
        (1001, 0.05, 240),  # 50 s episode: subsampled to max_seconds = 8 s
        (51, 0.02, 60),  # 1 s episode: slowed down to min_seconds = 2 s
        (100, 0.05, 150),  # 5 s episode: real time
    ],
)
def test_clip_indices_clamp_duration(rows: int, dt: float, frames: int) -> None:
    indices = clip_indices(rows, dt, SETTINGS)
    assert len(indices) == frames
    assert indices[0] == 0 and indices[-1] == rows - 1
    assert np.all(np.diff(indices) >= 0)


def test_settings_reject_odd_sizes() -> None:
    with pytest.raises(ValueError, match="even"):
        RenderSettings(width=241)


# ---- write_clip --------------------------------------------------------------------------


def test_write_clip_writes_decodable_mp4_and_poster(tmp_path: Path) -> None:
    info = write_clip(
        moving_square(45),
        mp4_path=tmp_path / "c.mp4",
        poster_path=tmp_path / "c.jpg",
        fps=30,
        crf=28,
    )
    meta, frames = decode(tmp_path / "c.mp4")
    assert frames.shape == (45, 64, 64, 3)
    assert meta["codec"].startswith("h264")
    assert (info.frames, info.width, info.height) == (45, 64, 64)
    assert info.bytes == (tmp_path / "c.mp4").stat().st_size
    assert info.seconds == pytest.approx(1.5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.jpg", "c.mp4"]  # no temp files


@pytest.mark.parametrize("count", [7, 8])
def test_poster_is_the_middle_frame_of_an_unsized_stream(tmp_path: Path, count: int) -> None:
    shades = [np.full((16, 16, 3), 20 * i, np.uint8) for i in range(count)]
    write_clip(
        iter(shades), mp4_path=tmp_path / "c.mp4", poster_path=tmp_path / "c.png", fps=30, crf=28
    )
    import imageio.v3 as iio

    np.testing.assert_array_equal(iio.imread(tmp_path / "c.png"), shades[count // 2])


def test_crash_mid_write_leaves_no_file(tmp_path: Path) -> None:
    (tmp_path / "old.mp4").write_bytes(b"previous clip")

    def frames() -> Iterator[np.ndarray]:
        yield from moving_square(10)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="renderer died"):
        write_clip(
            frames(), mp4_path=tmp_path / "c.mp4", poster_path=tmp_path / "c.jpg", fps=30, crf=28
        )
    with pytest.raises(RuntimeError, match="renderer died"):
        write_clip(
            frames(), mp4_path=tmp_path / "old.mp4", poster_path=tmp_path / "o.jpg", fps=30, crf=28
        )
    assert [p.name for p in tmp_path.iterdir()] == ["old.mp4"]
    assert (tmp_path / "old.mp4").read_bytes() == b"previous clip"


# ---- renderers ---------------------------------------------------------------------------


def test_curve_renderer_car_moves_with_x() -> None:
    renderer = presets.mountain_car(SETTINGS)
    xs = np.array([[-0.9], [-0.5], [0.0], [0.4]])
    frames = np.stack(list(renderer.frames(xs)))
    assert frames.shape == (4, 240, 240, 3) and frames.dtype == np.uint8
    assert frames[0].std() > 20
    background = renderer._background
    centroids = []
    for frame in frames:
        changed = np.any(frame != background, axis=2)
        assert 50 < changed.sum() < 2000  # the car, and only the car
        centroids.append(np.argwhere(changed)[:, 1].mean())
    assert np.all(np.diff(centroids) > 10)  # the car is drawn further right as x grows


def test_curve_renderer_finds_both_peaks() -> None:
    renderer = CurveRenderer(lambda x: -((x**2 - 1) ** 2), (-1.5, 1.5), SETTINGS)
    assert renderer.peaks == pytest.approx([-1.0, 1.0], abs=0.01)
    renderer = presets.mountain_car(SETTINGS)
    assert renderer.peaks == pytest.approx([-1.2, np.pi / 6], abs=0.01)


def check_clip(tmp_path: Path, name: str, qpos: np.ndarray, dt: float, factory) -> np.ndarray:
    with factory(SETTINGS) as renderer:
        info = render_clip(
            renderer,
            qpos,
            dt=dt,
            mp4_path=tmp_path / f"{name}.mp4",
            poster_path=tmp_path / f"{name}.jpg",
            settings=SETTINGS,
        )
    _, frames = decode(tmp_path / f"{name}.mp4")
    assert frames.shape == (len(clip_indices(len(qpos), dt, SETTINGS)), 240, 240, 3)
    assert info.frames == len(frames)
    assert (tmp_path / f"{name}.jpg").stat().st_size > 1000
    assert frames.reshape(len(frames), -1).std(axis=1).min() > 10  # no blank frame
    motion = np.abs(frames[1:].astype(np.int16) - frames[:-1]).mean(axis=(1, 2, 3))
    assert motion.max() > 0.5  # consecutive frames differ when qpos moves
    return frames


@pytest.mark.gl
def test_half_cheetah_clip(tmp_path: Path) -> None:
    qpos, dt = rollout_qpos("HalfCheetah-v5", 60)
    frames = check_clip(tmp_path, "cheetah", qpos, dt, presets.half_cheetah)
    assert len(frames) == 92  # 61 rows x 0.05 s = 3.05 s, real time: round(91.5) frames


@pytest.mark.gl
def test_reacher_clip_is_slowed_to_two_seconds(tmp_path: Path) -> None:
    qpos, dt = rollout_qpos("Reacher-v5", 50)
    frames = check_clip(tmp_path, "reacher", qpos, dt, presets.reacher)
    assert len(frames) == 60
    static = np.repeat(qpos[:1], 5, axis=0)
    with presets.reacher(SETTINGS) as renderer:
        still = np.stack(list(renderer.frames(static)))
    assert np.all(still == still[0])  # same qpos, same picture


@pytest.mark.gl
def test_camera_follows_the_cheetah() -> None:
    qpos = np.zeros((2, 9))
    qpos[1, 0] = 25.0  # 25 m further along x: out of any fixed view
    with presets.half_cheetah(SETTINGS) as renderer:
        frames = np.stack(list(renderer.frames(qpos))).astype(np.int16)
    for frame in frames:
        body = frame[..., 0] - frame[..., 2] > 40  # tan and pink body; floor and sky are grey
        assert body.sum() > 300
        assert abs(np.argwhere(body)[:, 1].mean() - SETTINGS.width / 2) < 30


# ---- batches -----------------------------------------------------------------------------


def test_clip_job_needs_one_source(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="qpos"):
        ClipJob(
            tmp_path / "a.mp4", tmp_path / "a.jpg", 0.05, renderer_factory=f"{FACTORIES}:reacher"
        )


@pytest.mark.gl
def test_render_batch_in_two_processes(tmp_path: Path) -> None:
    cheetah, cheetah_dt = rollout_qpos("HalfCheetah-v5", 40)
    reacher, reacher_dt = rollout_qpos("Reacher-v5", 30)
    Trajectory(
        obs=np.zeros((31, 1)),
        actions=np.zeros((30, 1)),
        qpos=reacher,
        qvel=np.zeros_like(reacher),
        basic_costs=np.zeros(30),
        target_costs=np.zeros(30),
    ).save(str(tmp_path / "reacher.npz"))

    def out(name: str) -> dict[str, Path]:
        return {"mp4_path": tmp_path / f"{name}.mp4", "poster_path": tmp_path / f"{name}.jpg"}

    jobs = [
        ClipJob(
            **out(f"c{i}"),
            dt=cheetah_dt,
            qpos=cheetah[i:],
            renderer_factory=f"{FACTORIES}:half_cheetah",
        )
        for i in range(3)
    ]
    jobs.append(
        ClipJob(
            **out("r"),
            dt=reacher_dt,
            qpos_path=tmp_path / "reacher.npz",
            renderer_factory=f"{FACTORIES}:reacher",
        )
    )
    jobs.append(
        ClipJob(
            **out("x"),
            dt=cheetah_dt,
            qpos=cheetah,
            model_xml=presets.gymnasium_asset("half_cheetah.xml"),
        )
    )
    jobs.append(
        ClipJob(
            **out("m"),
            dt=0.1,
            qpos=np.linspace(-1.0, 0.5, 40)[:, None],
            renderer_factory=f"{FACTORIES}:mountain_car",
        )
    )
    infos = render_batch(jobs, processes=2)
    expected = [len(clip_indices(len(job.load_qpos()), job.dt, SETTINGS)) for job in jobs]
    assert [info.frames for info in infos] == expected
    for job in jobs:
        assert decode(job.mp4_path)[1].shape[0] == expected[jobs.index(job)]
        assert job.poster_path.exists()

    bad = ClipJob(**out("bad"), dt=0.05, qpos=cheetah, renderer_factory=f"{FACTORIES}:nope")
    with pytest.raises(AttributeError, match="nope"):
        render_batch([bad], processes=1)
    assert not (tmp_path / "bad.mp4").exists()
