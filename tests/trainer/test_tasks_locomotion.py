"""Hopper, Walker2d and Humanoid, kept for distribution learning: their basic cost is
gymnasium's own reward, their episodes never end early, their shipped demos do what their
experts do, and the learner explores with the demos' own noise."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from tests.trainer.smoke import assert_draws
from trainer.experts import load_demos, shipped_dir
from trainer.tasks import all_tasks, get_task, require_transfer

ENVS = {"hopper": "Hopper-v5", "walker2d": "Walker2d-v5", "humanoid": "Humanoid-v5"}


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


def test_humanoid_velocity_is_the_centre_of_mass_s():
    """Humanoid's ``v_x`` comes from the observation's ``cinert`` and ``cvel``: averaged over
    the step, it is gymnasium's ``x_velocity`` (the centre of mass's displacement over the
    step), which the torso's own ``qvel[0]`` is not."""
    from trainer.tasks.locomotion import humanoid_mass_center_vx

    env = gym.make("Humanoid-v5", terminate_when_unhealthy=False).unwrapped
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    ours, root, theirs = [], [], []
    for _ in range(300):
        action = rng.uniform(env.action_space.low, env.action_space.high)
        before = humanoid_mass_center_vx(obs[None])[0]
        root.append(obs[22])
        obs, _, _, _, info = env.step(action)
        ours.append((before + humanoid_mass_center_vx(obs[None])[0]) / 2)
        theirs.append(info["x_velocity"])
    ours, root, theirs = np.array(ours), np.array(root), np.array(theirs)
    assert np.corrcoef(ours, theirs)[0, 1] > 0.98
    assert np.abs(ours - theirs).max() < 0.2
    assert np.abs(root - theirs).max() > 0.5  # the root's velocity would not do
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
    costs = np.array([d.basic_cost for d in demos]) / task.horizon
    if name == "humanoid":
        # Its 2M-step PPO expert stays up 84-209 steps before it falls (random actions: 17-35).
        from trainer.tasks.locomotion import humanoid_upright

        healthy = [int(humanoid_upright(d.obs).sum()) for d in demos]
        assert min(healthy) >= 80, healthy
        assert costs.mean() < -0.5, costs.mean()  # random actions: +0.05 to +0.2 a step
    else:
        # Healthy and moving forward on average: far below a standing body's -1 a step.
        assert costs.mean() < -1.5, costs.mean()


@pytest.mark.parametrize("name", sorted(ENVS))
def test_renderer_draws_a_demonstration(name):
    task = get_task(name)
    assert_draws(task, load_demos(shipped_dir(task) / "demos.npz")[0])


@pytest.mark.parametrize("name", [*sorted(ENVS), "halfcheetah-backward"])
def test_learner_explores_with_the_demos_own_noise(name):
    """D includes ``pi(a | s)``: the learner's action std at the demonstrated states is the
    noise the demos were recorded with, and it is the same at every state (no gSDE)."""
    import torch

    from trainer.config import TransferConfig
    from trainer.transfer import Learner

    task = get_task(name)
    folder = shipped_dir(task)
    report = json.loads((folder / "experts.json").read_text())
    assert report["noise_std"] == task.demo_noise_std
    config = TransferConfig.for_task(name, budget="smoke", render=False, seed=0)
    demos = load_demos(folder / "demos.npz")[:2]
    learner = Learner.fresh(
        task,
        demos,
        policy=config.policy,
        irl=config.irl,
        bc_epochs=0,
        seed=0,
        rng=np.random.default_rng(0),
    )
    obs = torch.as_tensor(np.concatenate([d.obs[:-1] for d in demos]), dtype=torch.float32)
    with torch.no_grad():
        std = learner.model.policy.get_distribution(obs).distribution.stddev.numpy()
    np.testing.assert_allclose(std, task.demo_noise_std, rtol=1e-4)
