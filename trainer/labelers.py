"""Who gives the verdicts: a one-method seam (people through the store, or the emulator)."""

from __future__ import annotations

import time
from typing import Protocol

from sqlalchemy.orm import Session, sessionmaker

from trainer.emulator import Emulator
from trainer.store import (
    CandidateRecord,
    VerdictCreate,
    add_verdicts,
    get_or_create_labeler,
)
from trainer.types import LabelerKind, Trajectory


class Labeler(Protocol):
    def label(self, episode_id: int, batch: list[tuple[CandidateRecord, Trajectory]]) -> None:
        """Return once the batch's verdicts are in the store."""
        ...


class EmulatorLabeler:
    """The scripted expert, writing one verdict row per candidate like a person would."""

    def __init__(
        self, emulator: Emulator, factory: sessionmaker[Session], *, name: str = "emulator"
    ) -> None:
        self.emulator = emulator
        self.factory = factory
        self.name = name

    def label(self, episode_id: int, batch: list[tuple[CandidateRecord, Trajectory]]) -> None:
        start = time.perf_counter()
        verdicts = self.emulator.judge([traj for _, traj in batch])
        elapsed_ms = 1000.0 * (time.perf_counter() - start) / max(1, len(batch))
        with self.factory.begin() as session:
            labeler = get_or_create_labeler(session, self.name, kind=LabelerKind.EMULATOR)
            add_verdicts(
                session,
                [
                    VerdictCreate(
                        candidate_id=candidate.id,
                        labeler_id=labeler.id,
                        verdict=verdict,
                        response_ms=elapsed_ms,
                    )
                    for (candidate, _), verdict in zip(batch, verdicts, strict=True)
                    if verdict is not None
                ],
            )
