"""Algorithm 1 of Jing et al. (2019), one phase per function, each returning its stats.

Episode ``i``:
  1. ``train_policy``: N rounds of (sample from pi, update D on B_{i-1} vs samples, update pi).
  2. ``sample_candidates``: K trajectories of pi, noise included -> B~_i.
  3. a ``Labeler`` gives verdicts (people through the store, or the emulator).
  4. ``select``: B_i = accepted + beta * |rejected| rejected ones put back at random.
  5. stop when |rejected| / K < epsilon or i = M.
The orchestration with the store (states, checkpoints, resume) lives in ``trainer.worker``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.running_mean_std import RunningMeanStd

from trainer.emulator import max_rejections
from trainer.irl import CostNet, IRLSettings, JudgedBatch, PairBatch, make_optimizer
from trainer.policy import (
    BehaviourAnchor,
    LearnedReward,
    PolicySettings,
    fix_std,
    make_ppo,
    pretrain_bc,
)
from trainer.rollout import mirrored_pairs, noisy_for_first, rollout, sb3_actor
from trainer.tasks import Task
from trainer.types import Trajectory, Verdict


def pairs(trajectories: list[Trajectory]) -> PairBatch:
    """All ``(s_t, a_t)`` of a set of trajectories."""
    return PairBatch(
        np.concatenate([t.obs[:-1] for t in trajectories]).astype(np.float32),
        np.concatenate([t.actions for t in trajectories]).astype(np.float32),
    )


@dataclass
class Learner:
    """What carries over from one episode to the next: policy, cost net, their optimizers."""

    model: PPO
    cost: CostNet
    cost_optimizer: torch.optim.Optimizer
    reward_rms: RunningMeanStd

    @classmethod
    def fresh(
        cls,
        task: Task,
        demos: list[Trajectory],
        *,
        policy: PolicySettings,
        irl: IRLSettings,
        bc_epochs: int,
        seed: int,
        rng: np.random.Generator,
    ) -> Learner:
        """A new learner, the policy warm-started by behaviour cloning on ``B_0``."""
        model = make_ppo(task, policy, seed=seed)
        demo_pairs = pairs(demos)
        if bc_epochs:
            pretrain_bc(model, demo_pairs, epochs=bc_epochs, rng=rng)
        cost = CostNet.for_data(
            demo_pairs.obs,
            demo_pairs.actions,
            irl.hidden,
            state_only=irl.state_only,
            input_clip=irl.input_clip,
            cost_obs=irl.cost_obs,
        )
        return cls(model, cost, make_optimizer(cost, irl), RunningMeanStd(shape=()))

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.model.save(directory / "policy.zip")
        torch.save(
            {
                "cost": self.cost.state_dict(),
                "cost_optimizer": self.cost_optimizer.state_dict(),
                "reward_rms": [self.reward_rms.mean, self.reward_rms.var, self.reward_rms.count],
                "obs_dim": int(self.cost.mean.shape[0]),
            },
            directory / "irl.pt",
        )

    @classmethod
    def load(
        cls, directory: Path, task: Task, *, policy: PolicySettings, irl: IRLSettings, seed: int
    ) -> Learner:
        env = make_vec_env(task.make_env, n_envs=policy.n_envs, seed=seed)
        # The checkpoint carries its learning rates; the settings given here win.
        model = PPO.load(
            directory / "policy.zip", env=env, device="cpu", learning_rate=policy.learning_rate
        )
        fix_std(model, policy)
        state = torch.load(directory / "irl.pt", weights_only=False)
        cost = _cost_net(state, int(np.prod(env.action_space.shape)), irl)
        optimizer = make_optimizer(cost, irl)
        optimizer.load_state_dict(state["cost_optimizer"])
        for group in optimizer.param_groups:
            group["lr"] = irl.learning_rate
        rms = RunningMeanStd(shape=())
        rms.mean, rms.var, rms.count = state["reward_rms"]
        return cls(model, cost, optimizer, rms)


def _cost_net(state: dict, act_dim: int, irl: IRLSettings) -> CostNet:
    width = state["obs_dim"]
    cost = CostNet(
        width - act_dim,
        act_dim,
        irl.hidden,
        mean=np.zeros(width),
        std=np.ones(width),
        state_only=irl.state_only,
        input_clip=irl.input_clip,
        cost_obs=irl.cost_obs,
    )
    cost.load_state_dict(state["cost"])
    return cost


def load_cost(directory: Path, act_dim: int, irl: IRLSettings) -> CostNet:
    """The cost net of a checkpoint, frozen (``irl.basic_cost_weight`` reads episode 1's)."""
    cost = _cost_net(torch.load(directory / "irl.pt", weights_only=False), act_dim, irl)
    cost.requires_grad_(False)
    return cost.eval()


@dataclass(frozen=True)
class TrainStats:
    """Phase 1 of an episode."""

    steps: int
    rounds: int
    discriminator_loss: float
    discriminator_accuracy: float
    accuracy_selected: float
    accuracy_policy: float
    learned_reward_mean: float
    policy_std: float
    verdict_step: float = 0.0
    """Norm of the move of ``policy.verdict_step`` before the training (0: none)."""
    ranking_accuracy: float | None = None
    """With ``irl.ranking_weight``: the fraction of the verdicts' (accepted, rejected) pairs
    the cost ranked right over the last quarter of rounds."""


def judged_batch(trajectories: list[Trajectory], accepted: list[bool]) -> JudgedBatch:
    """One batch's judged candidates, stacked (they share the task's horizon)."""
    return JudgedBatch(
        np.stack([t.obs[:-1] for t in trajectories]).astype(np.float32),
        np.stack([t.actions for t in trajectories]).astype(np.float32),
        np.asarray(accepted, dtype=bool),
    )


def train_policy(
    learner: Learner,
    selected: list[Trajectory],
    *,
    steps: int,
    irl: IRLSettings,
    rng: np.random.Generator,
    bc_epochs: int = 0,
    bc_epochs_per_round: int = 0,
    value_warmup_rounds: int = 0,
    rejected: list[Trajectory] | None = None,
    basic_cost: CostNet | None = None,
    judged: list[JudgedBatch] | None = None,
    progress=None,
) -> TrainStats:
    """N rounds of adversarial IRL and PPO against the selected set ``B_{i-1}``.

    With ``bc_epochs``, the policy mean is first fitted to ``B_{i-1}`` by behaviour cloning;
    with ``bc_epochs_per_round``, again before every round but the first.
    ``rejected`` trajectories, if any, join the policy samples as D's negatives.
    ``basic_cost`` is episode 1's frozen cost net (see ``IRLSettings.basic_cost_weight``).
    ``judged`` batches feed the verdicts' ranking term (``IRLSettings.ranking_weight``).
    """
    selected_pairs = pairs(selected)
    if bc_epochs:
        pretrain_bc(learner.model, selected_pairs, epochs=bc_epochs, rng=rng)
    callback = LearnedReward(
        learner.cost,
        learner.cost_optimizer,
        selected=selected_pairs,
        settings=irl,
        reward_rms=learner.reward_rms,
        rng=rng,
        value_warmup_rounds=value_warmup_rounds,
        rejected=pairs(rejected) if rejected else None,
        basic_cost=basic_cost,
        judged=judged or (),
    )
    callbacks: list[BaseCallback] = [callback]
    if bc_epochs_per_round:
        callbacks.append(BehaviourAnchor(selected_pairs, epochs=bc_epochs_per_round, rng=rng))
    if progress is not None:
        callbacks.append(progress)
    learner.model.learn(total_timesteps=steps, callback=callbacks, reset_num_timesteps=False)
    last = callback.rounds[-max(1, len(callback.rounds) // 4) :]  # the last quarter of rounds
    ranked = [r.discriminator.ranking_accuracy for r in last]  # NaN where nothing was ranked
    return TrainStats(
        steps=steps,
        rounds=len(callback.rounds),
        discriminator_loss=float(np.mean([r.discriminator.loss for r in last])),
        discriminator_accuracy=float(np.mean([r.discriminator.accuracy for r in last])),
        accuracy_selected=float(np.mean([r.discriminator.accuracy_selected for r in last])),
        accuracy_policy=float(np.mean([r.discriminator.accuracy_policy for r in last])),
        learned_reward_mean=float(np.mean([r.reward_mean for r in last])),
        policy_std=last[-1].policy_std,
        ranking_accuracy=None if np.isnan(ranked).any() else float(np.mean(ranked)),
    )


def sample_candidates(
    task: Task,
    learner: Learner,
    k: int,
    rng: np.random.Generator,
    *,
    mirrored: bool = False,
    log_std: float | None = None,
    noiseless: int = 0,
    noisy_steps: int = 0,
) -> list[Trajectory]:
    """``B~_i``: K samples of the stochastic policy, with the learned cost per step (in
    mirrored pairs when ``mirrored``: see ``PolicySettings.mirrored_candidates``), with the
    policy's log std set to ``log_std`` while they are drawn, if given; ``noiseless`` of
    them, at random places, are rollouts of the deterministic policy instead. With
    ``noisy_steps``, the stochastic ones explore for their first ``noisy_steps`` steps only
    and follow the deterministic policy after (``PolicySettings.candidate_noise_steps``)."""
    if not 0 <= noiseless < k or (noiseless and mirrored):
        raise ValueError(f"noiseless candidates: {noiseless} of {k}, mirrored {mirrored}")
    policy = learner.model.policy
    seeds = None
    if mirrored:  # each pair shares its reset, as the actor shares its noise up to sign
        source, _ = mirrored_pairs(k)
        seeds = [int(s) for s in rng.integers(2**31, size=k - k // 2)[source]]
    own = policy.log_std.detach().clone()
    try:
        if log_std is not None:
            with torch.no_grad():
                policy.log_std.fill_(log_std)
        actor = sb3_actor(policy, deterministic=False, batch=k - noiseless, mirrored=mirrored)
        if noisy_steps:
            actor = noisy_for_first(actor, sb3_actor(policy, deterministic=True), noisy_steps)
        if noiseless:  # rollout calls each action function on its own rows, in order
            mean = sb3_actor(policy, deterministic=True)
            places = set(rng.choice(k, size=noiseless, replace=False).tolist())
            actor = [mean if i in places else actor for i in range(k)]
        trajs = rollout(task, actor, k, rng, seeds=seeds)
    finally:
        with torch.no_grad():
            policy.log_std.copy_(own)
    return [
        Trajectory(
            obs=t.obs,
            actions=t.actions,
            qpos=t.qpos,
            qvel=t.qvel,
            basic_costs=t.basic_costs,
            target_costs=t.target_costs,
            learned_costs=learner.cost.numpy_cost(t.obs[:-1], t.actions),
        )
        for t in trajs
    ]


def with_judged_beside(
    candidates: list[Trajectory],
    extra: list[Trajectory],
    learner: Learner,
    rng: np.random.Generator,
) -> tuple[list[Trajectory], list[int]]:
    """A batch that holds trajectories other than the K candidates for the same verdicts
    (the demonstrations of ``policy.judged_demos``, the previous episode's accepted ones of
    ``policy.rejudged_selected``): the candidates and ``extra`` (with the current learned
    cost per step, as candidates have it) in a random order, and the places in it that hold
    ``extra``."""
    pool = candidates + [
        dataclasses.replace(d, learned_costs=learner.cost.numpy_cost(d.obs[:-1], d.actions))
        for d in extra
    ]
    order = rng.permutation(len(pool))
    places = [i for i, j in enumerate(order) if j >= len(candidates)]
    return [pool[j] for j in order], places


@dataclass(frozen=True)
class Selection:
    """Indices into the candidate batch (step 4 of Algorithm 1)."""

    accepted: tuple[int, ...]
    rejected: tuple[int, ...]
    skipped: tuple[int, ...]
    put_back: tuple[int, ...]

    @property
    def members(self) -> tuple[int, ...]:
        """``B_i``: accepted plus put back, in index order."""
        return tuple(sorted(self.accepted + self.put_back))

    def rejection_rate(self, k: int) -> float:
        return len(self.rejected) / k


def select(verdicts: list[Verdict | None], *, beta: float, rng: np.random.Generator) -> Selection:
    """Accepted ones plus ``round(beta * |rejected|)`` rejected ones drawn at random."""
    accepted = tuple(i for i, v in enumerate(verdicts) if v is Verdict.ACCEPT)
    rejected = tuple(i for i, v in enumerate(verdicts) if v is Verdict.REJECT)
    skipped = tuple(i for i, v in enumerate(verdicts) if v is None)
    limit = max_rejections(len(verdicts))
    if len(rejected) > limit:
        raise ValueError(
            f"{len(rejected)} rejections in a batch of {len(verdicts)}; at most {limit}"
        )
    if not accepted and not rejected:
        raise ValueError("no verdicts: the selected set would be empty")
    n_back = round(beta * len(rejected))
    put_back = tuple(sorted(int(i) for i in rng.choice(rejected, size=n_back, replace=False)))
    return Selection(accepted, rejected, skipped, put_back)


@dataclass(frozen=True)
class EvalStats:
    """True costs of the policy (evaluation only; the learner never sees them)."""

    target_cost: float
    target_cost_std: float
    basic_cost: float
    target_cost_stochastic: float
    basic_cost_stochastic: float


def evaluate(task: Task, learner: Learner, n: int, rng: np.random.Generator) -> EvalStats:
    """Mean true costs of the deterministic and the stochastic policy over ``n`` rollouts."""
    det = rollout(task, sb3_actor(learner.model.policy, deterministic=True), n, rng)
    sto = rollout(task, sb3_actor(learner.model.policy, deterministic=False, batch=n), n, rng)
    tar = np.array([t.target_cost for t in det])
    return EvalStats(
        target_cost=float(tar.mean()),
        target_cost_std=float(tar.std()),
        basic_cost=float(np.mean([t.basic_cost for t in det])),
        target_cost_stochastic=float(np.mean([t.target_cost for t in sto])),
        basic_cost_stochastic=float(np.mean([t.basic_cost for t in sto])),
    )


def cost_correlation(candidates: list[Trajectory]) -> float:
    """Pearson correlation of the learned ``C_theta`` with the true ``C_tar`` over a batch."""
    learned = np.array([t.learned_costs.sum() for t in candidates])
    true = np.array([t.target_cost for t in candidates])
    if learned.std() < 1e-12 or true.std() < 1e-12:
        return 0.0
    return float(np.corrcoef(learned, true)[0, 1])
