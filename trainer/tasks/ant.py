"""Ant that moves fast in any planar direction, transferred to moving fast along ``+y``.

Basic task: move fast, whichever way, ``c_b = -|v_xy| - healthy + 0.1 |a|^2``. Its modes are
the four axis directions ``u_k`` (``+x, +y, -x, -y``), mode cost ``c_b - v . u_k``: fast, and
along ``u_k``. Target task: the basic task, and along ``+y``: ``c_tar = c_b - v_y``, so the
emulator's hidden cost is ``c_h = c_tar - c_b = -v_y``: the further along ``+y``, the better.
The ``+y`` mode's cost is ``c_tar`` itself, so its expert is the oracle (``oracle_mode``), as
the mountain car's right-peak expert and HalfCheetah's backward one are at the oracle's level.
Every mode expert trains for the oracle's 1.6M steps. Until commit 3a4fa97 (2026-12-21) the
mode cost was ``-v . u_k - healthy + 0.1 |a|^2`` (800,000 steps for the sideways experts):
the ``+y`` expert trained on it (1.6M steps) scored 0.85 against the oracle on ``c_tar``, and
Winnow, which imitates what the verdicts select, reached 0.77 (benchmarks/RESULTS.md, "What
the unmet tasks lack"); with the oracle as the ``+y`` demonstrator it passes the bar (the
figures are at ``learner_overrides`` below).

The first version had ``c_tar = -v_y - healthy + 0.1 |a|^2`` (the ``+y`` mode's cost), whose
``c_h = |v_xy| - v_y`` is zero for an ant that stands still just as for one running along
``+y``: in both seeds of its transfer run the emulator's selection drifted towards standing
still, every episode slower than the last, until the rejections fell below epsilon at
episodes 4 and 6 (benchmarks/RESULTS.md, "Ant task"). Now standing still is judged as an
ant running sideways (``c_h = 0``), and one running along ``+y`` at 1 m/s has ``C_h = -300``.
The oracle is PPO on this ``c_tar`` (the fastest ``+y`` runner), trained on its own.

The environment is gymnasium's Ant-v5 without the contact forces in the observation
(``include_cfrc_ext_in_observation=False``), so the observation is ``qpos[2:]`` (27 - 14 = 13
entries: torso height, orientation quaternion, 8 joint angles) then ``qvel`` (14), and
``obs[13], obs[14]`` are the torso's world-frame ``v_x, v_y`` (``qvel[0:2]``). Its reward and
info (which hold the velocity) are dropped. ``make_env`` never ends an episode early, so a
flipped ant just lies there for the rest of the ``HORIZON``; the experts alone train with
gymnasium's termination when the torso leaves ``0.2 < z < 1.0`` (``Task.expert_env``), as
Hopper's and Walker2d's do.

The healthy term (gymnasium's ``healthy_reward = 1`` while ``0.2 < z < 1.0``) is in every
cost, so it cancels from ``c_h``; without it an expert that falls early loses nothing it has
not yet earned, and the experts are trained with a small budget (one CPU core). The control
weight is 0.1 rather than gymnasium's 0.5: with 8 actuators at 0.5 a full-torque step costs
4, several times what a PPO ant of this budget earns in speed (about 1 m/s), and the cheapest
policy would be to stand still.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
from gymnasium.envs.mujoco.ant_v5 import AntEnv

from trainer.tasks.base import NoReward, PPOSettings, Task, gaussian_exploration, register

HORIZON = 300
"""15 s at dt = 0.05 (frame skip 5 of 0.01 s): a gait needs a second or two to pick a
heading, and a clip of 15 s still shows at a glance which way the ant went; 300 steps keep a
rollout at a third of gymnasium's 1000-step limit, which matters on one core."""
DT = 0.05
Z = 0
"""Index of the torso height ``qpos[2]``."""
VX, VY = 13, 14
"""Indices of the torso's world-frame velocity ``qvel[0], qvel[1]`` (after ``qpos[2:]``)."""
CONTROL_WEIGHT = 0.1
HEALTHY_REWARD = 1.0
HEALTHY_Z = (0.2, 1.0)
"""gymnasium Ant-v5's ``healthy_z_range``."""
DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
"""``u_k`` of the four modes: ``+x, +y, -x, -y`` (mode ``k`` at angle ``k pi / 2``)."""
NOISE_STD = 0.15
"""Action noise of the demonstrations and of the learner's exploration (they must agree: see
``TASK`` below)."""


def make_env(*, terminate: bool = False) -> gym.Env:
    """Ant-v5 with reward 0, empty info and a fixed horizon (``terminate`` for the experts)."""
    env = AntEnv(include_cfrc_ext_in_observation=False, terminate_when_unhealthy=terminate)
    return gym.wrappers.TimeLimit(NoReward(env), max_episode_steps=HORIZON)


def _velocity(obs: np.ndarray) -> np.ndarray:
    """``(N, 2)`` planar torso velocity."""
    return obs[:, [VX, VY]].astype(np.float64)


def _healthy(obs: np.ndarray) -> np.ndarray:
    z = obs[:, Z]
    return ((HEALTHY_Z[0] < z) & (z < HEALTHY_Z[1])).astype(np.float64)


def _rest(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The part every cost shares: ``-healthy + 0.1 |a|^2`` (cancels from ``c_h``)."""
    return -HEALTHY_REWARD * _healthy(obs) + CONTROL_WEIGHT * np.square(actions).sum(axis=1)


def basic_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b = -|v_xy| - healthy + 0.1 |a|^2``: fast in any planar direction."""
    return -np.linalg.norm(_velocity(obs), axis=1) + _rest(obs, actions)


def target_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_tar = c_b - v_y``: fast, and along ``+y`` (``c_h = -v_y``)."""
    return basic_cost(obs, actions) - _velocity(obs)[:, 1]


def _mode_cost(k: int, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b - v . u_k``: fast, and along ``u_k`` (the ``+y`` mode's is ``c_tar`` itself)."""
    return basic_cost(obs, actions) - _velocity(obs) @ DIRECTIONS[k]


MODE_COSTS = tuple(functools.partial(_mode_cost, k) for k in range(len(DIRECTIONS)))


def drift_direction(obs: np.ndarray) -> int:
    """Mode of a demonstration from its first observation: the axis direction nearest to the
    way the torso already drifts at reset (``v_x, v_y ~ N(0, 0.1)`` independently, so each of
    the four 90-degree sectors around ``+x, +y, -x, -y`` holds a quarter of the starts).

    As for HalfCheetah, "keep going roughly the way you are moving" makes the basic expert a
    function of the state that a Gaussian policy can imitate, not a coin flip per trajectory.
    """
    angle = np.arctan2(obs[VY], obs[VX])
    return int(np.round(angle / (np.pi / 2))) % len(DIRECTIONS)


TASK = register(
    Task(
        name="ant-direction",
        description="Ant. Basic: move fast in any planar direction. Target: move fast along +y.",
        make_env=make_env,
        horizon=HORIZON,
        dt=DT,
        basic_cost=basic_cost,
        target_cost=target_cost,
        mode_costs=MODE_COSTS,
        demo_mode=drift_direction,
        oracle_mode=1,
        expert_env=functools.partial(make_env, terminate=True),
        # Importing trainer.render picks the GL backend before mujoco is imported.
        renderer="trainer.render.presets:ant",
        # C_h = -sum v_y (benchmarks/ant_mix.py, batches of 50 rollouts at the demos' noise):
        # at T = 100 the basic expert's +y rollouts (the oracle's) are accepted with p 0.24 on
        # average, the other directions' with 0.00, so within the basic expert's mix the +y
        # runners win (against episode 1's slower candidates the verdicts also keep 4-5 +x
        # and 1-2 -x demonstrations, which drift towards +y: benchmarks/judged_demos.py); a batch
        # of the noisy oracle alone is accepted with p 0.19 (its speed varies), so the
        # half-rejected cap binds and the epsilon stop does not trigger (T = 200: 0.39, and
        # 0.00-0.04 for the other directions).
        emulator_temperature=100.0,
        # Demos and learner at action noise 0.15 with plain Gaussian exploration, not the
        # default 0.3 and gSDE: at 0.3 two of the five +y demos stalled (0.17 and 0.22 m/s)
        # and 17 of the 20 moved within 45 degrees of their mode; at 0.15 all 20 do (the
        # +y ones ran 1.24-1.76 m/s with the earlier experts; 0.15 was chosen on those: with
        # these, the oracle's, they run 0.14-2.08 m/s, the slowest a stall). The scores from
        # here through the judged demonstrations' 0.77 were measured with the earlier
        # experts (mode cost -v . u_k - healthy + 0.1 |a|^2, 800,000 steps). Score at
        # episode 10 (benchmarks/RESULTS.md, "Ant: demos and learner at noise 0.15"):
        # 0.39 +- 0.20 on 6 seeds, against -0.08 +- 0.08 (3 seeds) for gSDE on the
        # noise-0.3 demos (-0.28 for gSDE on these demos, 1 seed); with the rejected
        # candidates as D's negatives too (irl.rejected_negatives, as the reacher has it)
        # 0.55 +- 0.07 on 6 seeds, higher on 4 of them.
        # From episode 2 the candidates are drawn at log std -2.2 (std 0.11) while PPO keeps
        # exploring at 0.15: 0.69 +- 0.06 at episode 10 on 6 seeds against 0.55 +- 0.07,
        # every seed higher (+0.03 to +0.21). Narrower
        # (-2.6, std 0.074) lifted most seeds more but sank one into a slow +y gait whichever
        # episode it started at, since a narrow batch holds nothing much faster to choose
        # ("Ant: candidates at two thirds of the noise from episode 2").
        # Episode 1's batch also holds the 20 demonstrations, judged blind with its 50
        # candidates (policy.judged_demos): the verdicts accept the 5 +y ones and 3-6 that
        # run sideways, and those stay in every training set. 6 seeds: 0.77 +- 0.06 at
        # episode 10 against 0.69 +- 0.06, five seeds higher (+0.05 to +0.12), one level
        # ("HalfCheetah and the ant: the demonstrations judged in episode 1").
        # With these experts (mode costs c_b - v . u_k, so the +y demonstrations come from the
        # oracle) and PPO's learning rate x 0.9 per episode: 0.97 +- 0.19 at episode 10 on 6
        # seeds, the mean at least 0.9 from episode 9 ("Ant: every mode expert at the
        # oracle's 1,600,000 steps, merged"). Without the decay on these experts 0.89 +- 0.14
        # (four of six seeds lower than with it, seed 5 much higher: a difference within the
        # seed noise); the decay alone, on the earlier experts, ended at 0.79 +- 0.05.
        demo_noise_std=NOISE_STD,
        learner_overrides=(
            *gaussian_exploration(NOISE_STD),
            "irl.rejected_negatives=true",
            "policy.candidate_log_std=-2.2",
            "policy.candidate_log_std_from=2",
            "policy.judged_demos=true",
            "policy.learning_rate_decay=0.9",
        ),
        # PPO ran at 1500 steps/s on Ant (a 20k-step run, one thread; about 1000 with the
        # evaluations while the other core was busy; about 560 per process with three at
        # once on 2 cores). The oracle was still improving at 1.6M (benchmarks/RESULTS.md,
        # "Ant task"). Every mode expert gets the oracle's 1.6M steps (the +y one is the
        # oracle, so winnow demos trains 4 x 1.6M steps, one to two hours of one core): at
        # 800k on c_b - v . u_k the sideways ones ran 0.35-0.46 m/s along their mode (commit
        # 728c7de; benchmarks/RESULTS.md, "Ant: the +y demonstrations from the oracle").
        expert_ppo=PPOSettings(total_timesteps=1_600_000, oracle_timesteps=1_600_000),
    )
)
