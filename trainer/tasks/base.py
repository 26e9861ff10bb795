"""What a task is, and the registry that names them.

A task is an environment factory plus two per-step costs: ``c_b`` (the basic task, whose
experts make the demonstrations) and ``c_tar`` (the target task). ``c_tar`` is ground truth:
only the emulator and the evaluation read it. The environments themselves return a reward of
zero, so the learner cannot see either cost by accident; ``CostReward`` turns a cost into a
reward for the PPO experts and the oracle, which are trained on a known cost on purpose.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

CostFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""Per-step cost ``c(s_t, a_t)``: ``obs (N, obs_dim)``, ``actions (N, act_dim)`` -> ``(N,)``."""


@dataclass(frozen=True)
class PPOSettings:
    """PPO hyper-parameters for the experts and the oracle of one task."""

    total_timesteps: int = 200_000
    oracle_timesteps: int = 400_000
    mode_timesteps: tuple[int, ...] | None = None
    """Steps per mode expert where they differ between modes (default: ``total_timesteps``)."""
    n_envs: int = 8
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    log_std_init: float = -0.5
    net_arch: tuple[int, ...] = (64, 64)


@dataclass(frozen=True)
class Task:
    """A basic task and a target task on one environment.

    Attributes:
        name: registry key, e.g. ``"reacher-two-targets"``.
        description: one line for ``winnow tasks`` and the page.
        make_env: builds a fresh environment with fixed horizon and reward 0.
        horizon: steps per episode (no early termination).
        dt: seconds per step, for clip timing.
        basic_cost: ``c_b``.
        target_cost: ``c_tar`` (ground truth; never given to the learner).
        mode_costs: one training cost per mode of the basic task (left peak, right peak, ...),
            each minimized by a policy that is also optimal for ``c_b``; the demonstrations
            mix the experts trained on them so that ``B_0`` really holds every mode.
        demo_mode: which mode's expert demonstrates from a first observation (the nearer
            peak, the nearer target). The basic expert is then a function of the state that
            a Gaussian policy can imitate, rather than a coin flip it collapses onto one side
            of; ``None`` lets the experts take turns.
        learner_overrides: ``section.field=value`` settings that new runs of this task
            start with (measured per task: see benchmarks/RESULTS.md), before the user's.
        oracle_mode: the mode whose cost is ``c_tar`` itself (hopper and walker2d: their one
            mode; the ant: its +y mode), if any. Its expert is then the oracle, trained once
            with the oracle's budget: a weaker expert of the same cost would cap what
            imitating its demos can score against the oracle.
        oracle_init_mode: the mode whose expert the oracle starts from, if any, before it
            trains on ``c_tar`` (halfcheetah: the backward runner; PPO on ``c_tar`` from
            scratch found a slower gait than that expert's). Another mode than
            ``oracle_mode``, whose expert is the oracle itself.
        renderer: ``"module:function"`` returning a clip renderer for this task's qpos.
        emulator_temperature: default ``T`` of the emulator, chosen from the spread of
            ``C_h`` under the basic expert (see ``winnow demos`` output).
        expert_ppo: PPO settings for the mode experts and the oracle.
        expert_env: the environment the PPO experts and the oracle train in, if not
            ``make_env`` (Hopper and Walker2d: with gymnasium's early termination on a fall,
            without which PPO settles for standing still); they are evaluated, and record
            demos, in ``make_env``.
        transfer: ``False`` for an environment kept for distribution learning only (its
            ``c_tar`` is ``c_b``): it has experts and demos, but no run can be made of it.
        demo_noise_std: std of the Gaussian action noise in the demonstrations, about the
            learner's own noise (set by ``learner_overrides``) on this task's action scale.
    """

    name: str
    description: str
    make_env: Callable[[], gym.Env]
    horizon: int
    dt: float
    basic_cost: CostFn
    target_cost: CostFn
    mode_costs: tuple[CostFn, ...]
    renderer: str
    emulator_temperature: float
    expert_ppo: PPOSettings = PPOSettings()
    demo_mode: Callable[[np.ndarray], int] | None = None
    learner_overrides: tuple[str, ...] = ()
    oracle_mode: int | None = None
    oracle_init_mode: int | None = None
    expert_env: Callable[[], gym.Env] | None = None
    transfer: bool = True
    demo_noise_std: float = 0.3

    def __post_init__(self) -> None:
        modes = len(self.mode_costs)
        for field in ("oracle_mode", "oracle_init_mode"):
            mode = getattr(self, field)
            if mode is not None and not 0 <= mode < modes:
                raise ValueError(f"task {self.name!r}: {field}={mode}, it has {modes} modes")
        if self.oracle_init_mode is not None and self.oracle_init_mode == self.oracle_mode:
            raise ValueError(
                f"task {self.name!r}: oracle_init_mode is oracle_mode, whose expert is the oracle"
            )
        steps = self.expert_ppo.mode_timesteps
        if steps is not None and len(steps) != modes:
            raise ValueError(
                f"task {self.name!r}: expert_ppo.mode_timesteps has {len(steps)} entries "
                f"for {modes} modes"
            )

    def hidden_cost(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The emulator's per-step ``c_h = c_tar - c_b``."""
        return self.target_cost(obs, actions) - self.basic_cost(obs, actions)


def gaussian_exploration(noise_std: float) -> tuple[str, ...]:
    """``learner_overrides`` for plain Gaussian exploration of std ``noise_std`` instead of
    gSDE: with the demos' own ``demo_noise_std``, D's ``pi(a | s)`` rates a demonstrated
    action by the same noise that made it.

    The policy's reward is then ``-c`` without the paper's ``-log pi`` term
    (``irl.entropy_weight=0``; D keeps its ``pi``). With a fixed std and a horizon that never
    ends early (every Winnow task's), ``-log pi(a | s) = |z|^2 / 2`` plus a constant, with
    ``z ~ N(0, I)`` the sampled noise, whatever the policy does: the term has the same mean
    under every policy and only adds variance to PPO's advantages (a std of ``sqrt(d / 2)``
    per step in ``d`` action dimensions). Under gSDE the std follows the state, and the term
    carries a signal. Measured, 3 seeds (benchmarks/RESULTS.md): HalfCheetah transfer 0.54
    against 0.45 at episode 10; imitation from scratch, Humanoid 0.33 against 0.03, Walker2d
    1.05 against 0.93, Hopper 1.11 against 1.24.
    """
    return (
        "policy.use_sde=false",
        f"policy.log_std_init={np.log(noise_std):.4f}",
        "irl.entropy_weight=0",
    )


class NoReward(gym.Wrapper):
    """Reward 0 and an empty info, for environments whose own reward or info carries a cost
    (gymnasium's locomotion tasks: the forward velocity) that the learner must not see."""

    def step(self, action):
        obs, _, terminated, truncated, _ = self.env.step(action)
        return obs, 0.0, terminated, truncated, {}


class CostReward(gym.Wrapper):
    """Reward ``-c(s_t, a_t)`` on the observation before the step (for experts and oracles)."""

    def __init__(self, env: gym.Env, cost: CostFn) -> None:
        super().__init__(env)
        self._cost = cost
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        clipped = np.clip(action, self.action_space.low, self.action_space.high)
        cost = self._cost(self._obs[None], np.asarray(clipped)[None])[0]
        obs, _, terminated, truncated, info = self.env.step(action)
        self._obs = obs
        return obs, -float(cost), terminated, truncated, info


def physical_state(env: gym.Env) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, qvel)`` of an environment, MuJoCo or not (copies)."""
    inner = env.unwrapped
    data = getattr(inner, "data", None)
    if data is not None:
        return data.qpos.copy(), data.qvel.copy()
    return inner.physical_state()


_REGISTRY: dict[str, Task] = {}


def register(task: Task) -> Task:
    """Add a task to the registry (a module calls this once at import)."""
    if task.name in _REGISTRY:
        raise ValueError(f"task {task.name!r} is already registered")
    _REGISTRY[task.name] = task
    return task


def get_task(name: str) -> Task:
    """Look a task up by name; the error lists the known names."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise KeyError(f"unknown task {name!r}; known tasks: {known}") from None


def all_tasks(*, transfer_only: bool = False) -> list[Task]:
    """Every registered task by name; ``transfer_only`` leaves out those kept for
    distribution learning only (``Task.transfer`` false)."""
    _load_builtin()
    tasks = [_REGISTRY[name] for name in sorted(_REGISTRY)]
    return [t for t in tasks if t.transfer or not transfer_only]


def require_transfer(task: Task) -> Task:
    """``task`` if runs can be made of it; otherwise a ValueError that names the ones that can."""
    if not task.transfer:
        known = ", ".join(t.name for t in all_tasks(transfer_only=True))
        raise ValueError(
            f"task {task.name!r} has no target task (it is for distribution learning only); "
            f"transfer tasks: {known}"
        )
    return task


def _load_builtin() -> None:
    # Imported lazily so that importing the registry costs nothing and makes no env.
    from trainer.tasks import ant, halfcheetah, locomotion, mountaincar, reacher  # noqa: F401
