"""Domain data shared by the worker, the store, the server and the emulator.

Every enum here is defined once and imported everywhere else (STYLE.md 2).
"""

from __future__ import annotations

import enum
import os
from dataclasses import dataclass, field

import numpy as np


class Verdict(enum.StrEnum):
    """A judgement on one whole trajectory."""

    ACCEPT = "accept"
    REJECT = "reject"


class CandidateSource(enum.StrEnum):
    """Where a trajectory came from."""

    DEMO = "demo"  # a basic-task expert demonstration, member of B_0
    GENERATED = "generated"  # a sample of the policy, shown for a verdict


class SelectionReason(enum.StrEnum):
    """Why a trajectory is a member of the selected set B_i."""

    DEMO = "demo"  # B_0: every demonstration
    ACCEPTED = "accepted"
    PUT_BACK = "put_back"  # rejected, drawn at random and put back (beta)


class RunState(enum.StrEnum):
    CREATED = "created"
    RUNNING = "running"
    PAUSED = "paused"
    DONE = "done"
    FAILED = "failed"
    STOPPED = "stopped"


class EpisodeState(enum.StrEnum):
    """An episode moves training -> rendering -> awaiting_verdicts -> selected."""

    TRAINING = "training"
    RENDERING = "rendering"
    AWAITING_VERDICTS = "awaiting_verdicts"
    SELECTED = "selected"


class LabelerKind(enum.StrEnum):
    HUMAN = "human"
    EMULATOR = "emulator"


@dataclass(frozen=True)
class Trajectory:
    """One rollout of fixed length ``T``.

    Attributes:
        obs: ``(T + 1, obs_dim)`` observations, the last one after the final action.
        actions: ``(T, act_dim)`` actions as applied to the environment (clipped to its box).
        qpos: ``(T + 1, nq)`` generalized positions, the record that clips and replays use.
        qvel: ``(T + 1, nv)`` generalized velocities.
        basic_costs: ``(T,)`` true per-step basic cost ``c_b(s_t, a_t)`` (evaluation only).
        target_costs: ``(T,)`` true per-step target cost ``c_tar(s_t, a_t)`` (evaluation only).
        learned_costs: ``(T,)`` per-step learned cost ``c_theta(s_t, a_t)``, if computed.
    """

    obs: np.ndarray
    actions: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    basic_costs: np.ndarray
    target_costs: np.ndarray
    learned_costs: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        steps = self.actions.shape[0]
        if self.obs.ndim != 2 or self.actions.ndim != 2:
            raise ValueError("obs and actions must be 2-D arrays")
        if self.obs.shape[0] != steps + 1:
            raise ValueError(f"obs has {self.obs.shape[0]} rows, expected T + 1 = {steps + 1}")
        for name in ("qpos", "qvel"):
            value = getattr(self, name)
            if value.ndim != 2 or value.shape[0] != steps + 1:
                raise ValueError(f"{name} must be (T + 1, n), got {value.shape}")
        for name in ("basic_costs", "target_costs", "learned_costs"):
            value = getattr(self, name)
            if value is not None and value.shape != (steps,):
                raise ValueError(f"{name} must be ({steps},), got {value.shape}")

    @property
    def length(self) -> int:
        return int(self.actions.shape[0])

    @property
    def basic_cost(self) -> float:
        """``C_b(tau) = sum_t c_b(s_t, a_t)``."""
        return float(self.basic_costs.sum())

    @property
    def target_cost(self) -> float:
        """``C_tar(tau) = sum_t c_tar(s_t, a_t)``."""
        return float(self.target_costs.sum())

    def save(self, path: str) -> None:
        """Write the arrays to a compressed ``.npz`` file (atomically, via a temporary name)."""
        arrays = {
            "obs": self.obs,
            "actions": self.actions,
            "qpos": self.qpos,
            "qvel": self.qvel,
            "basic_costs": self.basic_costs,
            "target_costs": self.target_costs,
        }
        if self.learned_costs is not None:
            arrays["learned_costs"] = self.learned_costs
        tmp = f"{path}.tmp.npz"
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str) -> Trajectory:
        with np.load(path) as data:
            return cls(
                obs=data["obs"],
                actions=data["actions"],
                qpos=data["qpos"],
                qvel=data["qvel"],
                basic_costs=data["basic_costs"],
                target_costs=data["target_costs"],
                learned_costs=data.get("learned_costs", None),
            )
