"""Two-link reacher with two fixed targets.

Basic task: reach either target (A or B). Target task: reach the midpoint between them.
The targets sit at radius 0.17 and +-50 degrees, so each is 0.13 from the midpoint: the basic
expert, parked on A or B, pays 0.26 per step on the target task against the oracle's 0.13,
far outside seed noise.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.envs.mujoco import MujocoEnv

from trainer.tasks.base import PPOSettings, Task, register

XML = Path(__file__).parent / "assets" / "reacher_two_targets.xml"
HORIZON = 50
_ANGLE = np.deg2rad(50.0)
TARGET_A = np.array([0.17 * np.cos(_ANGLE), 0.17 * np.sin(_ANGLE)])
TARGET_B = np.array([0.17 * np.cos(_ANGLE), -0.17 * np.sin(_ANGLE)])
MIDPOINT = (TARGET_A + TARGET_B) / 2.0
CONTROL_WEIGHT = 0.1


class ReacherTwoTargetsEnv(MujocoEnv):
    """``obs = (cos q, sin q, qdot, fingertip xy)`` (8,); action: two torques in [-1, 1]."""

    metadata = {"render_modes": ["rgb_array", "depth_array", "rgbd_tuple"], "render_fps": 50}  # noqa: RUF012

    def __init__(self, **kwargs) -> None:
        obs_space = gym.spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float64)
        super().__init__(
            str(XML),
            2,
            observation_space=obs_space,
            default_camera_config={"trackbodyid": 0, "distance": 0.9, "elevation": -90.0},
            **kwargs,
        )

    def step(self, action):
        self.do_simulation(action, self.frame_skip)
        return self._get_obs(), 0.0, False, False, {}

    def reset_model(self):
        qpos = self.init_qpos + self.np_random.uniform(-0.1, 0.1, size=self.model.nq)
        qvel = self.init_qvel + self.np_random.uniform(-0.005, 0.005, size=self.model.nv)
        self.set_state(qpos, qvel)
        return self._get_obs()

    def _get_obs(self) -> np.ndarray:
        theta = self.data.qpos[:2]
        tip = self.get_body_com("fingertip")[:2]
        return np.concatenate([np.cos(theta), np.sin(theta), self.data.qvel[:2], tip])


def make_env() -> gym.Env:
    return gym.wrappers.TimeLimit(ReacherTwoTargetsEnv(), max_episode_steps=HORIZON)


def _distance(obs: np.ndarray, point: np.ndarray) -> np.ndarray:
    return np.linalg.norm(obs[:, 6:8] - point, axis=1)


def _control(actions: np.ndarray) -> np.ndarray:
    return CONTROL_WEIGHT * np.square(actions).sum(axis=1)


def basic_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b = min(|tip - A|, |tip - B|) + 0.1 |a|^2``."""
    return np.minimum(_distance(obs, TARGET_A), _distance(obs, TARGET_B)) + _control(actions)


def target_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_tar = c_b + 2 |tip - (A + B) / 2|``: the basic task plus the way to the midpoint.

    The emulator judges by ``c_h = c_tar - c_b``, i.e. by the distance to the midpoint alone.
    With a plain ``c_tar = |tip - mid|`` that difference would be ``|tip - mid| - min(d_A,
    d_B)``, which rates an arm flailing far from everything above one parked on A or B, and
    selection drifts to flailing. The weight 2 keeps the midpoint optimal (0.13 per step
    there against 0.26 on A or B).
    """
    return basic_cost(obs, actions) + 2.0 * _distance(obs, MIDPOINT)


def _mode_a(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return _distance(obs, TARGET_A) + _control(actions)


def _mode_b(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return _distance(obs, TARGET_B) + _control(actions)


def _nearer_target(obs: np.ndarray) -> int:
    tip = obs[6:8]
    return int(np.linalg.norm(tip - TARGET_B) < np.linalg.norm(tip - TARGET_A))  # 0: A, 1: B


def make_renderer(settings):
    """Clip renderer: top-down view of the whole arena."""
    import dataclasses

    from trainer.gl import configure_gl

    configure_gl()  # before mujoco is first imported
    import mujoco

    from trainer.render import MujocoRenderer
    from trainer.render.presets import REACHER_CAMERA

    model = mujoco.MjModel.from_xml_path(str(XML))
    return MujocoRenderer(model, dataclasses.replace(settings, camera=REACHER_CAMERA))


TASK = register(
    Task(
        name="reacher-two-targets",
        description="Two-link arm, targets A and B. Basic: reach either. Target: the midpoint.",
        make_env=make_env,
        horizon=HORIZON,
        dt=0.02,
        basic_cost=basic_cost,
        target_cost=target_cost,
        mode_costs=(_mode_a, _mode_b),
        demo_mode=_nearer_target,
        # Measured (benchmarks/RESULTS.md, 3 seeds each): here the per-episode BC on 25 noisy
        # trajectories made every batch worse; without it, and with a value-function warm-up,
        # the policy moves towards the midpoint, if not stably (score -0.13 +- 0.60 at
        # episode 10). A slower policy (PPO learning rate 1e-4) imitating the pooled selected
        # sets of the last 3 episodes keeps climbing instead (0.43 +- 0.16 at episode 10).
        # A discount of 0.95 (an effective horizon of 20 of the 50 steps, about the oracle's
        # approach) lifts that to 0.56 +- 0.09 on 6 seeds, against 0.18 +- 0.23 with 0.99
        # measured beside it; presumably because the verdicts rank mostly the approach, and
        # a shorter discount weights it against the long parked tail. The rejected
        # candidates as D's negatives beside the policy's samples (the verdicts' own
        # contrast) lift it to 0.67 +- 0.11 on the same 6 seeds, 0.62 against 0.16 at
        # episode 8. Judging the previous episode's accepted trajectories again beside the 50
        # new candidates (`policy.rejudged_selected=50`, so up to 100 verdicts per episode)
        # with one episode's selected set and the log std narrowed by 0.1 per episode lifts
        # episodes 6-9 (0.79 +- 0.11 at episode 8 on 6 seeds, against 0.62 +- 0.13) but not
        # the end (0.71 +- 0.13 against 0.67 +- 0.11; on seeds 3-5, not used to choose it,
        # 0.61 against 0.68), for twice the verdicts, so it stays off. By episode 10 the half
        # of a batch the verdicts keep is worse than the deterministic policy on every seed;
        # candidates that explore only their first 25 steps from episode 7 narrow that gap
        # on five of six seeds and end at 0.74 +- 0.10 (6 seeds), within the spread, so that
        # stays off too.
        learner_overrides=(
            "policy.bc_epochs_per_episode=0",
            "policy.value_warmup_rounds=5",
            "policy.learning_rate=0.0001",
            "irl.selected_episodes=3",
            "policy.gamma=0.95",
            "irl.rejected_negatives=true",
        ),
        renderer="trainer.tasks.reacher:make_renderer",
        emulator_temperature=2.0,
        expert_ppo=PPOSettings(total_timesteps=300_000, oracle_timesteps=600_000),
    )
)
