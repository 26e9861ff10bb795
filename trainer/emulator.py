"""The scripted expert that stands in for people (Jing et al. 2019, Sec. 5; B-Pref knobs).

Hidden cost ``C_h(tau) = C_tar(tau) - C_b(tau)``. A candidate is accepted with probability

    P(accept | tau) = exp(-(C_h(tau) - min_{tau' in batch} C_h(tau')) / T),

a seeded rejection sampler: the batch's best candidate is always accepted. ``T`` sets how
picky it is. The irrational-teacher knobs follow B-Pref (Lee et al. 2021): a myopic
discount weights late steps more, a skip rate abstains, a mistake rate flips the verdict.
At most half of a batch may be rejected: past that, the emulator keeps only the rejections
of the candidates with the highest hidden cost (the cap every labeler works under).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trainer.types import Trajectory, Verdict


@dataclass(frozen=True)
class EmulatorSettings:
    """How the scripted expert judges."""

    temperature: float
    """T in exp(-(C_h - min C_h) / T); small is picky."""
    mistake_rate: float = 0.0
    """Probability that a verdict is flipped (B-Pref 'mistake')."""
    skip_rate: float = 0.0
    """Probability of giving no verdict at all (B-Pref 'skip')."""
    myopic_discount: float = 1.0
    """Step t of T counts gamma^(T-1-t) in C_h: below 1, early steps are discounted."""

    def __post_init__(self) -> None:
        if not self.temperature > 0:
            raise ValueError("temperature must be > 0")
        for name in ("mistake_rate", "skip_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1]")
        if not 0.0 < self.myopic_discount <= 1.0:
            raise ValueError("myopic_discount must be in (0, 1]")


def hidden_cost(traj: Trajectory, myopic_discount: float = 1.0) -> float:
    """``C_h = sum_t w_t (c_tar - c_b)(s_t, a_t)`` with ``w_t = gamma^(T-1-t)``."""
    per_step = traj.target_costs - traj.basic_costs
    weights = myopic_discount ** np.arange(traj.length - 1, -1, -1, dtype=np.float64)
    return float((weights * per_step).sum())


def acceptance_probabilities(hidden: np.ndarray, temperature: float) -> np.ndarray:
    """``exp(-(C_h - min C_h) / T)`` for a batch of hidden costs."""
    return np.exp(-(hidden - hidden.min()) / temperature)


class Emulator:
    """Judges a batch of candidate trajectories; seeded by the injected generator."""

    def __init__(self, settings: EmulatorSettings, rng: np.random.Generator) -> None:
        self.settings = settings
        self.rng = rng

    def judge(self, batch: list[Trajectory]) -> list[Verdict | None]:
        """One verdict per candidate, ``None`` where the emulator skips."""
        s = self.settings
        hidden = np.array([hidden_cost(t, s.myopic_discount) for t in batch])
        accept = self.rng.random(len(batch)) < acceptance_probabilities(hidden, s.temperature)
        flip = self.rng.random(len(batch)) < s.mistake_rate
        accept ^= flip
        skip = self.rng.random(len(batch)) < s.skip_rate
        accept = _cap_rejections(accept, hidden, skip)
        return [
            None if sk else (Verdict.ACCEPT if a else Verdict.REJECT)
            for a, sk in zip(accept, skip, strict=True)
        ]


def max_rejections(batch_size: int) -> int:
    """At most half of a batch may be rejected (Algorithm 1)."""
    return batch_size // 2


def _cap_rejections(accept: np.ndarray, hidden: np.ndarray, skip: np.ndarray) -> np.ndarray:
    rejected = np.flatnonzero(~accept & ~skip)
    limit = max_rejections(len(accept))
    if len(rejected) <= limit:
        return accept
    keep = rejected[np.argsort(-hidden[rejected], kind="stable")[:limit]]
    capped = accept.copy()
    capped[rejected] = True
    capped[keep] = False
    return capped
