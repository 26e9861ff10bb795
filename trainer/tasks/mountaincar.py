"""Mountain car in a valley between two peaks.

Basic task: climb high, either peak. Target task: climb the right peak only.
The car is strong enough to drive straight up either slope: the task is which peak, not how.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from trainer.tasks.base import PPOSettings, Task, register

X_MAX = 1.2  # walls (and peaks) at +-X_MAX
V_MAX = 0.07
POWER = 0.0035
GRAVITY = 0.0025
HORIZON = 100


def height(x: np.ndarray | float) -> np.ndarray:
    """Landscape ``h(x) = (1 - cos(pi x / X_MAX)) / 2``: 0 in the valley, 1 on both peaks."""
    return (1.0 - np.cos(np.pi * np.asarray(x) / X_MAX)) / 2.0


def _slope(x: float) -> float:
    return float(np.pi / (2.0 * X_MAX) * np.sin(np.pi * x / X_MAX))


class TwoPeaksEnv(gym.Env):
    """1-D car; ``obs = (x / X_MAX, v / V_MAX)``, action: force in [-1, 1]; reward 0."""

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's convention)

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._x = 0.0
        self._v = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-0.1, 0.1))
        self._v = 0.0
        return self._obs(), {}

    def step(self, action):
        force = float(np.clip(np.asarray(action).reshape(-1)[0], -1.0, 1.0))
        self._v = float(np.clip(self._v + POWER * force - GRAVITY * _slope(self._x), -V_MAX, V_MAX))
        self._x += self._v
        if abs(self._x) >= X_MAX:  # inelastic wall at the peak
            self._x = float(np.sign(self._x) * X_MAX)
            self._v = 0.0
        return self._obs(), 0.0, False, False, {}

    def physical_state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([self._x]), np.array([self._v])

    def _obs(self) -> np.ndarray:
        return np.array([self._x / X_MAX, self._v / V_MAX], dtype=np.float32)


def make_env() -> gym.Env:
    return gym.wrappers.TimeLimit(TwoPeaksEnv(), max_episode_steps=HORIZON)


def basic_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_b = 1 - h(x)``: 0 on either peak, 1 in the valley."""
    return 1.0 - height(obs[:, 0] * X_MAX)


def target_cost(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``c_tar = c_b + (1 - x / X_MAX)``: 0 on the right peak, 2 in the valley and on the left.

    The emulator judges by ``c_h = c_tar - c_b = 1 - x / X_MAX``, the distance to the right
    peak, which ranks the left peak below the valley below the right peak.
    """
    return basic_cost(obs, actions) + 1.0 - obs[:, 0]


def _left_mode(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    # c_b plus a penalty on the right half: optimal for c_b, and always on the left peak.
    return basic_cost(obs, actions) + np.maximum(obs[:, 0], 0.0)


def _right_mode(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    return basic_cost(obs, actions) + np.maximum(-obs[:, 0], 0.0)


def _nearer_peak(obs: np.ndarray) -> int:
    return int(obs[0] >= 0.0)  # mode 0: left peak, mode 1: right peak


def make_renderer(settings):
    """Clip renderer: the car on the two-peak landscape."""
    from trainer.render import CurveRenderer

    return CurveRenderer(height, (-X_MAX, X_MAX), settings)


TASK = register(
    Task(
        name="mountaincar-two-peaks",
        description="Car between two peaks. Basic: climb either peak. Target: the right one.",
        make_env=make_env,
        horizon=HORIZON,
        dt=0.05,
        basic_cost=basic_cost,
        target_cost=target_cost,
        mode_costs=(_left_mode, _right_mode),
        demo_mode=_nearer_peak,
        renderer="trainer.tasks.mountaincar:make_renderer",
        emulator_temperature=50.0,
        expert_ppo=PPOSettings(
            total_timesteps=150_000, oracle_timesteps=400_000, log_std_init=0.0, n_steps=256
        ),
    )
)
