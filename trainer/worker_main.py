"""Entry point of the worker process: ``python -m trainer.worker_main --data-dir D --run ID``.

Started and supervised by the server (``server/supervisor.py``), or by ``winnow worker`` on
another machine. Verdicts come from people through the store (:class:`StoreLabeler`), or from
the scripted expert when the run's config has emulator settings. SIGTERM stops it; the run
resumes after its last selected episode when a worker starts on it again.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path

log = logging.getLogger("trainer.worker_main")

EXIT_STOPPED = 143  # 128 + SIGTERM


class Stopped(BaseException):
    """SIGTERM, or the parent that supervised this process went away."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Stopped


def _watch_parent(parent: int) -> None:
    """Stop this process if its supervisor dies (so no orphan keeps training)."""
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trainer.worker_main")
    parser.add_argument("--data-dir", required=True, help="folder of the store and artifacts")
    parser.add_argument("--database-url", help="SQLAlchemy URL (default: SQLite in --data-dir)")
    parser.add_argument("--run", type=int, required=True, help="id of the run to work on")
    parser.add_argument("--poll", type=float, default=0.5, help="seconds between store polls")
    parser.add_argument("--watch-parent", action="store_true", help="exit if the parent dies")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    signal.signal(signal.SIGTERM, _on_sigterm)
    if args.watch_parent:
        threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()

    import numpy as np
    import torch

    from trainer.config import TransferConfig
    from trainer.emulator import Emulator
    from trainer.human_labeler import StoreLabeler
    from trainer.labelers import EmulatorLabeler, Labeler
    from trainer.run import open_store
    from trainer.store import get_run, set_run_state
    from trainer.types import RunState
    from trainer.worker import TransferWorker

    torch.set_num_threads(1)  # small MLPs on few cores: more threads only contend
    data_dir = Path(args.data_dir)
    factory = open_store(data_dir, args.database_url)
    with factory.begin() as session:
        run = get_run(session, args.run)
    if run is None:
        log.error("no run %d", args.run)
        return 2
    if run.state not in (RunState.CREATED, RunState.RUNNING):
        log.info("run %d is %s: nothing to do", run.id, run.state)
        return 0
    config = TransferConfig.from_dict(run.config)
    labeler: Labeler
    if config.emulator is not None:
        emulator = Emulator(config.emulator, np.random.default_rng([config.seed, 7]))
        labeler = EmulatorLabeler(emulator, factory)
    else:
        labeler = StoreLabeler(factory, run.id, poll_s=args.poll)
    try:
        TransferWorker(factory, run.id, labeler, data_dir=data_dir).run_all()
    except (Stopped, KeyboardInterrupt):
        log.info("run %d: stopped; it resumes after its last selected episode", run.id)
        return EXIT_STOPPED
    except Exception:
        log.exception("run %d failed", run.id)
        with factory.begin() as session:
            set_run_state(session, run.id, RunState.FAILED)
        return 1
    log.info("run %d: done", run.id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
