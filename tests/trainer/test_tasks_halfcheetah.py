"""The halfcheetah-backward task: costs in closed form, a hidden-reward env, shipped demos
that hold both directions, and a smoke transfer run through the store."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.trainer.smoke import smoke_transfer
from trainer.experts import load_demos, shipped_dir
from trainer.tasks import all_tasks, get_task
from trainer.tasks.halfcheetah import VX

NAME = "halfcheetah-backward"


def _arrays(v_x: float, action: float, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    obs = np.zeros((n, 17), dtype=np.float32)
    obs[:, VX] = v_x
    return obs, np.full((n, 6), action, dtype=np.float32)


@pytest.fixture(scope="module")
def task():
    return get_task(NAME)


def test_registered(task):
    assert NAME in [t.name for t in all_tasks()]
    assert task.horizon * task.dt == pytest.approx(10.0)
    assert len(task.mode_costs) == 2


def test_costs_in_closed_form(task):
    still = _arrays(0.0, 0.0)
    forward = _arrays(3.0, 0.5)
    backward = _arrays(-3.0, 0.5)
    ctrl = 0.1 * 6 * 0.25
    np.testing.assert_allclose(task.basic_cost(*forward), -3.0 + ctrl)
    np.testing.assert_allclose(task.basic_cost(*backward), -3.0 + ctrl)
    np.testing.assert_allclose(task.target_cost(*backward), -6.0 + ctrl)
    np.testing.assert_allclose(task.target_cost(*forward), ctrl)
    # Running either way beats standing on c_b; only running backward beats it on c_tar, and
    # faster backward is better still.
    assert (task.basic_cost(*forward) < task.basic_cost(*still)).all()
    assert (task.target_cost(*backward) < task.target_cost(*still)).all()
    assert (task.target_cost(*forward) > task.target_cost(*backward)).all()
    assert (task.target_cost(*_arrays(-4.0, 0.5)) < task.target_cost(*backward)).all()
    # c_h = c_tar - c_b = v_x: the emulator ranks backward runners by speed, and puts a
    # still cheetah behind all of them.
    for v in (-2.0, 0.0, 1.5):
        np.testing.assert_allclose(task.hidden_cost(*_arrays(v, 0.7)), v, atol=1e-6)
    forward_mode, backward_mode = task.mode_costs
    assert (forward_mode(*forward) < forward_mode(*backward)).all()
    assert (backward_mode(*backward) < backward_mode(*forward)).all()
    np.testing.assert_allclose(backward_mode(*forward), 3.0 + ctrl)
    assert task.oracle_mode is None  # the oracle is trained on c_tar, not a mode cost


def test_env_hides_the_reward_and_observes_the_x_velocity(task):
    env = task.make_env()
    try:
        env.reset(seed=0)
        for _ in range(5):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == 0.0 and info == {} and not terminated and not truncated
        assert obs[VX] == pytest.approx(env.unwrapped.data.qvel[0])
    finally:
        env.close()


def test_shipped_demos_run_both_ways(task):
    demos = load_demos(shipped_dir(task) / "demos.npz")
    report = json.loads((shipped_dir(task) / "experts.json").read_text())
    assert len(demos) == report["n_demos"]
    assert all(d.length == task.horizon for d in demos)
    speed = np.array([d.obs[:-1, VX].mean() for d in demos])
    modes = np.array(report["demo_modes"])
    # Balanced, and each demonstration really runs the way its mode says, fast.
    assert (modes == 0).sum() == (modes == 1).sum() == len(demos) // 2
    assert (speed[modes == 0] > 1.0).all() and (speed[modes == 1] < -1.0).all()
    # The basic expert (half of it runs forward) is far from the oracle on c_tar, next to
    # the standard errors of the two means (100 evaluation rollouts each).
    gap = report["basic_target_cost"] - report["oracle_target_cost"]
    stderr = np.hypot(report["basic_target_cost_std"], report["oracle_target_cost_std"]) / 10
    assert gap > 5 * stderr


def test_smoke_transfer_run(factory, data_dir):
    _, stats = smoke_transfer(factory, data_dir, NAME)
    assert [s.episode for s in stats] == [1, 2]
