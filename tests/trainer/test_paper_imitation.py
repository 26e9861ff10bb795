"""``benchmarks/paper.py imitation``: its cache refuses runs made otherwise, and its BC warm
start is reported next to the two methods (tiny budgets on mountaincar)."""

from __future__ import annotations

import json

import pytest

IMITATION = ("imitation", "--tasks", "mountaincar-two-peaks", "--steps", "2048")


def _run(run_paper, out, *flags: str) -> None:
    run_paper(out / "figures", *IMITATION, "--seeds", "0", "--parallel", "1", *flags)


def test_cached_run_refuses_another_step_count_or_other_settings(paper, tmp_path):
    calls = []

    def make(task, method, seed, steps):
        calls.append((task, method, seed, steps))
        return {"steps": steps, "config": {"lr": 1}}

    run = paper.cached_run(make, "t", 10, tmp_path, ("airl", 0), expect=lambda m: {"lr": 1})
    assert run["steps"] == 10
    assert paper.cached_run(make, "t", 10, tmp_path, ("airl", 0)) == run
    assert len(calls) == 1  # the second call read the cache
    with pytest.raises(SystemExit, match="holds a run of 10 steps, not 20"):
        paper.cached_run(make, "t", 20, tmp_path, ("airl", 0))
    with pytest.raises(SystemExit, match="other learner settings"):
        paper.cached_run(make, "t", 10, tmp_path, ("airl", 0), expect=lambda m: {"lr": 2})


def test_cached_gail_run_is_kept_over_a_setting_gail_does_not_read(paper, tmp_path):
    def settings(method, weight):
        return {"policy": {}, "irl": {"discriminator": method, "entropy_weight": weight}}

    def make(task, method, seed, steps):
        return {"steps": steps, "config": settings(method, 1.0)}

    for method in ("gail", "airl"):
        paper.cached_run(make, "t", 10, tmp_path, (method, 0), expect=lambda m: settings(m, 1.0))
    # GAIL's reward never reads the weight of Winnow's -log pi term; Winnow's does.
    kept = paper.cached_run(make, "t", 10, tmp_path, ("gail", 0), lambda m: settings(m, 0.0))
    assert kept["config"]["irl"]["entropy_weight"] == 1.0
    with pytest.raises(SystemExit, match="other learner settings"):
        paper.cached_run(make, "t", 10, tmp_path, ("airl", 0), expect=lambda m: settings(m, 0.0))


def test_fixed_std_learners_drop_the_log_pi_reward_term():
    from trainer.config import TransferConfig

    for name in ("hopper", "walker2d", "humanoid", "halfcheetah-backward", "ant-direction"):
        config = TransferConfig.for_task(name, budget="default", render=False)
        assert config.irl.entropy_weight == 0.0
        assert not config.policy.use_sde and not config.policy.learn_std
    # The gSDE learners (whose std follows the state) keep the paper's reward.
    for name in ("reacher-two-targets", "mountaincar-two-peaks"):
        config = TransferConfig.for_task(name, budget="default", render=False)
        assert config.policy.use_sde and config.irl.entropy_weight == 1.0


def test_bc_warm_start_is_reported_and_its_cache_kept_apart(run_paper, tmp_path, capsys):
    _run(run_paper, tmp_path, "--bc-epochs", "2", "--out", str(tmp_path))
    report = capsys.readouterr().out
    assert "--bc-epochs 2" in report
    assert "after 2 epochs of behaviour cloning" in report
    assert "| mountaincar-two-peaks | BC alone (2 epochs, the warm start) | 0 |" in report
    assert (tmp_path / "figures" / "paper_imitation_mountaincar-bc.png").stat().st_size > 0
    runs = {
        method: json.loads(
            (tmp_path / "imitation" / f"mountaincar-two-peaks-{method}-seed0.json").read_text()
        )
        for method in ("airl", "gail")
    }
    # Both methods of a seed start from the same behaviour-cloning fit.
    assert runs["airl"]["bc_epochs"] == runs["gail"]["bc_epochs"] == 2
    assert runs["airl"]["bc_basic_cost"] == runs["gail"]["bc_basic_cost"]
    # A run from scratch must not reuse the warm-started runs.
    with pytest.raises(SystemExit, match="made with 2 BC epochs, not 0"):
        _run(run_paper, tmp_path, "--out", str(tmp_path))
    # Other settings are other runs, with a figure of their own beside the defaults' one.
    other = tmp_path / "other"
    _run(
        run_paper,
        other,
        "--bc-epochs",
        "2",
        "--set",
        "irl.entropy_weight=0.5",
        "--out",
        str(other),
    )
    assert "--set irl.entropy_weight=0.5" in capsys.readouterr().out
    assert (
        other / "figures" / "paper_imitation_mountaincar-bc-irl.entropy-weight-0.5.png"
    ).exists()
    recorded = json.loads(
        (other / "imitation" / "mountaincar-two-peaks-airl-seed0.json").read_text()
    )
    assert recorded["config"]["irl"]["entropy_weight"] == 0.5
