"""Opening a finished run for the analysis scripts, with their command-line errors."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from trainer.run import finished_run
from trainer.store import CandidateRecord, EpisodeRecord, get_episode, list_candidates
from trainer.transfer import Learner
from trainer.types import Trajectory
from trainer.worker import TransferWorker


def open_run(
    parser: argparse.ArgumentParser, run: Path, *, one_thread: bool = True
) -> TransferWorker:
    """The worker over the one run in ``run`` (``parser.error`` if there is none); with
    ``one_thread``, torch is first held to one thread (these scripts run beside training)."""
    if one_thread:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        import torch

        torch.set_num_threads(1)
    try:
        return finished_run(run)
    except LookupError as exc:
        parser.error(str(exc))


def learner_after(parser: argparse.ArgumentParser, worker: TransferWorker, index: int) -> Learner:
    """The run's learner as checkpointed after episode ``index`` (``parser.error`` if none)."""
    try:
        return worker.learner_after(index)
    except LookupError as exc:
        parser.error(f"{worker.data_dir}: {exc}")


def batch_of(
    parser: argparse.ArgumentParser, worker: TransferWorker, index: int
) -> tuple[EpisodeRecord, list[CandidateRecord], list[Trajectory]]:
    """Episode ``index`` of the run, its candidates by index and their trajectories
    (``parser.error`` if the run has no such episode)."""
    with worker.factory.begin() as session:
        episode = get_episode(session, worker.run_id, index)
        if episode is None:
            parser.error(f"{worker.data_dir} has no episode {index}")
        records = list_candidates(session, episode.id)
    return episode, records, [Trajectory.load(str(worker.artifacts / c.traj_path)) for c in records]
