"""Shipped experts: re-recording demonstrations without training, a mode whose expert is the
oracle, and an oracle that starts from a mode expert."""

from __future__ import annotations

import dataclasses
import shutil

import pytest
import torch

from trainer.experts import load_demos, make_shipped, shipped_dir
from trainer.tasks import get_task


def test_reuse_oracle_records_demos_again_without_training(tmp_path):
    task = dataclasses.replace(get_task("mountaincar-two-peaks"), oracle_mode=1)
    out = tmp_path / "shipped"
    shutil.copytree(shipped_dir(task), out)
    oracle_bytes = (out / "oracle.zip").read_bytes()
    report = make_shipped(
        task, seed=3, n_demos=4, out=out, reuse_experts=True, reuse_oracle=True, eval_episodes=4
    )
    assert (out / "oracle.zip").read_bytes() == oracle_bytes  # kept, not trained again
    assert len(load_demos(out / "demos.npz")) == 4
    assert sorted(set(report.demo_modes)) == [0, 1]
    # Mode 1's expert is the oracle: the same network, and the oracle's curve.
    from stable_baselines3 import PPO

    oracle = PPO.load(out / "oracle.zip", device="cpu").policy.state_dict()
    expert = PPO.load(out / "expert_1.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(oracle[k], expert[k]) for k in oracle)
    assert report.mode_curves[1] == report.oracle_curve


def test_oracle_starts_from_the_named_mode_expert(tmp_path):
    """``oracle_init_mode``: the oracle starts from that expert's weights, its curve from
    that expert's cost on c_tar, and it stays the expert unless PPO finds a better policy
    (here: 256 steps, no evaluation after the start)."""
    from stable_baselines3 import PPO

    base = get_task("mountaincar-two-peaks")
    ppo = dataclasses.replace(base.expert_ppo, n_envs=2, n_steps=64, oracle_timesteps=256)
    task = dataclasses.replace(base, oracle_init_mode=1, expert_ppo=ppo)
    out = tmp_path / "shipped"
    shutil.copytree(shipped_dir(task), out)
    expert = PPO.load(out / "expert_1.zip", device="cpu").policy.state_dict()
    report = make_shipped(task, seed=3, n_demos=2, out=out, reuse_experts=True, eval_episodes=2)
    assert [p.steps for p in report.oracle_curve] == [0]
    oracle = PPO.load(out / "oracle.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(oracle[k], expert[k]) for k in oracle)


def test_task_rejects_oracle_modes_it_does_not_have():
    base = get_task("mountaincar-two-peaks")
    with pytest.raises(ValueError, match="oracle_init_mode=2, it has 2 modes"):
        dataclasses.replace(base, oracle_init_mode=2)
    with pytest.raises(ValueError, match="oracle_init_mode is oracle_mode"):
        dataclasses.replace(base, oracle_mode=1, oracle_init_mode=1)
    with pytest.raises(ValueError, match="mode_timesteps has 1 entries for 2 modes"):
        dataclasses.replace(
            base, expert_ppo=dataclasses.replace(base.expert_ppo, mode_timesteps=(1000,))
        )


def test_mode_experts_train_the_steps_their_mode_is_given(tmp_path):
    from stable_baselines3 import PPO

    base = get_task("mountaincar-two-peaks")
    ppo = dataclasses.replace(
        base.expert_ppo, n_envs=2, n_steps=64, oracle_timesteps=128, mode_timesteps=(128, 256)
    )
    out = tmp_path / "shipped"
    make_shipped(
        dataclasses.replace(base, expert_ppo=ppo), seed=0, n_demos=2, out=out, eval_episodes=2
    )
    steps = [PPO.load(out / f"expert_{m}.zip", device="cpu").num_timesteps for m in (0, 1)]
    assert steps == [128, 256]


def test_demos_carry_the_task_s_own_action_noise(tmp_path):
    """``Task.demo_noise_std``: the demos' actions are the expert's mean plus that noise (the
    humanoid's actions lie in [-0.4, 0.4], so the default 0.3 would swamp them)."""
    import numpy as np
    from stable_baselines3 import PPO

    from trainer.rollout import sb3_actor

    task = dataclasses.replace(get_task("reacher-two-targets"), demo_noise_std=0.05)
    out = tmp_path / "shipped"
    shutil.copytree(shipped_dir(task), out)
    report = make_shipped(
        task, seed=3, n_demos=4, out=out, reuse_experts=True, reuse_oracle=True, eval_episodes=2
    )
    assert report.noise_std == 0.05
    experts = [PPO.load(out / f"expert_{m}.zip", device="cpu") for m in (0, 1)]
    means = [sb3_actor(e.policy, deterministic=True) for e in experts]
    noise = []
    for demo, mode in zip(load_demos(out / "demos.npz"), report.demo_modes, strict=True):
        mean = means[mode](demo.obs[:-1])
        inside = (np.abs(mean) < 0.8) & (np.abs(demo.actions) < 1.0)  # rollout clips to [-1, 1]
        noise.append((demo.actions - mean)[inside])
    noise = np.concatenate(noise)
    assert len(noise) > 100
    assert noise.std() == pytest.approx(0.05, rel=0.2)


def test_ppo_on_a_known_cost_with_the_learner_s_settings():
    """``train_ppo(learner=...)``: PPO built as Winnow's learner is (its fixed std, its
    environments, no early termination) and trained on reward ``-cost``; without a step
    count it refuses."""
    import numpy as np

    from trainer.config import TransferConfig
    from trainer.experts import train_ppo

    task = get_task("mountaincar-two-peaks")
    config = TransferConfig.for_task(task.name, budget="smoke")
    policy = dataclasses.replace(config.policy, n_envs=2, n_steps=64, batch_size=64)
    with pytest.raises(ValueError, match="needs total_timesteps"):
        train_ppo(task, task.target_cost, seed=0, learner=policy)
    model, curve = train_ppo(
        task, task.target_cost, seed=0, total_timesteps=128, eval_every=64, learner=policy
    )
    assert model.n_envs == 2 and model.num_timesteps == 128
    assert not model.policy.log_std.requires_grad  # the learner's std is fixed
    assert np.allclose(model.policy.log_std.detach().numpy(), policy.log_std_init)
    assert [p.steps for p in curve] == [64, 128]
    # The environment pays -c_tar: one step's reward is minus the task's cost of that step.
    env = model.get_env()
    obs = env.reset()
    action = np.zeros((2, *env.action_space.shape), dtype=np.float32)
    _, reward, _, _ = env.step(action)
    expected = [-task.target_cost(obs[i : i + 1], action[i : i + 1])[0] for i in range(2)]
    assert np.allclose(reward, expected, atol=1e-5)
