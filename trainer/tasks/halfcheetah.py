"""HalfCheetah that runs fast in either direction, transferred to running backward.

Basic task: run fast, forward or backward, ``c_b = -|v_x| + 0.1 |a|^2``. Target task: run
backward, ``c_tar = v_x + 0.1 |a|^2``. The emulator's hidden cost is then
``c_h = c_tar - c_b = v_x + |v_x| = 2 max(v_x, 0)``: it charges forward running only, so a
backward runner and a forward one differ by twice the forward runner's distance.

The environment is gymnasium's HalfCheetah-v5 with its defaults
(``exclude_current_positions_from_observation=True``), so ``obs[8]`` is the torso's x
velocity ``qvel[0]``. Its reward and info (which hold the forward velocity) are dropped:
the learner must not see either cost.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv

from trainer.tasks.base import NoReward, PPOSettings, Task, register

HORIZON = 200
"""10 s at dt = 0.05 (frame skip 5 of 0.01 s): long enough to see which way the cheetah
runs once it is up to speed (about 1 s), short enough to judge a clip at a glance and to keep
each rollout cheap; both costs are per step, so a longer horizon adds nothing new."""
DT = 0.05
VX = 8
"""Index of the torso's x velocity ``qvel[0]`` in the observation."""
CONTROL_WEIGHT = 0.1


def make_env() -> gym.Env:
    """HalfCheetah's own reward and info carry the forward velocity, i.e. both costs: they are
    dropped. It never terminates, so every episode is ``HORIZON`` long."""
    return gym.wrappers.TimeLimit(NoReward(HalfCheetahEnv()), max_episode_steps=HORIZON)


def _velocity(obs: np.ndarray) -> np.ndarray:
    return obs[:, VX].astype(np.float64)


def _control(actions: np.ndarray) -> np.ndarray:
    return CONTROL_WEIGHT * np.square(actions).sum(axis=1)


def basic_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b = -|v_x| + 0.1 |a|^2``: fast in either direction."""
    return -np.abs(_velocity(obs)) + _control(actions)


def target_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_tar = v_x + 0.1 |a|^2``: fast backward (``c_h = 2 max(v_x, 0)``)."""
    return _velocity(obs) + _control(actions)


def _forward(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return -_velocity(obs) + _control(actions)


def _backward(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return _velocity(obs) + _control(actions)


def _drift_direction(obs: np.ndarray) -> int:
    """Mode of a demonstration from its first observation: the way the torso already
    drifts at reset (``v_x ~ N(0, 0.1)``), 0 forward, 1 backward.

    A coin flip per trajectory would make the basic expert a mixture that a Gaussian policy
    collapses onto one side of; "keep going the way you are moving" is a function of the
    state that it can imitate, and each half of ``B_0`` holds one direction.
    """
    return int(obs[VX] < 0.0)


def make_renderer(settings):
    """Clip renderer: side view following the torso (the clips benchmark's preset)."""
    from trainer.gl import configure_gl

    configure_gl()  # before mujoco is first imported
    from trainer.render.presets import half_cheetah

    return half_cheetah(settings)


TASK = register(
    Task(
        name="halfcheetah-backward",
        description="HalfCheetah. Basic: run fast in either direction. Target: run backward.",
        make_env=make_env,
        horizon=HORIZON,
        dt=DT,
        basic_cost=basic_cost,
        target_cost=target_cost,
        mode_costs=(_forward, _backward),
        demo_mode=_drift_direction,
        # The backward mode's cost is c_tar: its expert is the oracle (4M steps). A 1M-step
        # backward expert ran 4.9 m/s against the oracle's 6.0 and capped transfer by
        # imitation at a score of 0.75 (benchmarks/RESULTS.md, HalfCheetah task).
        oracle_mode=1,
        renderer="trainer.tasks.halfcheetah:make_renderer",
        # C_h of the shipped demos: forward 670-890, backward 0.4-3.3 (up to 35 for the
        # noisy backward expert). T = 100 accepts such a backward runner with p >= 0.7 (about
        # 4 % of the noisy backward expert's rollouts would be rejected, so the epsilon stop
        # can trigger) and a forward one with p < 1e-3. C_h = 2 max(v_x, 0) says nothing
        # about speed: running backward slowly passes as well as fast.
        emulator_temperature=100.0,
        # The repo's PPO defaults (no observation normalization in this code path). The
        # oracle trains 4x as long as a mode expert: it gained 5 % from 2M to 4M steps, close
        # to its plateau (learning curves: benchmarks/RESULTS.md, "HalfCheetah task").
        expert_ppo=PPOSettings(total_timesteps=1_000_000, oracle_timesteps=4_000_000),
    )
)
