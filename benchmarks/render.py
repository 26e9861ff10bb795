"""Clip rendering speed: Winnow's path against bare ``mujoco.Renderer`` and gymnasium's default.

For HalfCheetah-v5, Reacher-v5 (random-action rollouts) and the mountain-car curve renderer,
at 240x240, it measures in one run:

* bare: a ``mujoco.Renderer`` loop with the same scene flags (shadows and reflections off)
  and the same camera: set qpos, ``mj_forward``, ``update_scene``, ``render``; no encoding;
  for the curve task, ``CurveRenderer.frames`` alone.
* Winnow: ``render_clip``: the same rendering plus H.264 encoding and the atomic writes.
* gymnasium default: ``gym.make(env_id, render_mode="rgb_array", width=240, height=240)``,
  ``set_state`` then ``render()`` (its default camera, shadows and reflections on).

"Per core" is frames per CPU-second: this process's CPU time plus its ffmpeg children's,
which is what bounds a pool with one worker per core. The wall figure is one process, with
ffmpeg free to run on another core. Each measurement is repeated (bare and Winnow
interleaved) and the median kept: this machine's speed drifts by 10-20% within minutes.
Finally, a batch of candidates is rendered with ``render_batch`` and timed end to end.

    python benchmarks/render.py                     # about a minute on 2 cores
    python benchmarks/render.py --multisamples 4    # with MuJoCo's default 4x MSAA
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
# As in render_batch's workers, so that every path here is measured on one core's terms.
os.environ.setdefault("LP_NUM_THREADS", "1")

# trainer.render chooses MUJOCO_GL; it must come before anything imports mujoco.
from trainer.render import (
    GL_BACKEND,
    ClipJob,
    MujocoRenderer,
    RenderSettings,
    presets,
    render_batch,
    render_clip,
)

# isort: split
import mujoco
import numpy as np
from gymnasium.error import DependencyNotInstalled

logger = logging.getLogger("benchmarks.render")

SETTINGS = RenderSettings()
FACTORIES = "trainer.render.presets"


@dataclass(frozen=True)
class Task:
    name: str
    factory: str  # function name in trainer.render.presets
    gym_id: str  # gymnasium id for the rgb_array baseline (and MuJoCo rollouts)
    mujoco: bool = True


TASKS = (
    Task("HalfCheetah-v5", "half_cheetah", "HalfCheetah-v5"),
    Task("Reacher-v5", "reacher", "Reacher-v5"),
    Task("mountain car (curve)", "mountain_car", "MountainCarContinuous-v0", mujoco=False),
)


@dataclass(frozen=True)
class Timing:
    frames: int
    wall_s: float
    cpu_s: float  # this process (all threads) plus finished children (ffmpeg)

    @property
    def fps_per_core(self) -> float:
        return self.frames / self.cpu_s

    @property
    def fps_wall(self) -> float:
        return self.frames / self.wall_s


def timed(fn: Callable[[], int]) -> Timing:
    """Run ``fn`` (returns frames made) and measure wall and CPU time, children included."""
    child0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    frames = fn()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    child1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    child = (child1.ru_utime + child1.ru_stime) - (child0.ru_utime + child0.ru_stime)
    return Timing(frames, wall, cpu + child)


def rollout_qpos(env_id: str, steps: int, seed: int) -> np.ndarray:
    """``(steps + 1, nq)`` qpos of a random-action rollout (reset when an episode ends)."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rows = [env.unwrapped.data.qpos.copy()]
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        rows.append(env.unwrapped.data.qpos.copy())
    env.close()
    return np.array(rows)


def curve_qpos(steps: int) -> np.ndarray:
    """The car swinging between both ends of the range."""
    low, high = presets.MOUNTAIN_CAR_X_RANGE
    phase = np.linspace(0, 4 * np.pi, steps + 1)
    return (low + (high - low) * (0.5 - 0.5 * np.cos(phase)))[:, None]


def bare_mujoco(
    winnow_renderer: MujocoRenderer,
    qpos: np.ndarray,
    *,
    shadows_and_reflections: bool = False,
    multisamples: int | None = None,
) -> tuple[Callable[[], int], Callable[[], None]]:
    """A bare ``mujoco.Renderer`` loop on the same model, flags and camera as Winnow's.

    Returns:
        The loop (returns frames rendered) and the renderer's ``close``.
    """
    model = winnow_renderer.model
    data = mujoco.MjData(model)
    # Read once, by the new context; by default the same as Winnow's.
    model.vis.quality.offsamples = SETTINGS.multisamples if multisamples is None else multisamples
    renderer = mujoco.Renderer(model, height=SETTINGS.height, width=SETTINGS.width)
    model.vis.quality.offsamples = SETTINGS.multisamples
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows_and_reflections
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows_and_reflections
    camera = winnow_renderer._camera  # same placement; lookat updated like Winnow's
    track = winnow_renderer._track_id

    def run() -> int:
        for row in qpos:
            data.qpos[:] = row
            mujoco.mj_forward(model, data)
            if track >= 0:
                camera.lookat[:2] = data.xpos[track][:2]
            renderer.update_scene(data, camera=camera)
            renderer.render()
        return len(qpos)

    return run, renderer.close


def gym_default(task: Task) -> tuple[Callable[[np.ndarray], int], Callable[[], None]]:
    """gymnasium's own ``rgb_array`` rendering of given states, and its ``close``."""
    import gymnasium as gym

    if task.mujoco:
        size = {"width": SETTINGS.width, "height": SETTINGS.height}
        env = gym.make(task.gym_id, render_mode="rgb_array", **size)
    else:
        env = gym.make(task.gym_id, render_mode="rgb_array")  # pygame, fixed 600x400
    env.reset(seed=0)
    base = env.unwrapped

    def run(qpos: np.ndarray) -> int:
        for row in qpos:
            if task.mujoco:
                base.set_state(row, np.zeros(base.model.nv))
            else:
                base.state = np.array([row[0], 0.0])
            env.render()
        return len(qpos)

    return run, env.close


def measure_task(task: Task, frames: int, gym_frames: int, repeats: int, out: Path) -> dict:
    factory = getattr(presets, task.factory)
    qpos = rollout_qpos(task.gym_id, frames - 1, seed=1) if task.mujoco else curve_qpos(frames - 1)
    dt = 1.0 / SETTINGS.fps  # one frame per qpos row: no resampling
    renderer = factory(SETTINGS)
    sum(1 for _ in renderer.frames(qpos[:10]))  # warm-up
    close_bare: Callable[[], None] = lambda: None  # noqa: E731
    if task.mujoco:
        bare, close_bare = bare_mujoco(renderer, qpos)
    else:

        def bare() -> int:
            return sum(1 for _ in renderer.frames(qpos))

    info = None

    def winnow() -> int:
        nonlocal info
        info = render_clip(
            renderer,
            qpos,
            dt=dt,
            mp4_path=out / f"{task.factory}.mp4",
            poster_path=out / f"{task.factory}.jpg",
            settings=SETTINGS,
        )
        return info.frames

    bare()
    bares, winnows = [], []
    for _ in range(repeats):  # interleaved, so drifts in machine load hit both alike
        bares.append(timed(bare))
        winnows.append(timed(winnow))
    close_bare()
    gyms: list[Timing] = []
    try:
        run_gym, close_gym = gym_default(task)
        run_gym(qpos[:3])  # its renderer starts on the first call
    except DependencyNotInstalled as error:  # e.g. no pygame for the classic-control envs
        logger.warning("no gymnasium baseline for %s: %s", task.name, error)
    else:
        # Slow (about 15 frames/s with its shadows and reflections): fewer frames and repeats.
        gyms = [timed(lambda: run_gym(qpos[:gym_frames])) for _ in range(2)]
        close_gym()
    if hasattr(renderer, "close"):
        renderer.close()

    def med(timings: list[Timing], attr: str) -> float:
        return statistics.median(getattr(t, attr) for t in timings) if timings else float("nan")

    return {
        "task": task.name,
        "bare": med(bares, "fps_per_core"),
        "winnow": med(winnows, "fps_per_core"),
        "gym": med(gyms, "fps_per_core"),
        "bare_wall": med(bares, "fps_wall"),
        "winnow_wall": med(winnows, "fps_wall"),
        "gym_wall": med(gyms, "fps_wall"),
        "bytes": info.bytes,
        "clip_frames": info.frames,
    }


def measure_batch(clips: int, frames: int, processes: int, out: Path) -> dict:
    qpos = rollout_qpos("HalfCheetah-v5", clips * frames, seed=2)
    jobs = [
        ClipJob(
            mp4_path=out / f"batch{i}.mp4",
            poster_path=out / f"batch{i}.jpg",
            dt=1.0 / SETTINGS.fps,
            qpos=qpos[i * frames : (i + 1) * frames],
            renderer_factory=f"{FACTORIES}:half_cheetah",
            settings=SETTINGS,
        )
        for i in range(clips)
    ]
    start = time.perf_counter()
    infos = render_batch(jobs, processes=processes)
    wall = time.perf_counter() - start
    return {
        "clips": clips,
        "frames": frames,
        "processes": processes,
        "wall_s": wall,
        "mean_bytes": statistics.mean(i.bytes for i in infos),
        "total_frames": sum(i.frames for i in infos),
    }


def _spin(loops: int) -> tuple[int, float]:
    start, total = time.perf_counter(), 0
    for i in range(loops):
        total += i
    return os.getpid(), time.perf_counter() - start


def parallel_scaling(processes: int, loops: int = 5_000_000) -> float:
    """How much of ``processes`` cores this machine gives now: 1.0 = all of them.

    A pure-Python loop timed alone, then in ``processes`` processes at once; shared VMs
    often give less than their core count, which bounds the batch's wall time.
    """
    from multiprocessing import get_context

    with get_context("spawn").Pool(processes) as pool:  # a Pool starts all its workers
        pool.map(_spin, [1000] * processes, chunksize=1)
        alone = pool.apply(_spin, (loops,))[1]
        together = pool.map(_spin, [loops] * processes, chunksize=1)
    if len({pid for pid, _ in together}) < processes:
        logger.warning("parallel_scaling: one worker ran two loops; the figure is too high")
    return alone / statistics.mean(seconds for _, seconds in together)


def probe_gl(frames: int) -> None:
    """Child mode: bare HalfCheetah fps per core with this process's MUJOCO_GL, as JSON."""
    renderer = presets.half_cheetah(SETTINGS)
    qpos = rollout_qpos("HalfCheetah-v5", frames - 1, seed=1)
    result: dict[str, float | str] = {"gl": GL_BACKEND}
    # (label, shadows and reflections, MSAA samples, share of the frames, repeats): the
    # slow variants render fewer frames.
    variants = (
        ("winnow", False, SETTINGS.multisamples, 1, 3),
        ("msaa4", False, 4, 2, 3),
        ("gym", True, 4, 8, 2),
    )
    for label, on, samples, share, repeats in variants:
        rows = qpos[: len(qpos) // share]
        run, close = bare_mujoco(renderer, rows, shadows_and_reflections=on, multisamples=samples)
        run()
        result[label] = statistics.median(timed(run).fps_per_core for _ in range(repeats))
        close()
    from OpenGL import GL

    sum(1 for _ in renderer.frames(qpos[:1]))  # its context is current now
    result["gl_renderer"] = GL.glGetString(GL.GL_RENDERER).decode()
    renderer.close()
    print(json.dumps(result))


def gl_backends(frames: int) -> list[dict]:
    rows = []
    for backend in ("osmesa", "egl"):
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        proc = subprocess.run(
            [
                *(sys.executable, __file__, "--probe-gl", "--frames", str(frames)),
                *("--multisamples", str(SETTINGS.multisamples)),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        if proc.returncode:
            rows.append({"gl": backend, "error": proc.stderr.strip().splitlines()[-1]})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return rows


def machine() -> str:
    cpu = platform.processor() or "cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def fmt(value: float, digits: int = 0) -> str:
    return "n/a" if value != value else f"{value:,.{digits}f}"


def main() -> None:
    global SETTINGS
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=240, help="frames per measured clip")
    parser.add_argument("--gym-frames", type=int, default=60, help="frames for gymnasium's path")
    parser.add_argument("--repeats", type=int, default=5, help="repeats per measurement")
    parser.add_argument("--batch", type=int, default=20, help="candidates in the batch")
    parser.add_argument("--batch-frames", type=int, default=200, help="frames per candidate")
    parser.add_argument("--processes", type=int, default=2, help="worker processes for the batch")
    parser.add_argument(
        "--multisamples", type=int, default=SETTINGS.multisamples, help="RenderSettings MSAA"
    )
    parser.add_argument("--probe-gl", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    SETTINGS = dataclasses.replace(SETTINGS, multisamples=args.multisamples)
    logging.basicConfig(level=logging.WARNING)
    if args.probe_gl:
        probe_gl(args.frames)
        return

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        tasks = [measure_task(t, args.frames, args.gym_frames, args.repeats, out) for t in TASKS]
        scaling = parallel_scaling(args.processes)
        batch = measure_batch(args.batch, args.batch_frames, args.processes, out)
    backends = gl_backends(args.frames)

    print(
        f"{time.strftime('%Y-%m-%d')}; {machine()}; MUJOCO_GL={GL_BACKEND}, "
        f"LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}; {SETTINGS.width}x{SETTINGS.height}, "
        f"{SETTINGS.multisamples}x MSAA, crf {SETTINGS.crf}, preset {SETTINGS.preset}, "
        f"x264 {SETTINGS.x264_params}; "
        f"{args.frames}-frame clips, median of {args.repeats}\n"
    )
    print(
        "| task | Winnow / bare | Winnow / gym default | Winnow fps/core | bare fps/core "
        "| gym default fps/core | Winnow / bare, wall | Winnow fps, wall | bytes/clip |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in tasks:
        print(
            f"| {r['task']} | {fmt(r['winnow'] / r['bare'], 2)} | {fmt(r['winnow'] / r['gym'], 1)} "
            f"| {fmt(r['winnow'])} | {fmt(r['bare'])} | {fmt(r['gym'])} "
            f"| {fmt(r['winnow_wall'] / r['bare_wall'], 2)} | {fmt(r['winnow_wall'])} "
            f"| {r['bytes']:,} ({r['clip_frames']} frames) |"
        )
    print(
        "\nbare: mujoco.Renderer with Winnow's scene flags and camera, no encoding (curve task: "
        "CurveRenderer.frames alone). gym default: render_mode='rgb_array' at the same size "
        "(mountain car: pygame at 600x400, n/a without pygame). Per core = frames / (CPU s of "
        "this process + its ffmpeg); wall = one process."
    )
    print(
        f"\nBatch: {batch['clips']} HalfCheetah candidates x {batch['frames']} frames on "
        f"{batch['processes']} processes: {batch['wall_s']:.1f} s wall (target <= 30 s), "
        f"{batch['total_frames'] / batch['wall_s']:.0f} frames/s, "
        f"{batch['mean_bytes'] / 1e3:.0f} kB per clip; this machine gave "
        f"{scaling:.0%} of {batch['processes']} cores to {batch['processes']} busy processes "
        "(a pure-Python loop, measured just before).\n"
    )
    print(
        "HalfCheetah, bare mujoco.Renderer, fps/core, by GL backend and settings "
        f"(Winnow's: shadows and reflections off, {SETTINGS.multisamples}x MSAA):\n"
    )
    print(
        "| MUJOCO_GL | Winnow's settings | 4x MSAA | 4x MSAA + shadows + reflections "
        "| Winnow's / all on | GL_RENDERER |"
    )
    print("|---|---|---|---|---|---|")
    for b in backends:
        if "error" in b:
            print(f"| {b['gl']} | failed: {b['error']} | | | | |")
        else:
            print(
                f"| {b['gl']} | {fmt(b['winnow'])} | {fmt(b['msaa4'])} | {fmt(b['gym'])} "
                f"| {fmt(b['winnow'] / b['gym'], 1)} | {b['gl_renderer']} |"
            )


if __name__ == "__main__":
    main()
