"""PPO experts on known costs: the basic task's mode experts (demos) and the target oracle.

The shipped files per task live in ``trainer/tasks/shipped/<task>/``:
``expert_<mode>.zip`` (SB3 PPO), ``oracle.zip``, ``demos.npz`` (``B_0``) and
``experts.json`` (learning curves and the true costs of each policy, for the plots).
"""

from __future__ import annotations

import copy
import json
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from trainer.policy import PolicySettings, make_ppo, new_ppo
from trainer.rollout import ActFn, rollout, sb3_actor
from trainer.tasks import CostFn, CostReward, Task
from trainer.types import Trajectory

log = logging.getLogger(__name__)

SHIPPED = Path(__file__).parent / "tasks" / "shipped"


@dataclass(frozen=True)
class CurvePoint:
    """Mean true costs of the deterministic policy after ``steps`` environment steps."""

    steps: int
    cost: float


def shipped_dir(task: Task) -> Path:
    return SHIPPED / task.name


def train_ppo(
    task: Task,
    cost: CostFn,
    *,
    seed: int,
    total_timesteps: int | None = None,
    eval_every: int = 25_000,
    eval_episodes: int = 10,
    progress: bool = False,
    init: Callable[[PPO], object] | None = None,
    learner: PolicySettings | None = None,
) -> tuple[PPO, list[CurvePoint]]:
    """Train SB3 PPO on reward ``-cost`` and record its learning curve on that cost.

    ``init`` runs on the fresh model before training (e.g. behaviour cloning on ``B_0``, for
    the BC-pretrain-then-fine-tune baseline); the curve then starts with its cost at step 0,
    and that starting policy is returned if no later evaluation beats it. With ``learner``
    (Winnow's policy settings for the task), PPO is built as Winnow's learner is
    (``make_ppo``: its exploration, fixed or learned std, hyper-parameters, and the task's
    environment without the experts' early termination) instead of with the experts'
    settings; ``total_timesteps`` must then be given.
    """
    if learner is None:
        cfg = task.expert_ppo
        make_env = task.expert_env or task.make_env
        env = make_vec_env(lambda: CostReward(make_env(), cost), n_envs=cfg.n_envs, seed=seed)
        model = new_ppo(env, cfg, seed=seed, ent_coef=cfg.ent_coef)
    else:
        if total_timesteps is None:
            raise ValueError("train_ppo with learner settings needs total_timesteps")
        model = make_ppo(task, learner, seed=seed, cost=cost)
        env = model.get_env()
    curve: list[CurvePoint] = []
    rng = np.random.default_rng(seed + 10_000)
    best: list = [np.inf, None]
    if init is not None:
        init(model)
        curve.append(CurvePoint(0, _policy_cost(task, model, cost, eval_episodes, rng)))
        best[:] = [curve[0].cost, copy.deepcopy(model.policy.state_dict())]
    offset = len(curve)

    class _Curve(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps // eval_every > len(curve) - offset:
                mean = _policy_cost(task, model, cost, eval_episodes, rng)
                curve.append(CurvePoint(self.num_timesteps, mean))
                if mean < best[0]:  # keep the best evaluated policy (PPO can oscillate)
                    best[:] = [mean, copy.deepcopy(model.policy.state_dict())]
                log.info("%s: %d steps, cost %.3f", task.name, self.num_timesteps, mean)
            return True

    model.learn(
        total_timesteps=total_timesteps or task.expert_ppo.total_timesteps,
        callback=_Curve(),
        progress_bar=progress,
    )
    env.close()
    if best[1] is not None:
        model.policy.load_state_dict(best[1])
    return model, curve


def _policy_cost(
    task: Task, model: PPO, cost: CostFn, episodes: int, rng: np.random.Generator
) -> float:
    """Mean trajectory cost of the deterministic policy."""
    trajs = rollout(task, sb3_actor(model.policy, deterministic=True), episodes, rng)
    obs = np.concatenate([t.obs[:-1] for t in trajs])
    act = np.concatenate([t.actions for t in trajs])
    return float(cost(obs, act).sum() / episodes)


def record_demos(
    task: Task, experts: list[PPO], n: int, rng: np.random.Generator, *, noise_std: float
) -> list[Trajectory]:
    """``n`` demonstrations, the experts taking turns so every mode is in ``B_0``.

    Actions are the expert's mean plus Gaussian noise of ``noise_std``, the learner's own
    noise level: every later selected set consists of noisy policy samples, and a
    discriminator that includes ``pi(a | s)`` cannot compare noiseless demonstrations with
    noisy samples without learning the noise instead of the task.
    """
    if task.demo_mode is None:
        return rollout(task, basic_expert(task, experts, n, noise_std=noise_std, rng=rng), n, rng)
    # Modes follow the start state: record more than needed and keep as many of each mode.
    pool = rollout(
        task, basic_expert(task, experts, 3 * n, noise_std=noise_std, rng=rng), 3 * n, rng
    )
    by_mode: dict[int, list[Trajectory]] = {}
    for traj in pool:
        by_mode.setdefault(task.demo_mode(traj.obs[0]), []).append(traj)
    per_mode = n // len(experts)
    if len(by_mode) < len(experts) or min(len(v) for v in by_mode.values()) < per_mode:
        raise RuntimeError(f"{task.name}: could not record {per_mode} demonstrations per mode")
    chosen = [t for mode in sorted(by_mode) for t in by_mode[mode][:per_mode]]
    return [chosen[i] for i in rng.permutation(len(chosen))]


def basic_expert(
    task: Task, experts: list[PPO], n: int, *, noise_std: float, rng: np.random.Generator
) -> list[ActFn]:
    """One action function per trajectory: the mode experts, chosen by ``task.demo_mode``
    from the first observation (or taking turns), with optional action noise."""
    means = [sb3_actor(e.policy, deterministic=True) for e in experts]
    acts: list[ActFn] = []
    for i in range(n):
        chooser = _ModeByStart(task, means, default=i % len(means))
        acts.append(noisy(chooser, noise_std, rng) if noise_std > 0 else chooser)
    return acts


class _ModeByStart:
    """Picks a mode expert on its first call (from the first observation) and keeps it."""

    def __init__(self, task: Task, means: list[ActFn], *, default: int) -> None:
        self.task, self.means, self.mode = task, means, None
        self.default = default

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.mode is None:
            choose = self.task.demo_mode
            self.mode = self.default if choose is None else choose(obs[0])
        return self.means[self.mode](obs)


def noisy(act: ActFn, std: float, rng: np.random.Generator) -> ActFn:
    """``act`` plus Gaussian action noise of standard deviation ``std``."""

    def sample(obs: np.ndarray) -> np.ndarray:
        mean = act(obs)
        return mean + std * rng.standard_normal(mean.shape)

    return sample


def save_demos(path: Path, demos: list[Trajectory]) -> None:
    arrays = {}
    for name in ("obs", "actions", "qpos", "qvel", "basic_costs", "target_costs"):
        arrays[name] = np.stack([getattr(d, name) for d in demos])
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def load_demos(path: Path) -> list[Trajectory]:
    with np.load(path) as data:
        n = data["obs"].shape[0]
        return [
            Trajectory(
                obs=data["obs"][i],
                actions=data["actions"][i],
                qpos=data["qpos"][i],
                qvel=data["qvel"][i],
                basic_costs=data["basic_costs"][i],
                target_costs=data["target_costs"][i],
            )
            for i in range(n)
        ]


@dataclass(frozen=True)
class ExpertReport:
    """What ``winnow demos`` made, for the plots and the README (costs: means over rollouts)."""

    task: str
    seed: int
    n_demos: int
    noise_std: float
    mode_curves: list[list[CurvePoint]]
    oracle_curve: list[CurvePoint]
    demo_basic_cost: float
    demo_target_cost: float
    demo_modes: list[int]
    basic_target_cost: float
    """The basic expert (deterministic mode experts taking turns) on the target task."""
    basic_target_cost_std: float
    oracle_target_cost: float
    """The oracle (deterministic) on the target task."""
    oracle_target_cost_std: float
    oracle_target_cost_noisy: float
    """The oracle with the learner's action noise (the demos' target cost is the same for
    the basic expert)."""


def make_shipped(
    task: Task,
    *,
    seed: int,
    n_demos: int,
    out: Path | None = None,
    progress: bool = False,
    reuse_experts: bool = False,
    reuse_oracle: bool = False,
    eval_episodes: int = 100,
) -> ExpertReport:
    """Train the mode experts (or reuse them) and the oracle, record demos, write to ``out``.

    With ``reuse_oracle`` the shipped oracle is kept too (only the demos are recorded
    again). A task's ``oracle_mode`` expert is the oracle itself; with ``oracle_init_mode``
    the oracle starts from that mode's expert (trained here, or the reused one).
    """
    out = out or shipped_dir(task)
    out.mkdir(parents=True, exist_ok=True)
    old = json.loads((out / "experts.json").read_text()) if reuse_experts or reuse_oracle else None
    experts, curves = [], []
    for mode, cost in enumerate(task.mode_costs):
        if mode == task.oracle_mode:
            experts.append(None)  # the oracle, below
            curves.append(None)
        elif reuse_experts:
            experts.append(PPO.load(out / f"expert_{mode}.zip", device="cpu"))
            curves.append(old["mode_curves"][mode])
        else:
            steps = task.expert_ppo.mode_timesteps
            model, curve = train_ppo(
                task,
                cost,
                seed=seed + mode,
                total_timesteps=steps[mode] if steps else None,
                progress=progress,
            )
            model.save(out / f"expert_{mode}.zip")
            experts.append(model)
            curves.append(curve)
    if reuse_oracle:
        oracle = PPO.load(out / "oracle.zip", device="cpu")
        oracle_curve = [CurvePoint(**p) for p in old["oracle_curve"]]
    else:  # by default always trained: it depends on c_tar, which may have changed
        start = None if task.oracle_init_mode is None else experts[task.oracle_init_mode]
        oracle, oracle_curve = train_ppo(
            task,
            task.target_cost,
            seed=seed + 100,
            total_timesteps=task.expert_ppo.oracle_timesteps,
            eval_episodes=20,
            progress=progress,
            init=None if start is None else _copy_policy(start),
        )
        oracle.save(out / "oracle.zip")
    if task.oracle_mode is not None:
        oracle.save(out / f"expert_{task.oracle_mode}.zip")
        experts[task.oracle_mode], curves[task.oracle_mode] = oracle, oracle_curve
    noise = task.demo_noise_std
    rng = np.random.default_rng(seed)
    demos = record_demos(task, experts, n_demos, rng, noise_std=noise)
    save_demos(out / "demos.npz", demos)
    basic_acts = basic_expert(task, experts, eval_episodes, noise_std=0.0, rng=rng)
    basic = rollout(task, basic_acts, eval_episodes, rng)
    oracle_mean = sb3_actor(oracle.policy, deterministic=True)
    oracle_det = rollout(task, oracle_mean, eval_episodes, rng)
    oracle_noisy = rollout(task, noisy(oracle_mean, noise, rng), eval_episodes, rng)
    report = ExpertReport(
        task=task.name,
        seed=seed,
        n_demos=n_demos,
        noise_std=noise,
        mode_curves=curves,
        oracle_curve=oracle_curve,
        demo_basic_cost=float(np.mean([d.basic_cost for d in demos])),
        demo_target_cost=float(np.mean([d.target_cost for d in demos])),
        demo_modes=[_mode_of(task, d, len(experts), i) for i, d in enumerate(demos)],
        basic_target_cost=float(np.mean([t.target_cost for t in basic])),
        basic_target_cost_std=float(np.std([t.target_cost for t in basic])),
        oracle_target_cost=float(np.mean([t.target_cost for t in oracle_det])),
        oracle_target_cost_std=float(np.std([t.target_cost for t in oracle_det])),
        oracle_target_cost_noisy=float(np.mean([t.target_cost for t in oracle_noisy])),
    )
    (out / "experts.json").write_text(json.dumps(asdict(report), indent=1))
    return report


def oracle_start(task: Task) -> str:
    """Where the task's oracle starts its training on ``c_tar``, for labels."""
    mode = task.oracle_init_mode
    return "random init" if mode is None else f"the mode {mode} expert"


def _copy_policy(source: PPO) -> Callable[[PPO], None]:
    """``train_ppo`` init: start from ``source``'s policy and value weights."""

    def init(model: PPO) -> None:
        model.policy.load_state_dict(source.policy.state_dict())

    return init


def _mode_of(task: Task, demo: Trajectory, n_modes: int, i: int) -> int:
    return i % n_modes if task.demo_mode is None else task.demo_mode(demo.obs[0])


def load_experts(task: Task) -> list[PPO]:
    base = shipped_dir(task)
    return [PPO.load(base / f"expert_{m}.zip", device="cpu") for m in range(len(task.mode_costs))]


def load_oracle(task: Task) -> PPO:
    return PPO.load(shipped_dir(task) / "oracle.zip", device="cpu")
