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
    import trainer.store.labeling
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
    for module in (trainer.emulator, trainer.transfer, trainer.store.labeling):
        assert module.max_rejections(8) == 4

    def refused(*args: str) -> int:
        monkeypatch.setattr(sys, "argv", ["rejection_cap.py", *args])
        with pytest.raises(SystemExit) as exit_:
            load_benchmark("rejection_cap").main()
        return exit_.value.code

    assert refused("--fraction", "1.5", "--", *argv) == 2
    assert refused("--fraction", "0.7", "--", *argv) == 2  # the folder holds a 0.8 run
    assert refused("--fraction", "0.8", "--", "serve", "--data-dir", str(data)) == 2
    plain = tmp_path / "plain"
    (plain).mkdir()
    (plain / "winnow.db").touch()  # a store made without the script
    assert refused("--fraction", "0.8", "--", *argv[:-1], str(plain)) == 2
