"""Hopper and Walker2d, kept for distribution learning: their basic cost is gymnasium's own
reward, their episodes never end early, and their shipped demos really walk."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from tests.trainer.smoke import assert_draws
from trainer.experts import load_demos, shipped_dir
from trainer.tasks import all_tasks, get_task, require_transfer

ENVS = {"hopper": "Hopper-v5", "walker2d": "Walker2d-v5"}


@pytest.mark.parametrize("name", sorted(ENVS))
def test_not_a_transfer_task(name):
    task = get_task(name)
    assert not task.transfer and len(task.mode_costs) == 1 and task.oracle_mode == 0
    assert name in [t.name for t in all_tasks()]
    assert name not in [t.name for t in all_tasks(transfer_only=True)]
    with pytest.raises(ValueError, match="distribution learning only"):
        require_transfer(task)


@pytest.mark.parametrize("name", sorted(ENVS))
def test_basic_cost_is_the_negated_gymnasium_reward(name):
    """Over random actions, per step: our cost on the observation before the step against
    gymnasium's reward of that step (velocity from the displacement over the step)."""
    task = get_task(name)
    env = gym.make(ENVS[name], terminate_when_unhealthy=False).unwrapped
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    ours, theirs = [], []
    for _ in range(300):
        action = rng.uniform(-1, 1, env.action_space.shape)
        ours.append(task.basic_cost(obs[None], action[None])[0])
        obs, reward, *_ = env.step(action)
        theirs.append(-reward)
    ours, theirs = np.array(ours), np.array(theirs)
    # Our v_x is the velocity at the start of the step, theirs the mean over it: the
    # sums agree (up to the steps where health changes) and the per-step costs track
    # theirs one step later.
    assert ours.sum() == pytest.approx(theirs.sum(), rel=0.05, abs=5.0)
    assert np.corrcoef(ours[1:], theirs[:-1])[0, 1] > 0.95
    env.close()


@pytest.mark.parametrize("name", sorted(ENVS))
def test_fallen_walker_keeps_going_without_reward(name):
    task = get_task(name)
    env = task.make_env()
    env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        # Full torque one way: every body here falls within a second.
        _, reward, terminated, truncated, info = env.step(np.ones(env.action_space.shape))
        assert reward == 0.0 and info == {} and not terminated
        steps += 1
    assert steps == task.horizon
    obs = env.unwrapped._get_obs()
    assert task.basic_cost(obs[None], np.zeros((1, env.action_space.shape[0])))[0] > -0.5
    env.close()


@pytest.mark.parametrize("name", sorted(ENVS))
def test_experts_train_where_a_fall_ends_the_episode(name):
    env = get_task(name).expert_env()
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated and steps < 200:
        _, reward, terminated, _, info = env.step(np.ones(env.action_space.shape))
        assert reward == 0.0 and info == {}
        steps += 1
    assert terminated
    env.close()


@pytest.mark.parametrize("name", sorted(ENVS))
def test_shipped_demos_walk_forward(name):
    task = get_task(name)
    folder = shipped_dir(task)
    demos = load_demos(folder / "demos.npz")
    report = json.loads((folder / "experts.json").read_text())
    assert len(demos) == report["n_demos"]
    assert all(d.length == task.horizon for d in demos)
    # Healthy and moving forward on average: far below a standing body's cost of -1 a step.
    costs = np.array([d.basic_cost for d in demos]) / task.horizon
    assert costs.mean() < -1.5, costs.mean()


@pytest.mark.parametrize("name", sorted(ENVS))
def test_renderer_draws_a_demonstration(name):
    task = get_task(name)
    assert_draws(task, load_demos(shipped_dir(task) / "demos.npz")[0])
