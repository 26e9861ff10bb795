"""What a replay shows (:class:`ReplayItem`) and its clock (:class:`Playback`), no viser here."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from trainer.types import Trajectory

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
"""Playback speeds offered in the GUI."""


@dataclass(frozen=True, eq=False)
class ReplayItem:
    """One candidate as the replay needs it.

    Attributes:
        task: Task registry name (``"reacher-two-targets"``) or a gymnasium id with a MuJoCo
            model (``"HalfCheetah-v5"``).
        qpos: ``(T + 1, nq)`` generalized positions, the record.
        dt: Seconds between qpos rows (the task's ``dt``), for real-time playback.
        learned_costs: ``(T,)`` per-step learned cost ``c_theta(s_t, a_t)``, if computed.
        label: Shown next to the candidate, e.g. ``"candidate 12 (episode 3)"``.
    """

    task: str
    qpos: np.ndarray
    dt: float
    learned_costs: np.ndarray | None = None
    label: str = ""

    def __post_init__(self) -> None:
        qpos = np.asarray(self.qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[0] < 1 or qpos.shape[1] < 1:
            raise ValueError(f"qpos must be (T + 1, nq), got {qpos.shape}")
        object.__setattr__(self, "qpos", qpos)
        if not self.dt > 0:
            raise ValueError(f"dt must be positive, got {self.dt}")
        if self.learned_costs is not None:
            costs = np.asarray(self.learned_costs, dtype=np.float64)
            if costs.shape != (qpos.shape[0] - 1,):
                raise ValueError(f"learned_costs must be ({qpos.shape[0] - 1},), got {costs.shape}")
            object.__setattr__(self, "learned_costs", costs)

    @classmethod
    def from_trajectory(
        cls, task: str, trajectory: Trajectory, *, dt: float, label: str = ""
    ) -> ReplayItem:
        """The replay of a stored trajectory (its qpos and learned costs)."""
        return cls(
            task=task,
            qpos=trajectory.qpos,
            dt=dt,
            learned_costs=trajectory.learned_costs,
            label=label,
        )

    @property
    def rows(self) -> int:
        return int(self.qpos.shape[0])

    def cost_at(self, step: int) -> tuple[float, float] | None:
        """``(c_theta(s_step, a_step), sum of c_theta up to and including step)``.

        ``None`` without learned costs, or at the last row (the state after the final
        action, which has no cost).
        """
        costs = self.learned_costs
        if costs is None or not 0 <= step < costs.shape[0]:
            return None
        return float(costs[step]), float(costs[: step + 1].sum())


@dataclass
class Playback:
    """One client's clock over rows ``0 .. rows - 1``, ``dt`` seconds apart."""

    rows: int
    dt: float
    step: int = 0
    playing: bool = False
    speed: float = 1.0
    loop: bool = True
    _carry: float = field(default=0.0, repr=False)  # played seconds not yet a whole step

    def seek(self, step: int) -> bool:
        """Jump to ``step`` (clamped); returns whether the step changed."""
        new = min(max(int(step), 0), self.rows - 1)
        self._carry = 0.0
        changed, self.step = new != self.step, new
        return changed

    def advance(self, seconds: float) -> bool:
        """Let ``seconds`` of wall time pass; returns whether the step changed.

        At the end it wraps to row 0 when ``loop``, else it stops on the last row.
        """
        if not self.playing or self.rows < 2:
            return False
        self._carry += seconds * self.speed
        whole = int(np.floor(self._carry / self.dt + 1e-9))  # 1e-9: 0.25 - 0.2 + 0.05 is 0.1
        if whole == 0:
            return False
        self._carry -= whole * self.dt
        new = self.step + whole
        if new >= self.rows:
            if self.loop:
                new %= self.rows
            else:
                new, self.playing = self.rows - 1, False
        changed, self.step = new != self.step, new
        return changed


def parse_candidate_ids(text: str) -> tuple[int, ...]:
    """``"12, 15"``, ``"12,15"`` or ``"/candidates/12,15"`` -> ``(12, 15)``.

    Raises:
        ValueError: if the last path segment is not a comma-separated list of integers.
    """
    last = text.strip().rstrip("/").rsplit("/", 1)[-1]
    parts = [p.strip() for p in last.split(",") if p.strip()]
    if not parts:
        raise ValueError("no candidate id given")
    try:
        ids = tuple(int(p) for p in parts)
    except ValueError:
        raise ValueError(f"candidate ids must be integers, got {last!r}") from None
    if any(i < 0 for i in ids):
        raise ValueError("candidate ids must not be negative")
    return ids


def cost_markdown(items: Sequence[tuple[int, ReplayItem]], step: int) -> str:
    """A small markdown table: each candidate's learned cost at ``step`` and its running sum."""
    lines = [f"**step {step}**", "", "| candidate | c_θ(step) | Σ c_θ |", "|---|---|---|"]
    for candidate_id, item in items:
        name = item.label or f"#{candidate_id}"
        cost = item.cost_at(min(step, item.rows - 1))
        if item.learned_costs is None:
            lines.append(f"| {name} | n/a | n/a |")
        elif cost is None:
            total = float(item.learned_costs.sum())
            lines.append(f"| {name} | (end) | {total:.3f} |")
        else:
            lines.append(f"| {name} | {cost[0]:.3f} | {cost[1]:.3f} |")
    return "\n".join(lines)


def speed_value(label: str) -> float:
    """``"0.5x"`` -> ``0.5``."""
    return float(label.rstrip("x"))
