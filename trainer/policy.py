"""SB3 PPO whose reward is the discriminator's logit ``-c_theta(s, a) - log pi(a | s)``.

The environments return reward 0. After each rollout, ``LearnedReward`` (an SB3 callback)
runs one discriminator round on the rollout's pairs against the selected set, relabels the
rollout with the updated cost, and recomputes returns and advantages before PPO's update, so
a round of Algorithm 1 (sample, update D, update pi) is exactly one PPO iteration.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.running_mean_std import RunningMeanStd

from trainer.irl import (
    CostNet,
    DiscriminatorStats,
    IRLSettings,
    JudgedBatch,
    PairBatch,
    policy_reward,
    train_discriminator,
)
from trainer.tasks import CostFn, CostReward, Task


@dataclass(frozen=True)
class PolicySettings:
    """PPO settings of the transferred policy."""

    n_envs: int = 8
    """Parallel environments per rollout."""
    n_steps: int = 256
    """Steps per environment per rollout (one round = n_envs * n_steps pairs).

    With gSDE, SB3 draws a fresh exploration matrix at each rollout's start and every
    ``sde_sample_freq`` (the horizon) steps after it, so where 256 is not a multiple of the
    horizon (the reacher's 50) most training trajectories switch matrices part-way, while
    each candidate keeps one. Whole trajectories (250 on the reacher) did worse there (0.12
    against 0.66 at episode 10, 3 seeds; benchmarks/RESULTS.md)."""
    batch_size: int = 256
    """PPO minibatch size."""
    n_epochs: int = 10
    """PPO epochs per rollout."""
    learning_rate: float = 3e-4
    """PPO learning rate."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    use_sde: bool = True
    """Generalized state-dependent exploration: noise drawn once per trajectory (gSDE), so
    candidates differ in where they go, not only in jitter; people judge that difference."""
    log_std_init: float = -2.5
    """Log std of the exploration weights (gSDE) or of the actions: its noise is what
    people see in the candidates (-2.5 gives about 0.4 on the reacher's torques)."""
    mirrored_candidates: bool = False
    """Sample the K candidates in mirrored pairs (gSDE only): candidate ``j + K // 2`` starts
    where candidate ``j`` starts and explores with the negated exploration matrix. Each is
    still a sample of pi; within a pair the difference is the noise alone, so a verdict on
    the pair says which way of the policy's noise the person prefers (antithetic sampling,
    as in evolution strategies). Measured on the reacher (benchmarks/RESULTS.md, 3 seeds):
    no better (0.14 +- 0.28 at episode 10 against 0.34 +- 0.13), and at the task's current
    settings level (0.66 +- 0.06 against 0.66 +- 0.15: the start states spread a batch's
    judged cost little), hence off."""
    noiseless_candidates: int = 0
    """How many of the K candidates are rollouts of the deterministic policy (the mean, no
    noise), at random places in the batch (0: none, as Algorithm 1 has it). They are what
    the transfer score measures; rejected, they are D's negatives too (with
    ``irl.rejected_negatives``), so a noiseless policy that drifts from what the verdicts
    select is charged for it directly. Winnow's addition; not with ``mirrored_candidates``
    or ``verdict_step``. Measured on the reacher (benchmarks/RESULTS.md): the verdicts
    accept every noiseless candidate in each episode read from 3 on, even a drifted one, as
    the mean beats its noisy neighbours, so none becomes a negative; 10 of 100 ends at 0.62
    against 0.64 without (6 seeds), hence off."""
    judged_demos: bool = False
    """Put the demonstrations ``B_0`` in episode 1's batch for the same verdicts: the batch
    is the K candidates and ``B_0`` in a random order (so episode 1 asks for K + |B_0|
    verdicts), and the demonstrations the verdicts accept join the training set of every
    later episode (with ``rejudged_demos`` only while later verdicts accept them again;
    put-back ones do not; rejected ones are D's negatives, with
    ``irl.rejected_negatives``, only while episode 1 is in the pooled window). Episode 1's
    batch statistics (its rejection rate, which the epsilon stop reads, the candidates'
    mean target cost, the cost's correlation with ``c_tar``) cover the demonstrations too.
    Winnow's addition, not the paper's Algorithm 1, where only samples of pi are judged:
    where the target task is one of the basic task's modes, the verdicts can pick that
    mode's demonstrations out. People see them as candidates, unmarked; the run records
    which places were demonstrations (``judged_demos.json`` in episode 1's folder). Not with
    ``verdict_step`` (it reads the batch's rows as gSDE samples) or ``mirrored_candidates``
    (the order breaks its pairs). Measured (benchmarks/RESULTS.md, "HalfCheetah and the ant:
    the demonstrations judged in episode 1"): on HalfCheetah the verdicts accept exactly
    the 10 backward demonstrations in every seed, and it ends at 0.92 +- 0.02 at episode 10
    against 0.87 +- 0.04 (6 seeds); on the ant they accept the 5 +y ones and 3-6 sideways
    ones, and it ends at 0.77 +- 0.06 against 0.69 +- 0.06 (6 seeds). Both tasks turn it on.
    On the mountain car (3 seeds) it reaches 0.99 at episode 6 instead of 4, so it stays off
    there; the reacher, whose demonstrations reach A or B and never the midpoint, keeps it
    off (not measured)."""
    rejudged_demos: bool = False
    """With ``judged_demos``: each later episode's batch holds again the demonstrations the
    previous episode's verdicts accepted, in a random order among its K candidates, so they
    stay in the training set (through ``B_{i-1}``) only while the verdicts still prefer them
    to the policy's samples; a rejected one leaves for good (with the default
    ``irl.selected_episodes=1``: a pooled older ``B_j`` still holds it, as it holds every
    member, and a put-back one stays for one episode). A demonstration accepted in several
    pooled episodes counts once for each. Episode ``i`` asks for K verdicts plus the
    demonstrations kept by episode ``i - 1``, and records their places in its own
    ``judged_demos.json``; every batch's statistics (the rejection rate the epsilon stop
    reads, the mean target cost, the cost's correlation) cover its demonstrations too.
    Where the first verdicts also accept demonstrations of
    other modes (the ant's sideways runners beside its +y ones), a batch of policy samples
    that already run the target's way outranks them. Winnow's addition. Measured
    (benchmarks/RESULTS.md, "The demonstrations judged again in every episode", 3 seeds):
    the verdicts drop the ant's sideways demonstrations at episode 2 and keep its 2-3
    fastest +y ones to the end, yet the ant ends at 0.75 against 0.76 (ahead over episodes
    5-8) and HalfCheetah at 0.91 against 0.92, hence off."""
    judged_demo_weight: int = 1
    """With ``judged_demos``: how many times each demonstration the verdicts accepted counts
    in the training set (D's positives and the behaviour cloning), beside the accepted
    candidates, which count once. The demonstrations come from an expert of the basic task;
    where the verdicts keep some (``rejudged_demos``) that outrun the policy's accepted
    half, they might pull it further than the half does. Winnow's addition. Measured on the
    ant at 8 with ``rejudged_demos`` (benchmarks/RESULTS.md, 3 seeds): 0.74 at episode 3
    against 0.54, then down to 0.52 at episode 10 against 0.76, hence 1."""
    rejudged_selected: int = 0
    """Put up to this many of the previous episode's accepted trajectories (drawn at random
    when it accepted more) in each later batch, for verdicts again beside the K new
    candidates (0: off). Those accepted again are members of this episode's selected set as
    any accepted candidate is, and those rejected are rejected candidates, so the selected
    set keeps a trajectory for as long as the verdicts rank it in the better half of what
    the policy now does (elitist selection, as a (mu + lambda) evolution strategy keeps its
    parents), instead of only the newest samples. Each batch then asks for up to K + this
    many verdicts. Winnow's addition, not the paper's Algorithm 1. People see them as
    candidates, unmarked; the run records their places (``rejudged.json`` in the episode's
    folder). Measured on the reacher (benchmarks/RESULTS.md, "Reacher: the last episode's
    accepted trajectories judged again", 6 seeds): alone (50 with K = 50, one episode's
    selected set) it ends at 0.65 +- 0.09 against the task's 0.67 +- 0.11; with the log std
    narrowed by 0.1 per episode too it lifts episodes 6-9 (0.79 +- 0.11 at episode 8
    against 0.62 +- 0.13) but not the end (0.71 +- 0.13; 0.61 against 0.68 on the seeds
    not used to choose it), for twice the verdicts, hence off."""
    candidate_noise_steps: int = 0
    """With a positive value, the K candidates explore for their first this many steps only
    and follow the deterministic policy for the rest of the horizon (0: the whole
    trajectory, as Algorithm 1's samples of pi; at or past the task's horizon, the same).
    gSDE's noise is drawn once per trajectory, a steady push that also moves where a
    reacher's arm parks, presumably costing more over the parked tail than a better
    approach gains; explored only early, the candidates differ mostly in how they approach
    and park near where the policy parks. PPO keeps exploring over the whole horizon. Not
    with ``verdict_step``. Winnow's addition. Measured on the reacher (benchmarks/RESULTS.md,
    "Reacher: candidates that explore only early"): from episode 1 it transfers far less
    (-0.08 with 15 steps, 0.34 with 25, against 0.66, 3 seeds); 25 steps from episode 7
    end at 0.74 +- 0.10 against 0.67 +- 0.11 (6 seeds), within the spread, hence off."""
    candidate_noise_steps_from: int = 1
    """First episode whose candidates explore for ``candidate_noise_steps`` steps only;
    those of the episodes before it explore over the whole horizon. A policy that still
    parks in the wrong place needs candidates that park elsewhere."""
    candidate_log_std: float | None = None
    """Log std of the exploration while the K candidates are drawn (None: the policy's own,
    as Algorithm 1 has it). PPO keeps exploring at its own std. At the policy's own noise the
    accepted half can be worse than the deterministic policy that made the batch (both the
    reacher and HalfCheetah: benchmarks/RESULTS.md, "Candidates at other noise levels"), so
    the verdicts can say only which way the noise should lean."""
    candidate_log_std_from: int = 1
    """First episode whose candidates are drawn at ``candidate_log_std``; those of the
    episodes before it at the policy's own noise. Wide first batches can tell the directions
    apart (narrow candidates of a policy that runs one way all run that way), narrower later
    ones the speeds within the direction the verdicts chose. Measured there (6 seeds,
    log std -2.5 from episode 2 at a learner noise of 0.3, benchmarks/RESULTS.md): every
    seed runs backward, the mean level with the policy's own noise (0.55 against 0.53 at
    episode 10). At the learner noise of 0.1 that HalfCheetah uses now, log std -3.0 from
    episode 2 lifts the default budget from 0.82 to 0.87 (6 seeds), so that task turns it
    on. The ant (learner noise 0.15) turns it on at log std -2.2 from episode 2: 0.69
    against 0.55 at episode 10 on 6 seeds, where -2.6 sank one seed of six from either
    start (2 or 4). Off by default."""
    log_std_decay: float = 0.0
    """Lowers the log std by this much in each episode after the first (with the std fixed):
    wide candidates early tell the directions apart, narrower ones later the finer
    differences between them (on the reacher: how fast the arm gets there)."""
    learning_rate_decay: float = 1.0
    """Multiplies PPO's learning rate by this in each episode after the first (1: constant):
    large steps while the selections still point far, smaller ones once the policy is near
    what they point at and a step too far is not undone."""
    learn_std: bool = False
    """Let PPO change the std. Off by default: actions are clipped to [-1, 1], so a learned
    std grows without bound under the -log pi bonus and the candidates turn to noise."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden widths of the policy and value networks."""
    bc_epochs_per_episode: int = 100
    """Behaviour-cloning epochs on B_{i-1} at the start of every episode after the first."""
    bc_epochs_per_round: int = 0
    """Behaviour-cloning epochs on the training set before each PPO round but an episode's
    first (0: off), so PPO's drift on the learned cost is pulled back to what the verdicts
    selected each round, as DAPG augments policy gradients with demonstrations. Not part of
    Algorithm 1. Measured on the reacher (1 epoch, 3 seeds, benchmarks/RESULTS.md): -1.64
    against 0.66 at episode 10, with the effort growing each episode (the verdicts never
    see it; presumably cloning a few dozen noisy trajectories copies their pushes into the
    mean), hence off."""
    value_warmup_rounds: int = 0
    """Rounds at the start of an episode in which PPO fits only the value function: the
    reward has just changed (new selected set, new cost), and advantages from the old value
    function would push the policy in arbitrary directions."""

    verdict_step: float = 0.0
    """Before each episode's training, move the policy's action layer by this multiple of
    the mean exploration matrix of the last batch's accepted candidates, less the mean over
    all its judged ones (gSDE only; 0: off). Not part of the paper's Algorithm 1, Winnow's
    addition: a gSDE candidate is the deterministic policy with its action layer's weights
    moved by the candidate's exploration matrix (its noise is ``latent(s) @ E`` on the mean
    ``W latent(s) + b``), so the accepted ones' mean move is the step the verdicts point in
    parameter space, as in evolution strategies. The IRL and PPO of the episode then start
    from there. Measured on the reacher (benchmarks/RESULTS.md, 3 seeds): it climbs sooner
    (0.42 against 0.19 at episode 5 with size 1.5) and ends lower (0.33 and 0.44 with sizes
    1.5 and 4 against 0.66 at episode 10): from 50 verdicts the move often lowers the judged
    ``C_h`` and raises the unjudged effort, and is as often wrong, hence off."""

    def __post_init__(self) -> None:
        if self.verdict_step < 0.0:
            raise ValueError(f"policy.verdict_step must not be negative, got {self.verdict_step}")
        if self.verdict_step and not self.use_sde:
            raise ValueError("policy.verdict_step needs policy.use_sde=true")
        if self.bc_epochs_per_round < 0:
            raise ValueError(
                f"policy.bc_epochs_per_round must not be negative, got {self.bc_epochs_per_round}"
            )
        if self.candidate_log_std_from < 1:
            raise ValueError(
                f"candidate_log_std_from is an episode (from 1), got {self.candidate_log_std_from}"
            )
        if self.candidate_noise_steps < 0:
            raise ValueError(
                "policy.candidate_noise_steps must not be negative (0: the whole trajectory), "
                f"got {self.candidate_noise_steps}"
            )
        if self.candidate_noise_steps and self.verdict_step:
            raise ValueError(
                "policy.candidate_noise_steps works without policy.verdict_step (its move "
                "reads each candidate's noise as acting over the whole trajectory)"
            )
        if self.candidate_noise_steps_from < 1:
            raise ValueError(
                "policy.candidate_noise_steps_from is an episode (from 1), "
                f"got {self.candidate_noise_steps_from}"
            )
        if self.noiseless_candidates < 0:
            raise ValueError(
                f"policy.noiseless_candidates must not be negative, got {self.noiseless_candidates}"
            )
        if self.noiseless_candidates and (self.mirrored_candidates or self.verdict_step):
            raise ValueError(
                "policy.noiseless_candidates works without policy.mirrored_candidates and "
                "policy.verdict_step"
            )
        if self.judged_demos and (self.verdict_step or self.mirrored_candidates):
            raise ValueError(
                "policy.judged_demos works without policy.verdict_step and "
                "policy.mirrored_candidates"
            )
        if self.rejudged_selected < 0:
            raise ValueError(
                f"policy.rejudged_selected must not be negative, got {self.rejudged_selected}"
            )
        if self.rejudged_selected and (
            self.verdict_step or self.mirrored_candidates or self.rejudged_demos
        ):
            raise ValueError(
                "policy.rejudged_selected works without policy.verdict_step, "
                "policy.mirrored_candidates and policy.rejudged_demos"
            )
        if self.judged_demo_weight < 1:
            raise ValueError(
                f"policy.judged_demo_weight must be at least 1, got {self.judged_demo_weight}"
            )
        if self.judged_demo_weight > 1 and not self.judged_demos:
            raise ValueError("policy.judged_demo_weight needs policy.judged_demos=true")
        if self.rejudged_demos and not self.judged_demos:
            raise ValueError("policy.rejudged_demos needs policy.judged_demos=true")
        if self.mirrored_candidates and not self.use_sde:
            raise ValueError("policy.mirrored_candidates needs policy.use_sde=true")
        if not 0.0 < self.learning_rate_decay <= 1.0:
            decay = self.learning_rate_decay
            raise ValueError(f"learning_rate_decay must be in (0, 1], got {decay}")


def candidate_noise_steps(settings: PolicySettings, episode: int) -> int:
    """For how many first steps episode ``episode``'s candidates explore (0: all of them)."""
    return settings.candidate_noise_steps if episode >= settings.candidate_noise_steps_from else 0


def candidate_log_std(settings: PolicySettings, episode: int) -> float | None:
    """Log std at which episode ``episode``'s candidates are drawn (None: the policy's own)."""
    return settings.candidate_log_std if episode >= settings.candidate_log_std_from else None


def make_ppo(task: Task, settings: PolicySettings, *, seed: int, cost: CostFn | None = None) -> PPO:
    """A PPO learner on the task's environment (reward 0: the callback supplies it; or, with
    ``cost``, reward ``-cost`` from the environment, for the baselines on a known cost)."""
    make_env = task.make_env if cost is None else (lambda: CostReward(task.make_env(), cost))
    env = make_vec_env(make_env, n_envs=settings.n_envs, seed=seed)
    model = new_ppo(
        env,
        settings,
        seed=seed,
        ent_coef=0.0,  # the entropy bonus is inside the reward (-log pi)
        use_sde=settings.use_sde,
        sde_sample_freq=task.horizon,  # a fresh exploration matrix per trajectory
    )
    fix_std(model, settings)
    return model


def new_ppo(env, settings, *, seed: int, ent_coef: float, **kwargs) -> PPO:
    """SB3 PPO on ``env`` with the hyper-parameters that ``PolicySettings`` (the learner) and
    ``PPOSettings`` (experts and oracles) share; ``kwargs`` go to ``PPO`` as they are."""
    return PPO(
        "MlpPolicy",
        env,
        n_steps=settings.n_steps,
        batch_size=settings.batch_size,
        n_epochs=settings.n_epochs,
        learning_rate=settings.learning_rate,
        gamma=settings.gamma,
        gae_lambda=settings.gae_lambda,
        ent_coef=ent_coef,
        policy_kwargs={"log_std_init": settings.log_std_init, "net_arch": list(settings.net_arch)},
        seed=seed,
        device="cpu",
        verbose=0,
        **kwargs,
    )


def fix_std(model: PPO, settings: PolicySettings) -> None:
    """Freeze the policy's log std unless ``settings.learn_std`` (also after loading)."""
    model.policy.log_std.requires_grad_(settings.learn_std)


def set_episode_std(model: PPO, settings: PolicySettings, episode: int) -> None:
    """Set the log std of episode ``episode`` (from 1) by ``settings.log_std_decay``."""
    if settings.log_std_decay and not settings.learn_std:
        value = settings.log_std_init - settings.log_std_decay * (episode - 1)
        with torch.no_grad():
            model.policy.log_std.fill_(value)


def exploration_matrices(model: PPO) -> np.ndarray | None:
    """The gSDE exploration matrices the policy drew last, ``(batch, latent, actions)``
    (None without gSDE): call it right after ``sample_candidates`` for the candidates' own,
    before PPO or anything else draws again."""
    matrices = getattr(model.policy.action_dist, "exploration_matrices", None)
    if not model.policy.use_sde or matrices is None:
        return None
    return matrices.detach().cpu().numpy().astype(np.float32)


def verdict_step(
    model: PPO,
    exploration: np.ndarray,
    accepted: Sequence[bool] | np.ndarray,
    judged: Sequence[bool] | np.ndarray,
    size: float,
) -> float:
    """Move the action layer by ``size`` times the accepted candidates' mean exploration
    matrix less the judged ones' (see ``PolicySettings.verdict_step``); returns the move's
    Frobenius norm (0 when the verdicts contrast nothing: none accepted, or none rejected)."""
    accepted = np.asarray(accepted, dtype=bool)
    judged = np.asarray(judged, dtype=bool)
    if len(exploration) != len(accepted) or len(accepted) != len(judged):
        raise ValueError("one exploration matrix and one verdict per candidate")
    if np.any(accepted & ~judged):
        raise ValueError("an accepted candidate must be judged")
    if not accepted.any() or accepted.sum() == judged.sum():
        return 0.0
    shift = size * (exploration[accepted].mean(axis=0) - exploration[judged].mean(axis=0))
    weight = model.policy.action_net.weight
    with torch.no_grad():
        weight += torch.as_tensor(shift.T, dtype=weight.dtype, device=weight.device)
    return float(np.linalg.norm(shift))


def set_episode_learning_rate(model: PPO, settings: PolicySettings, episode: int) -> None:
    """Set PPO's learning rate for episode ``episode`` (from 1) by ``learning_rate_decay``."""
    model.learning_rate = settings.learning_rate * settings.learning_rate_decay ** (episode - 1)
    model._setup_lr_schedule()  # what SB3 itself calls on a new learning_rate (PPO.load too)


def log_prob_fn(model: PPO):
    """``log pi(a | s)`` of the model's current policy, batched on tensors."""

    def log_prob(obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return model.policy.get_distribution(obs).log_prob(actions)

    return log_prob


@dataclass(frozen=True)
class RoundStats:
    """One round: a discriminator update on a fresh rollout, then the relabelled reward."""

    discriminator: DiscriminatorStats
    reward_mean: float
    """Mean of the raw learned reward ``-c - log pi`` on the rollout."""
    learned_cost_mean: float
    policy_std: float


class LearnedReward(BaseCallback):
    """Discriminator round plus relabelling at the end of every PPO rollout."""

    def __init__(
        self,
        cost: CostNet,
        optimizer: torch.optim.Optimizer,
        *,
        selected: PairBatch,
        settings: IRLSettings,
        reward_rms: RunningMeanStd,
        rng: np.random.Generator,
        value_warmup_rounds: int = 0,
        rejected: PairBatch | None = None,
        basic_cost: CostNet | None = None,
        judged: Sequence[JudgedBatch] = (),
    ) -> None:
        super().__init__()
        self.judged = judged
        self.value_warmup_rounds = value_warmup_rounds
        self.basic_cost = basic_cost
        self.rejected = rejected
        self.cost = cost
        self.optimizer = optimizer
        self.selected = selected
        self.settings = settings
        self.reward_rms = reward_rms
        self.rng = rng
        self.replay: deque[PairBatch] = deque(maxlen=settings.replay_rounds)
        self.rounds: list[RoundStats] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buf = self.model.rollout_buffer
        n_steps, n_envs = buf.rewards.shape
        obs = buf.observations.reshape(n_steps * n_envs, -1).astype(np.float32)
        low, high = self.model.action_space.low, self.model.action_space.high
        sampled = buf.actions.reshape(n_steps * n_envs, -1)
        actions = np.clip(sampled, low, high).astype(np.float32)
        self.replay.append(PairBatch(obs, actions))
        negatives = [*self.replay, *([self.rejected] if self.rejected is not None else [])]
        policy_pairs = PairBatch(
            np.concatenate([b.obs for b in negatives]),
            np.concatenate([b.actions for b in negatives]),
        )
        disc = train_discriminator(
            self.cost,
            self.optimizer,
            selected=self.selected,
            policy=policy_pairs,
            log_prob=log_prob_fn(self.model),
            settings=self.settings,
            rng=self.rng,
            updates=self.settings.updates_first_round if not self.rounds else None,
            judged=self.judged,
        )
        with torch.no_grad():
            cost = self.cost(torch.as_tensor(obs), torch.as_tensor(actions))
            log_pi = torch.as_tensor(buf.log_probs.reshape(-1))
            # Reward log D - log(1 - D) = -c_theta - log pi: the learned cost plus an
            # entropy bonus (the log pi of the action as sampled, before clipping); or, in
            # the GAIL comparison, -log(1 - D).
            reward = policy_reward(cost, log_pi, self.settings).numpy()
            if self.basic_cost is not None and self.settings.basic_cost_weight:
                basic = self.basic_cost(torch.as_tensor(obs), torch.as_tensor(actions))
                reward -= self.settings.basic_cost_weight * basic.numpy()
        reward -= self.settings.action_cost * np.square(actions).sum(axis=1)
        reward -= self.settings.action_bound_cost * np.square(sampled - actions).sum(axis=1)
        self.reward_rms.update(reward)
        normalized = (reward - self.reward_rms.mean) / np.sqrt(self.reward_rms.var + 1e-8)
        # buf.rewards holds only SB3's time-limit bootstrap (gamma * V) since env reward is 0.
        buf.rewards += normalized.reshape(n_steps, n_envs).astype(np.float32)
        buf.compute_returns_and_advantage(
            last_values=self.locals["values"], dones=self.locals["dones"]
        )
        std = float(torch.exp(self.model.policy.log_std).mean().item())
        self.rounds.append(RoundStats(disc, float(reward.mean()), float(cost.mean()), std))
        # PPO's update follows this callback: freeze the actor while the critic catches up.
        _set_actor_trainable(self.model, len(self.rounds) > self.value_warmup_rounds)

    def _on_training_end(self) -> None:
        _set_actor_trainable(self.model, True)


def _set_actor_trainable(model: PPO, trainable: bool) -> None:
    policy = model.policy
    for module in (policy.mlp_extractor.policy_net, policy.action_net):
        for param in module.parameters():
            param.requires_grad_(trainable)


def pretrain_bc(
    model: PPO, demos: PairBatch, *, epochs: int, rng: np.random.Generator, batch_size: int = 256
) -> float:
    """Behaviour cloning of the policy mean on ``B_0`` (log std untouched); returns final MSE."""
    return _clone(
        model, _mean_optimizer(model), demos, epochs=epochs, rng=rng, batch_size=batch_size
    )


class BehaviourAnchor(BaseCallback):
    """``policy.bc_epochs_per_round``: behaviour-cloning epochs of the policy mean on the
    training set before every rollout after the episode's first, so PPO's steps on the
    learned cost start each round from the mean the selected set points at."""

    def __init__(self, selected: PairBatch, *, epochs: int, rng: np.random.Generator) -> None:
        super().__init__()
        self.selected = selected
        self.epochs = epochs
        self.rng = rng
        self.optimizer: torch.optim.Optimizer | None = None
        self.rollouts = 0

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.rollouts += 1
        frozen = not next(self.model.policy.action_net.parameters()).requires_grad
        if self.rollouts == 1 or frozen:  # nothing to undo yet, or the value warm-up
            return
        if self.optimizer is None:
            self.optimizer = _mean_optimizer(self.model)
        _clone(self.model, self.optimizer, self.selected, epochs=self.epochs, rng=self.rng)


def _mean_optimizer(model: PPO) -> torch.optim.Optimizer:
    params = [p for name, p in model.policy.named_parameters() if name != "log_std"]
    return torch.optim.Adam(params, lr=1e-3)


def _clone(
    model: PPO,
    optimizer: torch.optim.Optimizer,
    demos: PairBatch,
    *,
    epochs: int,
    rng: np.random.Generator,
    batch_size: int = 256,
) -> float:
    """``epochs`` of mean-squared-error steps of the policy mean towards ``demos``' actions."""
    policy = model.policy
    obs, actions = torch.as_tensor(demos.obs), torch.as_tensor(demos.actions)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(len(demos)))
        for start in range(0, len(demos), batch_size):
            idx = order[start : start + batch_size]
            mean = policy.get_distribution(obs[idx]).distribution.mean
            loss = torch.nn.functional.mse_loss(mean, actions[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return float(loss.item())
