"""Emulator statistics against the closed form, B-Pref knobs, and the rejection cap."""

from __future__ import annotations

import numpy as np
import pytest

from trainer.emulator import (
    Emulator,
    EmulatorSettings,
    acceptance_probabilities,
    hidden_cost,
    max_rejections,
)
from trainer.types import Trajectory, Verdict


def _traj(hidden_per_step: float, steps: int = 10) -> Trajectory:
    """A trajectory whose c_tar - c_b is ``hidden_per_step`` at every step."""
    return Trajectory(
        obs=np.zeros((steps + 1, 2)),
        actions=np.zeros((steps, 1)),
        qpos=np.zeros((steps + 1, 1)),
        qvel=np.zeros((steps + 1, 1)),
        basic_costs=np.ones(steps),
        target_costs=np.ones(steps) + hidden_per_step,
    )


def test_hidden_cost_is_target_minus_basic_with_myopic_weights():
    t = _traj(0.5, steps=4)
    assert hidden_cost(t) == pytest.approx(2.0)
    # weights gamma^(T-1-t): 0.125, 0.25, 0.5, 1 -> 0.5 * 1.875
    assert hidden_cost(t, 0.5) == pytest.approx(0.9375)


def test_acceptance_rate_matches_closed_form():
    # Two-candidate batches: C_h = 0 (always accepted) and C_h = 10 * 0.1 = 1, T = 2.
    emulator = Emulator(EmulatorSettings(temperature=2.0), np.random.default_rng(0))
    batch = [_traj(0.0), _traj(0.1)]
    trials = 4000
    accepted = np.zeros(2)
    for _ in range(trials):
        verdicts = emulator.judge(batch)
        accepted += [v is Verdict.ACCEPT for v in verdicts]
    expected = acceptance_probabilities(np.array([0.0, 1.0]), 2.0)
    assert expected[1] == pytest.approx(np.exp(-0.5))
    assert accepted[0] == trials
    # binomial standard error at p = 0.61, n = 4000 is 0.0077: 4 sigma
    assert abs(accepted[1] / trials - expected[1]) < 0.031


def test_mistake_and_skip_rates():
    # Batch of four equal candidates: all accepted by the rule, so every reject is a mistake.
    settings = EmulatorSettings(temperature=1.0, mistake_rate=0.1, skip_rate=0.2)
    emulator = Emulator(settings, np.random.default_rng(1))
    batch = [_traj(0.0)] * 4
    verdicts = [v for _ in range(3000) for v in emulator.judge(batch)]
    n = len(verdicts)
    skipped = sum(v is None for v in verdicts) / n
    rejected = sum(v is Verdict.REJECT for v in verdicts) / n
    assert abs(skipped - 0.2) < 0.02
    assert abs(rejected - 0.8 * 0.1) < 0.02


def test_at_most_half_rejected_keeps_the_worst():
    emulator = Emulator(EmulatorSettings(temperature=1e-3), np.random.default_rng(2))
    batch = [_traj(h) for h in (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)]
    verdicts = emulator.judge(batch)
    assert max_rejections(7) == 3
    assert verdicts == [Verdict.ACCEPT] * 4 + [Verdict.REJECT] * 3


def test_same_seed_same_verdicts():
    batch = [_traj(h) for h in np.linspace(0, 0.3, 12)]
    a = Emulator(EmulatorSettings(temperature=1.0), np.random.default_rng(5)).judge(batch)
    b = Emulator(EmulatorSettings(temperature=1.0), np.random.default_rng(5)).judge(batch)
    assert a == b


@pytest.mark.parametrize(
    "kwargs",
    [
        {"temperature": 0},
        {"temperature": 1, "mistake_rate": 1.5},
        {"temperature": 1, "myopic_discount": 0},
    ],
)
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        EmulatorSettings(**kwargs)
