"""People as the labeler: wait, polling the store, until the batch has its verdicts.

The server writes the verdicts people give through the REST API; the worker only reads them
(the store is the only channel, DESIGN.md 2). A batch is done when every candidate has the
run's required number of effective verdicts, or when an admin closed the episode.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from trainer.store import (
    CandidateRecord,
    LabelingStatus,
    labelers_per_candidate,
    labeling_status,
    session_factory,
)
from trainer.types import Trajectory

log = logging.getLogger(__name__)


class StoreLabeler:
    """A :class:`~trainer.labelers.Labeler` whose verdicts come from people via the store."""

    def __init__(
        self,
        factory: sessionmaker[Session],
        run_id: int,
        *,
        poll_s: float = 0.5,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.run_id = run_id
        self.poll_s = poll_s
        self.sleep = sleep
        # Polling only reads: a deferred BEGIN does not queue behind the server's writes.
        self.reader = session_factory(factory.kw["bind"], read_only=True)

    def status(self, episode_id: int) -> LabelingStatus:
        with self.reader.begin() as session:
            required = labelers_per_candidate(session, self.run_id)
            return labeling_status(session, episode_id, required=required)

    def label(self, episode_id: int, batch: list[tuple[CandidateRecord, Trajectory]]) -> None:
        """Return once every candidate has its verdicts or the episode was closed."""
        log.info("episode %d: waiting for verdicts on %d candidates", episode_id, len(batch))
        while True:
            status = self.status(episode_id)
            if status.complete or status.closed:
                log.info(
                    "episode %d: %s with %d/%d judged",
                    episode_id,
                    "closed" if status.closed else "complete",
                    status.judged,
                    status.candidates,
                )
                return
            self.sleep(self.poll_s)
