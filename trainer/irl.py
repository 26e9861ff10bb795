"""Enhanced adversarial MaxEnt IRL at the state-action level (Jing et al. 2019, Sec. 4).

A cost network ``c_theta(s, a)`` and the current policy ``pi`` define the discriminator

    D(s, a) = exp(-c_theta(s, a)) / (exp(-c_theta(s, a)) + pi(a | s)),

so its logit is ``log D - log(1 - D) = -c_theta(s, a) - log pi(a | s)`` and the paper's cost
estimator ``c~ = log(1 - D) - log D - log pi`` equals ``c_theta`` (up to ``log Z``).
``D`` is trained by binary cross-entropy: pairs of the selected set ``B_{i-1}`` are labelled 1,
pairs sampled from ``pi`` are labelled 0. The policy's reward is the logit itself.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

LogProbFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""``log pi(a | s)`` of the current policy for batches ``obs (n, d)``, ``actions (n, k)``."""


@dataclass(frozen=True)
class IRLSettings:
    """Discriminator (cost network) settings."""

    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the cost network."""
    state_only: bool = False
    """Cost of the state alone, c_theta(s); D still compares state-action pairs through
    pi(a | s). Keeps a learned cost from rewarding large actions for their own sake."""
    cost_obs: tuple[int, ...] = ()
    """Observation coordinates the cost net sees (empty: all of them), with the action
    unless ``state_only``: a cost of chosen features, as classic MaxEnt IRL learns a cost of
    features. D still compares whole state-action pairs through pi(a | s). A task that knows
    which quantities its costs are about can name them, so the cost cannot tell the selected
    set apart by anything else. Measured on the reacher with its fingertip alone (``6,7``,
    benchmarks/RESULTS.md, seed 0, stopped after episode 7): -0.87 after episode 1 (the
    default's seed 0 -0.04) and -3.16 at episode 7, its basic cost rising from 5.9 to
    17.1 (a random policy's is 10.3): the arm flails. Off (empty) by default."""
    learning_rate: float = 1e-3
    """Adam learning rate of the cost network."""
    updates_per_round: int = 16
    """Discriminator minibatch updates per PPO rollout."""
    updates_first_round: int = 300
    """Updates in an episode's first round: the selected set has just changed."""
    batch_size: int = 256
    """Minibatch size, per class (selected set and policy samples)."""
    replay_rounds: int = 4
    """Policy samples of this many recent rollouts are kept for the discriminator."""
    grad_penalty: float = 0.1
    """Weight of the gradient penalty on the cost w.r.t. its inputs at selected pairs."""
    weight_decay: float = 1e-4
    """L2 weight decay (AdamW) of the cost network."""
    entropy_weight: float = 1.0
    """Weight of ``-log pi`` in the policy's reward (1 is the paper's ``log D - log(1-D)``)."""
    action_cost: float = 0.0
    """``lambda`` of a ``-lambda |a|^2`` term in the policy's reward (0: none). The verdicts
    judge ``C_h = C_tar - C_b``, blind to whatever both costs share, such as the effort a
    reacher's control cost charges; where the faster arm is the accepted one, the learned
    cost comes to favour large torques and nothing in the loop holds them down."""
    action_bound_cost: float = 0.0
    """``lambda`` of a ``-lambda |a - clip(a)|^2`` term in the policy's reward (0: none): the
    part of a sampled action beyond the action box, which the environment clips away and the
    cost net (fed the clipped action) never sees. Without it nothing pulls a mean that has
    left the box back, and it can wander further out; inside the box it charges nothing."""
    basic_cost_weight: float = 0.0
    """``w`` of a ``-w c_1(s, a)`` term in the policy's reward from episode 2 on (0: none),
    where ``c_1`` is the cost net as it was at the end of episode 1, learned from ``B_0``
    alone and frozen (read back from episode 1's checkpoint, so a resumed run has it too).
    Not part of the paper's Algorithm 1. The verdicts judge ``C_h = C_tar - C_b``, blind to
    what the two costs share (the control cost, staying upright, moving at all); the later
    episodes' cost nets learn only what the verdicts tell apart, and where the basic task's
    structure is part of the target (HalfCheetah's and the ant's ``c_tar = c_b + ...``),
    ``c_1`` keeps rewarding it. Measured at weight 1 (benchmarks/RESULTS.md, "Episode 1's
    cost as an anchor"): HalfCheetah 0.80 +- 0.05 at episode 10 against 0.74 +- 0.05 (6
    seeds), and 0.91 +- 0.02 with demos and learner at noise 0.1 and the ``paper`` budget
    (3 seeds; 0.87 +- 0.04 on 6); the ant lower, 0.30 +- 0.13 against 0.55 +- 0.07 (3 and 6
    seeds). Off by default; HalfCheetah's task turns it on (``learner_overrides``)."""
    selected_episodes: int = 1
    """Episodes whose selected sets the discriminator trains on: 1 is ``B_{i-1}`` alone
    (Algorithm 1); ``n`` pools ``B_{i-n} .. B_{i-1}`` (never ``B_0`` after episode 1), a
    larger and steadier target than one batch's accepted half."""
    rejected_negatives: bool = False
    """Add the rejected candidates of the pooled episodes to D's policy class, beside the
    fresh policy samples: the verdicts' contrast (accepted against rejected) instead of
    accepted against everything the policy does, of which about half looks like the
    accepted. Off by default: Algorithm 1 contrasts ``B_{i-1}`` with ``pi`` alone."""
    rejected_episodes: int = 0
    """With ``rejected_negatives``, the episodes whose rejected candidates D keeps: 0 is the
    episodes the selected set pools (``selected_episodes``), ``n`` the last ``n``."""
    ranking_weight: float = 0.0
    """Weight of a trajectory-level ranking term in D's loss (0: none). Not part of the
    paper's Algorithm 1. For pairs of one batch's candidates, one accepted (``a``) and one
    rejected (``r``), ``-log sigmoid(C_theta(r) - C_theta(a))`` with ``C_theta(tau) = sum_t
    c_theta(s_t, a_t)`` (Bradley-Terry, as in T-REX): the learned cost ranks whole
    trajectories as the verdicts did. D's BCE alone learns how like the selected set a pair
    is, so PPO on it climbs no further than the accepted half; a cost that ranks can point
    past it. The pairs come from the episodes the selected set pools. Measured
    (benchmarks/RESULTS.md, "Reacher: a ranking term on the verdicts' pairs" and the
    HalfCheetah section after it): the reacher ends far below its default (-0.05 +- 0.44 at
    weight 1 against 0.66 +- 0.15, 3 seeds): the distance it judges stalls after episode 5
    and the arm's effort, which the verdicts never judge, grows; HalfCheetah ends level
    (0.86 +- 0.05 against 0.87 +- 0.04, 6 seeds); the ant ends lower (0.48 +- 0.12 against
    0.68 +- 0.08, 3 seeds)."""
    ranking_pairs: int = 16
    """(accepted, rejected) pairs per discriminator update for ``ranking_weight``."""
    input_clip: float = 0.0
    """Clip the cost net's standardized inputs to +- this (0: no clip). Inputs are scaled by
    ``B_0``'s std; where the demos hardly vary (Humanoid's contact forces on limbs that rarely
    touch the ground in them), a policy sample lands thousands of stds away and D tells it
    apart by that one coordinate."""
    discriminator: str = "airl"
    """``airl``: the paper's ``D = exp(-c) / (exp(-c) + pi)``, reward ``log D - log(1 - D)``.
    ``gail``: a plain classifier ``D = sigmoid(-c)`` and reward ``-log(1 - D)`` (GAIL), for
    comparisons on the same code path; its ``c`` is then no cost estimate."""

    def __post_init__(self) -> None:
        if self.discriminator not in ("airl", "gail"):
            raise ValueError(f"discriminator must be 'airl' or 'gail', got {self.discriminator!r}")
        if self.selected_episodes < 1:
            raise ValueError(f"selected_episodes must be >= 1, got {self.selected_episodes}")
        if self.action_cost < 0:
            raise ValueError(f"action_cost must be >= 0, got {self.action_cost}")
        if self.basic_cost_weight < 0:
            raise ValueError(f"basic_cost_weight must be >= 0, got {self.basic_cost_weight}")
        if self.action_bound_cost < 0:
            raise ValueError(f"action_bound_cost must be >= 0, got {self.action_bound_cost}")
        if self.rejected_episodes < 0:
            raise ValueError(f"rejected_episodes must be >= 0, got {self.rejected_episodes}")
        if self.ranking_weight < 0:
            raise ValueError(f"ranking_weight must be >= 0, got {self.ranking_weight}")
        if self.ranking_pairs < 1:
            raise ValueError(f"ranking_pairs must be >= 1, got {self.ranking_pairs}")
        if any(i < 0 for i in self.cost_obs) or len(set(self.cost_obs)) != len(self.cost_obs):
            raise ValueError(
                f"cost_obs must be distinct observation indices >= 0, got {self.cost_obs}"
            )


class CostNet(nn.Module):
    """``c_theta(s, a)``: an MLP on inputs standardized with fixed statistics of ``B_0``."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        *,
        mean: np.ndarray,
        std: np.ndarray,
        state_only: bool = False,
        input_clip: float = 0.0,
        cost_obs: tuple[int, ...] = (),
    ) -> None:
        super().__init__()
        if any(i >= obs_dim for i in cost_obs):
            raise ValueError(
                f"irl.cost_obs {cost_obs} names coordinates past the observation's {obs_dim}"
            )
        self.input_clip = input_clip
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(std, 1e-3), dtype=torch.float32))
        seen = list(cost_obs) if cost_obs else list(range(obs_dim))
        if not state_only:
            seen += range(obs_dim, obs_dim + act_dim)
        self.inputs: torch.Tensor
        self.register_buffer("inputs", torch.as_tensor(seen, dtype=torch.long), persistent=False)
        layers: list[nn.Module] = []
        width = len(seen)
        for h in hidden:
            layers += [nn.Linear(width, h), nn.Tanh()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        x = (torch.cat([obs, actions], dim=-1) - self.mean) / self.std
        if self.input_clip > 0:
            x = x.clamp(-self.input_clip, self.input_clip)
        return self.mlp(x[..., self.inputs]).squeeze(-1)

    @classmethod
    def for_data(
        cls,
        obs: np.ndarray,
        actions: np.ndarray,
        hidden: tuple[int, ...],
        *,
        state_only: bool = False,
        input_clip: float = 0.0,
        cost_obs: tuple[int, ...] = (),
    ) -> CostNet:
        """A fresh net whose input standardization uses these pairs' statistics."""
        x = np.concatenate([obs, actions], axis=1)
        return cls(
            obs.shape[1],
            actions.shape[1],
            hidden,
            mean=x.mean(0),
            std=x.std(0),
            state_only=state_only,
            input_clip=input_clip,
            cost_obs=cost_obs,
        )

    def numpy_cost(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self(_t(obs), _t(actions)).numpy().astype(np.float64)


def discriminator_logit(cost: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
    """``log D - log(1 - D) = -c_theta(s, a) - log pi(a | s)``."""
    return -cost - log_pi


def logit_for(cost: torch.Tensor, log_pi: torch.Tensor, settings: IRLSettings) -> torch.Tensor:
    """The discriminator's logit under ``settings.discriminator``."""
    return -cost if settings.discriminator == "gail" else discriminator_logit(cost, log_pi)


GAIL_UNUSED_SETTINGS = ("entropy_weight",)
"""``IRLSettings`` fields that GAIL's D (``logit_for``) and reward (``policy_reward``) never
read: runs that differ only in these are the same GAIL run."""


def policy_reward(cost: torch.Tensor, log_pi: torch.Tensor, settings: IRLSettings) -> torch.Tensor:
    """The policy's reward: ``-c - w log pi`` (paper), or GAIL's ``-log(1 - D)``."""
    if settings.discriminator == "gail":
        return nn.functional.softplus(-cost)  # -log(1 - sigmoid(-c))
    return discriminator_logit(cost, settings.entropy_weight * log_pi)


def cost_estimate(d: torch.Tensor, log_pi: torch.Tensor) -> torch.Tensor:
    """The paper's estimator ``c~ = log(1 - D) - log D - log pi`` (equals ``c_theta``)."""
    return torch.log1p(-d) - torch.log(d) - log_pi


@dataclass(frozen=True)
class PairBatch:
    """State-action pairs: ``obs (n, obs_dim)``, ``actions (n, act_dim)``, float32."""

    obs: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        if self.obs.shape[0] != self.actions.shape[0]:
            raise ValueError("obs and actions must have the same number of rows")

    def __len__(self) -> int:
        return int(self.obs.shape[0])


@dataclass(frozen=True)
class JudgedBatch:
    """One episode's judged candidates, whole: ``obs (n, T, obs_dim)`` (the states the
    actions were taken in), ``actions (n, T, act_dim)`` and ``accepted (n,)``, bool."""

    obs: np.ndarray
    actions: np.ndarray
    accepted: np.ndarray

    def __post_init__(self) -> None:
        if not (
            self.obs.shape[:2] == self.actions.shape[:2] and len(self.accepted) == len(self.obs)
        ):
            raise ValueError("obs, actions and accepted must agree in candidates and steps")
        if self.accepted.dtype != bool:
            raise ValueError(f"accepted must be a bool array, got {self.accepted.dtype}")

    @property
    def ranks(self) -> bool:
        """Whether it holds a pair to rank: an accepted and a rejected candidate."""
        return bool(self.accepted.any() and (~self.accepted).any())


def ranking_loss(
    cost: CostNet, judged: Sequence[JudgedBatch], pairs: int, rng: np.random.Generator
) -> tuple[torch.Tensor, float]:
    """``mean -log sigmoid(C(r) - C(a))`` over ``pairs`` random (accepted ``a``, rejected
    ``r``) pairs, each within one batch, and the fraction of them the cost ranks right."""
    usable = [b for b in judged if b.ranks]
    if not usable:
        raise ValueError("no judged batch holds both an accepted and a rejected candidate")
    counts = np.bincount(rng.integers(len(usable), size=pairs), minlength=len(usable))
    margins = []
    for batch, n in zip(usable, counts, strict=True):
        if n == 0:
            continue
        a = rng.choice(np.flatnonzero(batch.accepted), size=n)
        r = rng.choice(np.flatnonzero(~batch.accepted), size=n)
        idx = np.concatenate([a, r])
        totals = cost(_t(batch.obs[idx]), _t(batch.actions[idx])).sum(dim=1)
        margins.append(totals[n:] - totals[:n])  # C(r) - C(a): positive when ranked right
    margin = torch.cat(margins)
    return nn.functional.softplus(-margin).mean(), float((margin > 0).float().mean())


@dataclass(frozen=True)
class DiscriminatorStats:
    """Mean over one round's discriminator updates."""

    loss: float
    accuracy_selected: float
    """Fraction of selected pairs with ``D > 1/2``."""
    accuracy_policy: float
    """Fraction of policy pairs with ``D < 1/2``."""
    grad_penalty: float
    ranking_accuracy: float = float("nan")
    """With ``ranking_weight``: fraction of the verdicts' pairs the cost ranked right."""

    @property
    def accuracy(self) -> float:
        return (self.accuracy_selected + self.accuracy_policy) / 2.0


def train_discriminator(
    cost: CostNet,
    optimizer: torch.optim.Optimizer,
    *,
    selected: PairBatch,
    policy: PairBatch,
    log_prob: LogProbFn,
    settings: IRLSettings,
    rng: np.random.Generator,
    updates: int | None = None,
    judged: Sequence[JudgedBatch] = (),
) -> DiscriminatorStats:
    """Update ``c_theta`` by BCE on selected (label 1) against policy (label 0) pairs, plus
    ``settings.ranking_weight`` times the verdicts' ranking loss on ``judged``."""
    bce = nn.BCEWithLogitsLoss()
    rank = settings.ranking_weight > 0 and any(b.ranks for b in judged)
    totals = np.zeros(5)
    updates = updates or settings.updates_per_round
    for _ in range(updates):
        ie = rng.integers(len(selected), size=settings.batch_size)
        ip = rng.integers(len(policy), size=settings.batch_size)
        obs_e, act_e = _t(selected.obs[ie]), _t(selected.actions[ie])
        obs_p, act_p = _t(policy.obs[ip]), _t(policy.actions[ip])
        with torch.no_grad():
            logp_e, logp_p = log_prob(obs_e, act_e), log_prob(obs_p, act_p)
        obs_e.requires_grad_(True)
        act_e.requires_grad_(True)
        cost_e = cost(obs_e, act_e)
        logit_e = logit_for(cost_e, logp_e, settings)
        logit_p = logit_for(cost(obs_p, act_p), logp_p, settings)
        loss = bce(logit_e, torch.ones_like(logit_e)) + bce(logit_p, torch.zeros_like(logit_p))
        # Gradient penalty at the selected pairs (zero-centred, as in R1) keeps the learned
        # cost smooth, so the policy's reward does not explode where D is over-confident.
        grads = torch.autograd.grad(cost_e.sum(), (obs_e, act_e), create_graph=True)
        penalty = sum(g.pow(2).sum(dim=1) for g in grads).mean()
        total = loss + settings.grad_penalty * penalty
        ranked = float("nan")
        if rank:
            ranking, ranked = ranking_loss(cost, judged, settings.ranking_pairs, rng)
            total = total + settings.ranking_weight * ranking
        optimizer.zero_grad()
        total.backward()
        optimizer.step()
        totals += [
            loss.item(),
            (logit_e > 0).float().mean().item(),
            (logit_p < 0).float().mean().item(),
            penalty.item(),
            ranked,
        ]
    mean = totals / updates
    return DiscriminatorStats(*(float(m) for m in mean))


def make_optimizer(cost: CostNet, settings: IRLSettings) -> torch.optim.Optimizer:
    return torch.optim.AdamW(
        cost.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(x, dtype=torch.float32)
