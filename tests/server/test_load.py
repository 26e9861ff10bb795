"""Concurrent labelers and ``kill -9`` against a real ``winnow serve``, at CI scale.

The full scale (32 labelers x 250 verdicts, 20 crash trials) is ``benchmarks/faults.py``; the
harness is the same (``tests/loadgen.py``).
"""

from __future__ import annotations

import asyncio
import random

import pytest

from tests.loadgen import ServerProcess, check_store, crash_trial, prepare_store, run_load

pytestmark = pytest.mark.slow


@pytest.fixture
def store(data_dir, store_url):
    """The SQLite file of ``data_dir``, or the PostgreSQL pass's database (``store_url``)."""
    return data_dir, prepare_store(data_dir, clients=8, candidates=64, url=store_url), store_url


def test_concurrent_labelers_with_retries_and_double_submits_lose_nothing(store, tmp_path):
    data_dir, fixture, url = store
    with ServerProcess(data_dir, url=url, log=tmp_path / "server.log") as server:
        load = asyncio.run(
            run_load(
                server.base_url, fixture, per_client=40, tag="ci", retry_frac=0.1, double_frac=0.1
            )
        )
    check = check_store(data_dir, fixture, load.acknowledged, url)
    assert load.transport_errors == 0
    assert set(load.statuses) <= {200, 201}, load.statuses  # no 4xx, no 5xx
    assert load.locked == 0
    assert load.statuses[201] == len(load.sent) == 8 * 40  # one new row per key
    assert load.acknowledged == load.sent
    assert (check.lost, check.duplicated, check.stored) == (0, 0, 8 * 40)
    assert check.integrity in ("ok", "n/a")  # n/a: PostgreSQL has no PRAGMA integrity_check


def test_kill_9_during_load_keeps_every_acknowledged_verdict(store, tmp_path):
    data_dir, fixture, url = store
    rng = random.Random(7)
    acknowledged: set = set()
    for trial in range(3):
        load, check = crash_trial(
            data_dir,
            fixture,
            tag=f"crash{trial}",
            kill_after_s=rng.uniform(0.3, 1.5),
            per_client=400,
            url=url,
            log=tmp_path / "server.log",
        )
        acknowledged |= load.acknowledged
        assert load.transport_errors > 0 and load.acknowledged < load.sent  # killed mid-load
        assert load.server_errors == 0 and load.locked == 0
        assert check.integrity in ("ok", "n/a")
        assert (check.lost, check.duplicated) == (0, 0), trial
    final = check_store(data_dir, fixture, acknowledged, url)
    assert final.lost == 0 and final.stored >= len(acknowledged) > 0
