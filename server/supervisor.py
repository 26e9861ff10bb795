"""Runs the worker process for one run at a time, as the store says.

The supervisor only reads run states and starts or stops a subprocess
(``python -m trainer.worker_main``); it never trains in the server's process. It works on the
oldest run that is ``created`` or ``running``. A run an admin pauses or stops has its worker
terminated; a paused one's worker is left alone while it waits for verdicts (it is idle then,
and killing it would throw the batch away, since the worker redoes an unfinished episode) and
stopped once that batch is selected. Until then no other run starts. A worker that dies without
finishing marks its run ``failed`` itself; one that dies otherwise is started again, up to
``MAX_RESTARTS`` times, and then the supervisor marks the run ``failed`` (resume it to retry).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import IO

from sqlalchemy.orm import Session, sessionmaker

from trainer.store import get_run, list_episodes, list_runs, session_factory, set_run_state
from trainer.types import EpisodeState, RunState

log = logging.getLogger(__name__)

ACTIVE = (RunState.CREATED, RunState.RUNNING)
MAX_RESTARTS = 3


class WorkerSupervisor:
    """Keeps at most one worker subprocess going, for the oldest active run."""

    def __init__(
        self,
        reader: sessionmaker[Session],
        *,
        data_dir: Path,
        database_url: str | None,
        poll_s: float = 0.5,
        python: str = sys.executable,
    ) -> None:
        self.reader = reader
        self.data_dir = Path(data_dir)
        self.database_url = database_url
        self.poll_s = poll_s
        self.python = python
        self.process: subprocess.Popen[bytes] | None = None
        self.run_id: int | None = None
        self._log: IO[bytes] | None = None
        self._restarts: dict[int, int] = {}

    def log_path(self, run_id: int) -> Path:
        return self.data_dir / "logs" / f"worker-run-{run_id}.log"

    def poll(self) -> None:
        """One look at the store and the subprocess; start or stop the worker as needed."""
        if self.process is not None:
            code = self.process.poll()
            if code is None:
                self._stop_if_unwanted()
                return
            self._reap(code)
        with self.reader.begin() as session:
            runs = [r for r in list_runs(session) if r.state in ACTIVE]
        for run in runs:
            if self._restarts.get(run.id, 0) <= MAX_RESTARTS:
                self._start(run.id)
                return
            log.error(
                "run %d: its worker failed %d times (see %s); marking the run failed",
                run.id,
                self._restarts.pop(run.id),
                self.log_path(run.id),
            )
            with session_factory(self.reader.kw["bind"]).begin() as session:
                set_run_state(session, run.id, RunState.FAILED)

    def _stop_if_unwanted(self) -> None:
        assert self.run_id is not None
        with self.reader.begin() as session:
            run = get_run(session, self.run_id)
            episodes = list_episodes(session, self.run_id) if run is not None else []
        if run is not None and run.state in ACTIVE:
            return
        awaiting = bool(episodes) and episodes[-1].state is EpisodeState.AWAITING_VERDICTS
        if run is not None and run.state is RunState.PAUSED and awaiting:
            return  # idle, and its batch would be lost: it stops once the batch is selected
        log.info("run %d is %s: stopping its worker", self.run_id, run.state if run else "gone")
        self.terminate()

    def _start(self, run_id: int) -> None:
        cmd = [self.python, "-m", "trainer.worker_main", "--data-dir", str(self.data_dir)]
        cmd += ["--run", str(run_id), "--poll", str(self.poll_s), "--watch-parent"]
        if self.database_url:
            cmd += ["--database-url", self.database_url]
        path = self.log_path(run_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._log = path.open("ab")
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
        # A session of its own: Ctrl-C in the terminal reaches the server, which stops it.
        self.process = subprocess.Popen(
            cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
        self.run_id = run_id
        log.info("worker for run %d started (pid %d, log %s)", run_id, self.process.pid, path)

    def _reap(self, code: int) -> None:
        assert self.run_id is not None
        if code != 0:  # crashed or killed: start it again, a few times at most
            self._restarts[self.run_id] = self._restarts.get(self.run_id, 0) + 1
        log.info("worker for run %d exited with %d", self.run_id, code)
        self.process, self.run_id = None, None
        if self._log is not None:
            self._log.close()
            self._log = None

    def terminate(self, timeout_s: float = 15.0) -> None:
        """Stop the worker: SIGTERM, then SIGKILL after ``timeout_s``."""
        if self.process is None:
            return
        proc, run_id = self.process, self.run_id
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                log.warning("worker for run %s ignored SIGTERM: killing it", run_id)
                proc.kill()
                proc.wait(timeout=timeout_s)
        self._restarts.pop(run_id or -1, None)
        self._reap(proc.returncode)
        self._restarts.pop(run_id or -1, None)

    async def serve(self) -> None:
        """Poll until cancelled (the server's lifespan runs this as a task)."""
        while True:
            try:
                await asyncio.to_thread(self.poll)
            except Exception:  # a store hiccup must not end supervision
                log.exception("supervisor poll failed")
            await asyncio.sleep(self.poll_s)

    def __enter__(self) -> WorkerSupervisor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.terminate()
