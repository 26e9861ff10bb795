"""``benchmarks/rejection_cap.py``: a diagnostic run with Algorithm 1's rejection cap raised."""

from __future__ import annotations

import sqlite3
import sys

import pytest

from tests.trainer.smoke import load_benchmark


def test_the_cap_is_raised_for_the_run_and_restored_after(tmp_path, monkeypatch):
    """With ``--fraction 0.8`` a picky emulator rejects 6 of a smoke batch of 8, past the
    usual 4, and once the run is over the cap is half a batch again."""
    import trainer.emulator
    import trainer.transfer

    data = tmp_path / "run"
    argv = ["train", "--task", "reacher-two-targets", "--emulator", "--budget", "smoke"]
    argv += ["--temperature", "0.05", "--no-render", "--seed", "0", "--data-dir", str(data)]
    monkeypatch.setattr(sys, "argv", ["rejection_cap.py", "--fraction", "0.8", "--", *argv])
    with pytest.raises(SystemExit) as done:
        load_benchmark("rejection_cap").main()
    assert done.value.code == 0
    with sqlite3.connect(data / "winnow.db") as db:
        query = "select json_extract(stats, '$.rejection_rate') from episodes"
        rates = [rate for (rate,) in db.execute(query) if rate is not None]
    assert rates and max(rates) > 0.5
    assert trainer.emulator.max_rejections(8) == trainer.transfer.max_rejections(8) == 4

    monkeypatch.setattr(sys, "argv", ["rejection_cap.py", "--fraction", "1.5", "--", *argv])
    with pytest.raises(SystemExit) as refused:
        load_benchmark("rejection_cap").main()
    assert refused.value.code == 2
