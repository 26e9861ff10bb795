"""The worker supervisor starts, keeps and stops the worker process as the store says.

A stand-in worker (a shell script that sleeps) keeps these tests fast; the real worker runs in
``test_e2e_serve.py``.
"""

from __future__ import annotations

import time

import pytest

from server.supervisor import WorkerSupervisor
from tests.server.conftest import make_batch
from trainer.store import get_run, session_factory, set_episode_state, set_run_state
from trainer.types import EpisodeState, RunState


@pytest.fixture
def supervisor(factory, data_dir, tmp_path):
    fake = tmp_path / "fake-python"
    fake.write_text("#!/bin/sh\nexec sleep 60\n")
    fake.chmod(0o755)
    reader = session_factory(factory.kw["bind"], read_only=True)
    with WorkerSupervisor(reader, data_dir=data_dir, database_url=None, python=str(fake)) as s:
        yield s


def _alive(supervisor) -> bool:
    return supervisor.process is not None and supervisor.process.poll() is None


def test_starts_a_worker_for_the_active_run_and_stops_it_on_stop(supervisor, factory, data_dir):
    batch = make_batch(factory, data_dir)
    supervisor.poll()
    assert _alive(supervisor) and supervisor.run_id == batch.run_id
    args = supervisor.process.args
    assert args[1:3] == ["-m", "trainer.worker_main"] and str(batch.run_id) in args
    supervisor.poll()
    assert _alive(supervisor)  # still wanted: left alone
    with factory.begin() as session:
        set_run_state(session, batch.run_id, RunState.STOPPED)
    supervisor.poll()
    assert supervisor.process is None
    supervisor.poll()
    assert supervisor.process is None  # a stopped run gets no new worker


def test_pause_waits_for_the_batch_out_for_verdicts(supervisor, factory, data_dir):
    batch = make_batch(factory, data_dir)  # episode 1 awaits verdicts
    supervisor.poll()
    process = supervisor.process
    with factory.begin() as session:
        set_run_state(session, batch.run_id, RunState.PAUSED)
    supervisor.poll()
    assert supervisor.process is process and _alive(supervisor)
    with factory.begin() as session:
        set_episode_state(session, batch.episode_id, EpisodeState.SELECTED)
    supervisor.poll()
    assert supervisor.process is None and process.returncode is not None


def test_a_crashing_worker_is_retried_a_few_times_only(factory, data_dir, tmp_path):
    crash = tmp_path / "crash"
    crash.write_text("#!/bin/sh\nexit 1\n")
    crash.chmod(0o755)
    make_batch(factory, data_dir)
    reader = session_factory(factory.kw["bind"], read_only=True)
    with WorkerSupervisor(reader, data_dir=data_dir, database_url=None, python=str(crash)) as s:
        starts = 0
        for _ in range(20):
            s.poll()
            if s.process is not None:
                starts += 1
                s.process.wait(5)
            time.sleep(0.01)
        assert starts == 1 + 3  # the first start and MAX_RESTARTS more
    with factory.begin() as session:
        assert get_run(session, 1).state is RunState.FAILED
