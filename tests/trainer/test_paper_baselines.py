"""``benchmarks/paper.py baselines``: the learner baseline takes learner settings, records
them and refuses a cached run made with others; a run into another ``--out`` writes its own
figure (tiny budgets on mountaincar)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from tests.trainer.smoke import load_benchmark


@pytest.fixture(scope="module")
def paper():
    return load_benchmark("paper")


def _run(paper, monkeypatch, out: Path, *flags: str) -> None:
    monkeypatch.setattr(paper, "FIGURES", out / "figures")
    argv = ["paper.py", "baselines", "--tasks", "mountaincar-two-peaks", "--steps", "2048"]
    argv += ["--seeds", "0", "--parallel", "1", "--out", str(out / "lb"), *flags]
    monkeypatch.setattr(sys, "argv", argv)
    paper.main()


def test_learner_baseline_with_a_setting(paper, monkeypatch, tmp_path, capsys):
    flags = ("--methods", "bc-finetune-learner", "--set", "policy.log_std_init=-3.0")
    _run(paper, monkeypatch, tmp_path, *flags)
    run = json.loads(
        (tmp_path / "lb/baselines/mountaincar-two-peaks-bc-finetune-learner-seed0.json").read_text()
    )
    assert run["config"]["policy"]["log_std_init"] == -3.0
    table = capsys.readouterr().out
    assert "Winnow's learner settings" in table and "--set policy.log_std_init=-3.0" in table
    assert "PPO from random init" not in table and "| BC on B_0, then PPO on c_tar |" not in table
    assert (tmp_path / "figures/paper_baselines_mountaincar-two-peaks-lb.png").exists()
    with pytest.raises(SystemExit, match="other learner settings"):
        _run(paper, monkeypatch, tmp_path, "--methods", "bc-finetune-learner")


def test_a_setting_without_the_learner_baseline_or_a_bad_one_is_refused(
    paper, monkeypatch, tmp_path
):
    with pytest.raises(SystemExit, match="add --learner-baseline"):
        _run(paper, monkeypatch, tmp_path, "--set", "policy.log_std_init=-3.0")
    with pytest.raises(SystemExit, match="policy has no field 'nope'"):
        _run(paper, monkeypatch, tmp_path, "--learner-baseline", "--set", "policy.nope=1")
    assert not (tmp_path / "lb").exists()
