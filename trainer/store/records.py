"""Plain frozen records returned by the repository, and the inputs it takes.

Records are detached copies of rows: callers never see ORM objects, so nothing they do can
lazy-load or write to the database behind their back (STYLE.md 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime
from pathlib import PurePosixPath, PureWindowsPath
from typing import Any

from trainer.types import (
    CandidateSource,
    EpisodeState,
    LabelerKind,
    RunState,
    Verdict,
)


@dataclass(frozen=True)
class RunRecord:
    """A training run.

    Attributes:
        config: The frozen config the worker ran with, as a JSON-compatible dict.
        artifacts_dir: Folder of the run's trajectories, clips and checkpoints.
    """

    id: int
    task: str
    seed: int
    config: dict[str, Any]
    state: RunState
    artifacts_dir: str
    created_at: datetime
    updated_at: datetime


@dataclass(frozen=True)
class EpisodeRecord:
    """Episode ``index`` of a run (0 holds the demonstrations ``B_0``).

    Attributes:
        stats: Per-episode statistics, or None until the episode has some.
        finished_at: When the episode reached ``selected``, else None.
    """

    id: int
    run_id: int
    index: int
    state: EpisodeState
    stats: dict[str, Any] | None
    checkpoint_path: str | None
    started_at: datetime
    finished_at: datetime | None


@dataclass(frozen=True)
class CandidateRecord:
    """One trajectory of an episode.

    Attributes:
        traj_path: The ``.npz`` file, relative to the run's ``artifacts_dir``.
        length: Number of steps ``T``.
        true_basic_cost: ``C_b(tau)``, for evaluation only.
        true_target_cost: ``C_tar(tau)``, for evaluation and the emulator only.
        learned_cost: ``C_theta(tau) = sum_t c_theta(s_t, a_t)``, if computed.
    """

    id: int
    episode_id: int
    index: int
    source: CandidateSource
    traj_path: str
    length: int
    true_basic_cost: float
    true_target_cost: float
    learned_cost: float | None
    clip_path: str | None
    poster_path: str | None
    created_at: datetime


@dataclass(frozen=True)
class LabelerRecord:
    """A person or the emulator. ``role`` is ``"admin"`` or ``"labeler"``."""

    id: int
    name: str
    kind: LabelerKind
    role: str
    token_hash: str | None
    created_at: datetime
    revoked_at: datetime | None


@dataclass(frozen=True)
class VerdictRecord:
    """One judgement. ``response_ms`` is how long it took, if known."""

    id: int
    candidate_id: int
    labeler_id: int
    verdict: Verdict
    created_at: datetime
    response_ms: float | None
    idempotency_key: str | None


@dataclass(frozen=True)
class CandidateCreate:
    """A candidate to add to an episode; see :class:`CandidateRecord` for the fields."""

    index: int
    source: CandidateSource
    traj_path: str
    length: int
    true_basic_cost: float
    true_target_cost: float
    learned_cost: float | None = None
    clip_path: str | None = None
    poster_path: str | None = None

    def __post_init__(self) -> None:
        if self.index < 0:
            raise ValueError(f"index must be >= 0, got {self.index}")
        if self.length < 0:
            raise ValueError(f"length must be >= 0, got {self.length}")
        if not self.traj_path:
            raise ValueError("traj_path must not be empty")
        if PurePosixPath(self.traj_path).is_absolute() or PureWindowsPath(self.traj_path).drive:
            raise ValueError(f"traj_path must be relative to artifacts_dir: {self.traj_path!r}")
        # JSON and SQL both lose NaN; a NaN cost is a bug upstream, not data.
        for name in ("true_basic_cost", "true_target_cost", "learned_cost"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")


@dataclass(frozen=True)
class VerdictCreate:
    """A judgement to store.

    Attributes:
        response_ms: How long the judgement took, in milliseconds, if known.
        idempotency_key: A client-chosen key; storing the same key again returns the stored
            verdict instead of adding one.
    """

    candidate_id: int
    labeler_id: int
    verdict: Verdict
    response_ms: float | None = None
    idempotency_key: str | None = None

    def __post_init__(self) -> None:
        if self.response_ms is not None and not (
            math.isfinite(self.response_ms) and self.response_ms >= 0
        ):
            raise ValueError(f"response_ms must be finite and >= 0, got {self.response_ms}")
        if self.idempotency_key == "":
            raise ValueError("idempotency_key must be None or non-empty")
