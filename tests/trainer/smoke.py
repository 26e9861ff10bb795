"""Checks that the per-task tests share: a two-episode emulator run, a rendered demo."""

from __future__ import annotations

import numpy as np

from trainer.config import TransferConfig
from trainer.emulator import Emulator, EmulatorSettings
from trainer.labelers import EmulatorLabeler
from trainer.run import resume_or_create
from trainer.tasks import get_task
from trainer.worker import EpisodeStats, TransferWorker


def smoke_transfer(factory, data_dir, name: str) -> tuple[TransferConfig, list[EpisodeStats]]:
    """Episodes 1 and 2 of ``name`` with the smoke budget, judged by the perfect emulator."""
    config = TransferConfig.for_task(
        name,
        budget="smoke",
        render=False,
        emulator=EmulatorSettings(temperature=get_task(name).emulator_temperature),
    )
    run = resume_or_create(factory, config, data_dir)
    emulator = Emulator(config.emulator, np.random.default_rng(0))
    worker = TransferWorker(factory, run.id, EmulatorLabeler(emulator, factory), data_dir=data_dir)
    return config, worker.run_all()


def assert_draws(task, demo) -> None:
    """The task's clip renderer draws a scene (not a blank image) from a demo's qpos."""
    from trainer.render import RenderSettings
    from trainer.render.batch import resolve_factory

    with resolve_factory(task.renderer)(RenderSettings(width=64, height=64)) as renderer:
        frames = list(renderer.frames(demo.qpos[:3]))
    assert len(frames) == 3 and frames[0].shape == (64, 64, 3)
    assert frames[0].std() > 0


def load_benchmark(name: str):
    """``benchmarks/<name>.py`` as a module. Such a script puts ``benchmarks/`` first on the
    path, where ``benchmarks/server.py`` would shadow the server package: restored after."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_bench", path)
    module = importlib.util.module_from_spec(spec)
    saved = list(sys.path)
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path[:] = saved
    return module
