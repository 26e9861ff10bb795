"""HalfCheetah that runs fast in either direction, transferred to running backward.

Basic task: run fast, forward or backward, ``c_b = -|v_x| + 0.1 |a|^2``. Target task: run
backward fast, ``c_tar = c_b + v_x = v_x - |v_x| + 0.1 |a|^2`` (``2 v_x`` plus the control
cost when running backward, the control cost alone when running forward). The emulator's
hidden cost is then ``c_h = c_tar - c_b = v_x``: each metre run backward lowers it, each metre
forward raises it, so it ranks backward runners by their speed.

The first version had ``c_tar = v_x + 0.1 |a|^2``, i.e. ``c_h = 2 max(v_x, 0)``, which rates a
cheetah standing still as well as the fastest backward runner: transfer turned the cheetah
around but never made it fast (benchmarks/RESULTS.md, "HalfCheetah task").

The environment is gymnasium's HalfCheetah-v5 with its defaults
(``exclude_current_positions_from_observation=True``), so ``obs[8]`` is the torso's x
velocity ``qvel[0]``. Its reward and info (which hold the forward velocity) are dropped:
the learner must not see either cost.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv

from trainer.tasks.base import NoReward, PPOSettings, Task, gaussian_exploration, register

HORIZON = 200
"""10 s at dt = 0.05 (frame skip 5 of 0.01 s): long enough to see which way the cheetah
runs once it is up to speed (about 1 s), short enough to judge a clip at a glance and to keep
each rollout cheap; both costs are per step, so a longer horizon adds nothing new."""
DT = 0.05
VX = 8
"""Index of the torso's x velocity ``qvel[0]`` in the observation."""
CONTROL_WEIGHT = 0.1
NOISE_STD = 0.1
"""Action noise of the demonstrations and of the learner's exploration (they must agree: see
``TASK`` below)."""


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
    """``c_tar = c_b + v_x``: fast backward (``c_h = v_x``)."""
    return basic_cost(obs, actions) + _velocity(obs)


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
        # The backward expert trains 4M steps on its mode cost v_x + ctrl: a 1M-step one ran
        # 4.9 m/s against 6.0 at 4M. (The shipped one is the first version's oracle, whose
        # c_tar was that mode cost: seed 100.) The oracle fine-tunes it on c_tar = c_b + v_x:
        # PPO on c_tar from scratch (4M steps) found a slower gait, best C_tar -2210 against
        # the backward expert's -2361 (step 0 of the oracle curve in experts.json; see
        # benchmarks/RESULTS.md, "HalfCheetah task, third version").
        oracle_init_mode=1,
        # Plain Gaussian exploration of the demos' own std, not gSDE: D's pi(a | s) then
        # rates B_0's actions by the noise that made them, and the candidates still differ
        # in where they go, by direction. Measured, 3 seeds (RESULTS.md, "HalfCheetah with a
        # learner of the demos' noise"): score 0.45 +- 0.01 at episode 10 against gSDE's
        # -0.12 +- 0.07. Without the -log pi reward term that such a learner drops
        # (gaussian_exploration), 0.54 +- 0.01 ("HalfCheetah without the -log pi term").
        # Std 0.1 for both, not the default 0.3: a learner at 0.3 learns a gait that runs
        # well under that noise (as well as the oracle does under it) and whose mean is slow.
        # Score at episode 10 without episode 1's cost (below), 6 seeds each: 0.3 0.53 +-
        # 0.06, 0.1 0.70 +- 0.10, 0.15 0.74 +- 0.05 (3 seeds: 0.05 0.21 +- 0.20, 0.2 0.60
        # +- 0.04; "HalfCheetah: the policy under its own noise", "HalfCheetah: noise 0.15
        # on six seeds"). With it, 0.1 and 0.15 are level at the default budget (0.82 +-
        # 0.03 and 0.80 +- 0.05, 6 seeds) and 0.1 is ahead at the paper budget (0.91 +-
        # 0.02 on seeds 0-2, 0.87 +- 0.04 on 6, against 0.15's 0.80 +- 0.06 on seeds 0-2;
        # "HalfCheetah with episode 1's cost by default").
        demo_noise_std=NOISE_STD,
        # Episode 1's cost kept in the policy's reward (irl.basic_cost_weight): the verdicts
        # rate c_h = v_x alone, and c_1 keeps rewarding what c_b and c_tar share (the
        # control cost, a gait that runs). 6 seeds at noise 0.15, default budget: 0.80 +-
        # 0.05 against 0.74 +- 0.05 ("Episode 1's cost as an anchor").
        # From episode 2 the candidates are drawn at log std -3.0 (std 0.05) while PPO keeps
        # exploring at 0.1: at the policy's own noise the accepted half ran slower than the
        # noiseless policy that is scored (-2,095 against -2,219 on c_tar at episode 10);
        # episode 1's batch stays wide, so it still tells the two directions apart. 6 seeds,
        # default budget 0.87 +- 0.04 against 0.82 +- 0.03, paper budget 0.87 +- 0.04 as
        # before ("HalfCheetah: candidates at half the noise from episode 2").
        # Episode 1's batch also holds the 20 demonstrations, judged blind with its 50
        # candidates (policy.judged_demos): the verdicts accept the 10 backward ones, which
        # then stay in every training set. 6 seeds, default budget: 0.92 +- 0.02 at episode
        # 10 (at least 0.90 from episode 5, every seed at least 0.90 at episode 10), against
        # 0.87 +- 0.04 ("HalfCheetah and the ant: the demonstrations judged in episode 1").
        learner_overrides=(
            *gaussian_exploration(NOISE_STD),
            "irl.basic_cost_weight=1",
            "policy.candidate_log_std=-3.0",
            "policy.candidate_log_std_from=2",
            "policy.judged_demos=true",
        ),
        renderer="trainer.tasks.halfcheetah:make_renderer",
        # C_h of the shipped demos (benchmarks/experts.py): forward 470 to 620, backward
        # -1168 to -987 (with the demos' action noise). By exp(-(C_h - min C_h) / T) with
        # T = 100, a forward demo next to a backward one (C_h at least 1,457 higher) is
        # accepted with p < 1e-5, and a backward runner 1 m/s slower than the batch's best
        # (C_h 200 higher) with p = exp(-2) = 0.14: the verdicts rank speed as well as
        # direction.
        emulator_temperature=100.0,
        # The repo's PPO defaults (no observation normalization in this code path). The
        # backward expert gained 5 % from 2M to 4M steps, close to its plateau (learning
        # curves: benchmarks/RESULTS.md, "HalfCheetah task"); the oracle fine-tunes it 1M.
        expert_ppo=PPOSettings(
            total_timesteps=1_000_000,
            oracle_timesteps=1_000_000,
            mode_timesteps=(1_000_000, 4_000_000),
        ),
    )
)
