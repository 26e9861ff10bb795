"""``kill -9`` of the training process while it trains, renders and writes a batch: it resumes
from the last completed episode, each episode ends with exactly one batch, and no candidate
whose clip is missing is ever offered. CI scale; ``benchmarks/faults.py`` runs more kills."""

from __future__ import annotations

import os

import pytest

from tests.loadgen import worker_crash_run

pytestmark = [pytest.mark.slow, pytest.mark.gl]


def test_killed_twice_while_working_the_run_still_ends_whole(data_dir):
    if os.environ.get("WINNOW_TEST_DATABASE_URL"):
        pytest.skip("the training CLI keeps its SQLite store in its data folder")
    # A smoke run takes 8-20 s here: kills within the first seconds of each start land while
    # it trains or renders (on a fast machine the last one may find it finished).
    report = worker_crash_run(data_dir, kills=2, seed=11, kill_window_s=(1.5, 5.0))
    assert report.killed_in and report.killed_in[0] != "episode 2 selected", report
    assert report.offered_without_clip == []
    assert report.run_state == "done"
    assert report.batch_sizes and set(report.batch_sizes.values()) == {report.expected_batch}
    assert report.episodes_selected == len(report.batch_sizes)
    assert report.missing_files == []
    assert report.integrity == "ok"


def test_a_crash_inside_the_batch_write_leaves_no_half_batch(factory, data_dir, monkeypatch):
    """The batch is written in one transaction (its candidates, then the episode's state):
    a crash between the two leaves no candidate at all, and the next start publishes the
    episode's batch once, whole."""
    import numpy as np

    import trainer.worker as worker_module
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.labelers import EmulatorLabeler
    from trainer.run import resume_or_create
    from trainer.store import list_candidates, list_episodes
    from trainer.types import EpisodeState
    from trainer.worker import TransferWorker

    config = TransferConfig(
        task="mountaincar-two-peaks",
        budget="smoke",
        render=False,
        emulator=EmulatorSettings(temperature=10.0),
    )
    run = resume_or_create(factory, config, data_dir)

    def worker() -> TransferWorker:
        emulator = Emulator(EmulatorSettings(temperature=10.0), np.random.default_rng(0))
        return TransferWorker(
            factory, run.id, EmulatorLabeler(emulator, factory), data_dir=data_dir
        )

    real = worker_module.set_episode_state

    def crash_on_publish(session, episode_id, state, **kwargs):
        if state is EpisodeState.AWAITING_VERDICTS:
            session.flush()  # the candidates' rows are written, the transaction still open
            raise SystemExit("kill -9 here")
        return real(session, episode_id, state, **kwargs)

    monkeypatch.setattr(worker_module, "set_episode_state", crash_on_publish)
    with pytest.raises(SystemExit):
        worker().run_all()
    with factory.begin() as session:
        _, one = list_episodes(session, run.id)
        assert one.state is not EpisodeState.AWAITING_VERDICTS
        assert list_candidates(session, one.id) == []  # rolled back with the state change
    monkeypatch.setattr(worker_module, "set_episode_state", real)
    worker().run_all()
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)
        assert [e.state for e in episodes] == [EpisodeState.SELECTED] * 3
        for episode in episodes[1:]:
            candidates = list_candidates(session, episode.id)
            assert len(candidates) == 8
            assert sorted(c.index for c in candidates) == list(range(8))
