"""Hopper, Walker2d and Humanoid, for distribution learning only (the paper's first experiment).

These tasks have one mode and no target: ``c_tar = c_b``, so there is nothing to transfer
(``transfer=False``: ``winnow train`` and ``POST /api/runs`` refuse them). They exist so that
``winnow demos`` can train their PPO experts and ``benchmarks/paper.py imitation`` can compare
Winnow's IRL with GAIL on the experts' demonstrations, on the same code path as the transfer
tasks.

The basic cost is gymnasium's v5 reward with its default weights, negated and written on the
observation before the step (the torso's x velocity ``qvel[0]`` stands in for the x
displacement over the step): ``c_b = -(v_x + healthy) + 1e-3 |a|^2``. The episode never
terminates early, so every trajectory is ``HORIZON`` long as the rest of Winnow expects; a
fallen walker simply stops earning the healthy bonus. The experts alone train with gymnasium's
early termination on a fall (``Task.expert_env``): without it PPO settled for standing
still (Hopper, 1M steps: 0.07 m/s). The environments' own reward and info are dropped, as
for every task.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.envs.mujoco.humanoid_v5 import HumanoidEnv
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv

from trainer.tasks.base import NoReward, PPOSettings, Task, gaussian_exploration, register

HORIZON = 500
"""4 s at dt = 0.008 (frame skip 4 of 0.002 s): several hops or strides, at half the cost
of gymnasium's 1000-step limit per rollout."""
DT = 0.008
CONTROL_WEIGHT = 1e-3
HEALTHY_REWARD = 1.0


@dataclass(frozen=True)
class _Body:
    """Where a planar walker's state sits in its v5 observation, and when it is healthy."""

    vx: int
    """Index of ``qvel[0]`` (observation = ``qpos[1:]`` then ``qvel``)."""
    z_range: tuple[float, float]
    angle_range: tuple[float, float]
    state_limit: float | None
    """Hopper also requires ``|qpos[2:]|, |qvel| < 100``; Walker2d does not."""

    def healthy(self, obs: np.ndarray) -> np.ndarray:
        z, angle = obs[:, 0], obs[:, 1]
        ok = (self.z_range[0] < z) & (z < self.z_range[1])
        ok &= (self.angle_range[0] < angle) & (angle < self.angle_range[1])
        if self.state_limit is not None:
            ok &= np.all(np.abs(obs[:, 1:]) < self.state_limit, axis=1)
        return ok.astype(np.float64)

    def cost(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        velocity = obs[:, self.vx].astype(np.float64)
        control = CONTROL_WEIGHT * np.square(actions).sum(axis=1)
        return -(velocity + HEALTHY_REWARD * self.healthy(obs)) + control


HOPPER = _Body(vx=5, z_range=(0.7, np.inf), angle_range=(-0.2, 0.2), state_limit=100.0)
WALKER = _Body(vx=8, z_range=(0.8, 2.0), angle_range=(-1.0, 1.0), state_limit=None)


def make_hopper(*, terminate: bool = False) -> gym.Env:
    env = HopperEnv(terminate_when_unhealthy=terminate)
    return gym.wrappers.TimeLimit(NoReward(env), max_episode_steps=HORIZON)


def make_walker(*, terminate: bool = False) -> gym.Env:
    env = Walker2dEnv(terminate_when_unhealthy=terminate)
    return gym.wrappers.TimeLimit(NoReward(env), max_episode_steps=HORIZON)


def make_humanoid(*, terminate: bool = False) -> gym.Env:
    env = HumanoidEnv(terminate_when_unhealthy=terminate)
    return gym.wrappers.TimeLimit(NoReward(env), max_episode_steps=HORIZON)


HUMANOID_CINERT = slice(45, 175)
"""``cinert[1:]`` in Humanoid-v5's observation (after ``qpos[2:]``, 22, and ``qvel``, 23): per
body ``(I (6), m c (3), m)``, c the body's centre of mass from the tree's."""
HUMANOID_CVEL = slice(175, 253)
"""``cvel[1:]``: per body ``(angular (3), linear (3))`` velocity at the tree's centre of mass."""
HUMANOID_CONTACT = 78
"""The observation ends with ``cfrc_ext[1:]``: 13 bodies, 6 forces each."""


def humanoid_mass_center_vx(obs: np.ndarray) -> np.ndarray:
    """The x velocity of the whole body's centre of mass, gymnasium's ``x_velocity``:
    ``sum_i (m_i v_i + w_i x m_i c_i) / sum_i m_i`` over the bodies in the observation."""
    n = len(obs)
    cinert = obs[:, HUMANOID_CINERT].astype(np.float64).reshape(n, -1, 10)
    cvel = obs[:, HUMANOID_CVEL].astype(np.float64).reshape(n, -1, 6)
    mass, moment = cinert[..., 9], cinert[..., 6:9]
    momentum = mass[..., None] * cvel[..., 3:] + np.cross(cvel[..., :3], moment)
    return momentum.sum(axis=1)[:, 0] / mass.sum(axis=1)


def humanoid_upright(obs: np.ndarray) -> np.ndarray:
    """Gymnasium's "healthy" humanoid: the torso's height ``qpos[2]`` in (1, 2)."""
    return (obs[:, 0] > 1.0) & (obs[:, 0] < 2.0)


def humanoid_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b`` of Humanoid: gymnasium's v5 reward negated, ``-(1.25 v_x + 5 healthy) + 0.1
    |a|^2 + min(5e-7 |F_contact|^2, 10)``, healthy while the torso's height is in (1, 2) and
    ``v_x`` the centre of mass's (the root's own velocity swings with the limbs)."""
    healthy = humanoid_upright(obs).astype(np.float64)
    velocity = humanoid_mass_center_vx(obs)
    control = 0.1 * np.square(actions).sum(axis=1)
    contact = np.minimum(5e-7 * np.square(obs[:, -HUMANOID_CONTACT:]).sum(axis=1), 10.0)
    return -(1.25 * velocity + 5.0 * healthy) + control + contact


def hopper_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b`` of Hopper: ``-(v_x + healthy) + 1e-3 |a|^2``."""
    return HOPPER.cost(obs, actions)


def walker_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b`` of Walker2d: ``-(v_x + healthy) + 1e-3 |a|^2``."""
    return WALKER.cost(obs, actions)


_EXPERT = PPOSettings(total_timesteps=1_000_000, oracle_timesteps=1_000_000)
"""The repo's PPO defaults for 1M steps: the single mode's expert is the "oracle" of
``c_tar = c_b``, so ``winnow demos`` trains one policy (learning curves in
benchmarks/RESULTS.md, "Distribution learning")."""


def _register(name: str, description: str, make_env, cost, **fields) -> Task:
    """One single-mode task whose expert is its own oracle (``c_tar = c_b``).

    Its learner explores with plain Gaussian noise of the demonstrations' own std, not with
    gSDE: D's ``pi(a | s)`` then rates a demonstrated action by the same noise that made it.
    With gSDE (whose std follows the policy's features) Winnow's D told the demos apart by
    their noise and its policy imitated them half as well (RESULTS.md, Hopper 0.53 against
    1.24 of the demos' score). HalfCheetah does the same (its candidates differ by the
    direction they run); the reacher and the ant keep gSDE, whose candidates must differ in
    where they go. Such a learner's reward has no ``-log pi`` term (``gaussian_exploration``).
    """
    explore = gaussian_exploration(fields.get("demo_noise_std", Task.demo_noise_std))
    return register(
        Task(
            name=name,
            description=f"{description} (distribution learning only: no target task).",
            make_env=make_env,
            horizon=HORIZON,
            dt=fields.pop("dt", DT),
            basic_cost=cost,
            target_cost=cost,
            mode_costs=(cost,),
            expert_env=functools.partial(make_env, terminate=True),
            oracle_mode=0,
            # Importing trainer.render picks the GL backend before mujoco is imported.
            renderer=f"trainer.render.presets:{name}",
            emulator_temperature=1.0,  # never used: no run is made of these tasks
            expert_ppo=fields.pop("expert_ppo", _EXPERT),
            transfer=False,
            learner_overrides=explore,
            **fields,
        )
    )


HOPPER_TASK = _register("hopper", "Hopper-v5, hop forward", make_hopper, hopper_cost)
WALKER_TASK = _register("walker2d", "Walker2d-v5, walk forward", make_walker, walker_cost)
HUMANOID_TASK = _register(
    "humanoid",
    "Humanoid-v5, walk forward",
    make_humanoid,
    humanoid_cost,
    dt=0.015,  # frame skip 5 of 0.003 s: 500 steps are 7.5 s
    # The repo's PPO defaults for 2M steps (63 min here, next to other runs). Its expert
    # stays up 84-209 of 500 steps and then falls: not a walker (RESULTS.md, "Humanoid").
    expert_ppo=PPOSettings(total_timesteps=2_000_000, oracle_timesteps=2_000_000),
    # Actions lie in [-0.4, 0.4]: the demos' and the learner's noise are scaled with them.
    demo_noise_std=0.1,
)
