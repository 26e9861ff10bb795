"""``kill -9`` of the training process while it trains, renders and writes a batch: it resumes
from the last completed episode, each episode ends with exactly one batch, and no candidate
whose clip is missing is ever offered. CI scale; ``benchmarks/faults.py`` runs more kills."""

from __future__ import annotations

import os

import pytest

from tests.loadgen import worker_crash_run

pytestmark = [pytest.mark.slow, pytest.mark.gl]


def test_killed_twice_while_working_the_run_still_ends_whole(data_dir):
    if os.environ.get("WINNOW_TEST_DATABASE_URL"):
        pytest.skip("the training CLI keeps its SQLite store in its data folder")
    report = worker_crash_run(data_dir, kills=2, seed=11, kill_window_s=(3.0, 9.0))
    assert len(report.killed_in) == 2, report
    assert report.offered_without_clip == []
    assert report.run_state == "done"
    assert report.batch_sizes and set(report.batch_sizes.values()) == {report.expected_batch}
    assert report.episodes_selected == len(report.batch_sizes)
    assert report.missing_files == []
    assert report.integrity == "ok"
