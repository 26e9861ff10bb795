"""Two-episode smoke runs through the real store, and resume after an interrupted run."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from tests.trainer.smoke import load_benchmark
from trainer.config import TransferConfig
from trainer.emulator import Emulator, EmulatorSettings
from trainer.labelers import EmulatorLabeler
from trainer.run import resume_or_create
from trainer.store import effective_verdicts, list_candidates, list_episodes, selected_candidates
from trainer.types import CandidateSource, EpisodeState, RunState, SelectionReason
from trainer.worker import TransferWorker

TASK = "mountaincar-two-peaks"


def _config(task: str = TASK, **kw) -> TransferConfig:
    return TransferConfig(
        task=task, budget="smoke", render=False, emulator=EmulatorSettings(temperature=10.0), **kw
    )


def _labeler(factory, seed=0, skip_rate=0.0):
    return EmulatorLabeler(
        Emulator(
            EmulatorSettings(temperature=10.0, skip_rate=skip_rate), np.random.default_rng(seed)
        ),
        factory,
    )


@pytest.mark.parametrize("task", [TASK, "reacher-two-targets"])
def test_smoke_run_fills_the_store(factory, data_dir, task):
    run = resume_or_create(factory, _config(task, beta=0.2), data_dir)
    stats = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir).run_all()
    assert [s.episode for s in stats] == [1, 2]
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)
        assert [e.index for e in episodes] == [0, 1, 2]
        assert all(e.state is EpisodeState.SELECTED for e in episodes)
        demos = list_candidates(session, episodes[0].id)
        assert demos and all(c.source is CandidateSource.DEMO for c in demos)
        for episode in episodes[1:]:
            candidates = list_candidates(session, episode.id)
            assert len(candidates) == 8
            assert all(c.source is CandidateSource.GENERATED for c in candidates)
            assert all((data_dir / run.artifacts_dir / c.traj_path).exists() for c in candidates)
            verdicts = effective_verdicts(session, episode.id)
            assert len(verdicts) == 8  # the emulator judged every candidate, one row each
            rejected = [c for c, v in verdicts.items() if "reject" in v.values()]
            assert len(rejected) <= 4
            members = selected_candidates(session, episode.id)
            accepted = [c for c, r in members if r is SelectionReason.ACCEPTED]
            put_back = [c for c, r in members if r is SelectionReason.PUT_BACK]
            assert len(accepted) == 8 - len(rejected)
            assert len(put_back) == round(0.2 * len(rejected))
            assert episode.stats["rejection_rate"] == len(rejected) / 8
            assert (data_dir / episode.checkpoint_path / "policy.zip").exists()
    with sqlite3.connect(data_dir / "winnow.db") as db:
        assert db.execute("select state from runs").fetchone()[0] == RunState.DONE.value
    # benchmarks/transfer.py reads the same episodes back, with the accepted half's true cost.
    with factory.begin() as session:
        expected = [
            np.mean(
                [
                    c.true_target_cost
                    for c, reason in selected_candidates(session, episode.id)
                    if reason is SelectionReason.ACCEPTED
                ]
            )
            for episode in list_episodes(session, run.id)[1:]
        ]
    read = load_benchmark("transfer").episodes(data_dir)
    assert [e["episode"] for e in read] == [1, 2]
    np.testing.assert_allclose([e["accepted_target_cost"] for e in read], expected)


def test_pooled_selected_sets(factory, data_dir):
    """``irl.selected_episodes=2``: episode 3 would imitate B_1 and B_2 together, never B_0."""
    config = _config().with_overrides(["irl.selected_episodes=2"])
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir)
    worker.run_all()
    with factory.begin() as session:
        e0, e1, e2 = list_episodes(session, run.id)
        sizes = [len(selected_candidates(session, e.id)) for e in (e0, e1, e2)]
    assert len(worker.sets.training(1)) == sizes[0]
    assert len(worker.sets.training(2)) == sizes[1]
    assert len(worker.sets.training(3)) == sizes[1] + sizes[2]
    with pytest.raises(ValueError, match="selected_episodes"):
        _config().with_overrides(["irl.selected_episodes=0"])
    # what the analyses of a finished run load: each episode's own checkpointed learner
    first, second = (worker.learner_after(k).model.policy.parameters() for k in (1, 2))
    assert not all(torch.equal(a, b) for a, b in zip(first, second, strict=True))
    with pytest.raises(LookupError, match="episode 3 of run"):
        worker.learner_after(3)


def test_rejected_candidates_join_the_negatives_when_set(factory, data_dir, monkeypatch):
    """``irl.rejected_negatives``: episode 3's D sees the rejected candidates of episodes 1
    and 2 (by verdict: skipped ones are not rejected), episode 1's none, beside the policy's
    own samples."""
    import trainer.policy
    from trainer.episode_sets import EpisodeSets
    from trainer.store import majority
    from trainer.types import Verdict

    config = _config().with_overrides(["irl.selected_episodes=2", "irl.rejected_negatives=true"])
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory, skip_rate=0.3), data_dir=data_dir)
    worker.run_all()
    with factory.begin() as session:
        _, e1, e2 = list_episodes(session, run.id)
        rejected, skipped = {1: [], 2: []}, 0
        for e in (e1, e2):
            given = effective_verdicts(session, e.id)
            for c in list_candidates(session, e.id):
                verdict = majority(given.get(c.id, {}))
                skipped += verdict is None
                if verdict is Verdict.REJECT:
                    rejected[e.index].append(c.true_target_cost)
    assert rejected[1] and rejected[2] and skipped
    assert worker.sets.rejected(1) == []
    got = worker.sets.rejected(3)
    assert sorted(t.target_cost for t in got) == pytest.approx(sorted(rejected[1] + rejected[2]))
    # irl.rejected_episodes=1 keeps only the last episode's, whatever the selected set pools.
    narrow = config.with_overrides(["irl.rejected_episodes=1"]).irl
    narrow_sets = EpisodeSets(factory, run.id, worker.artifacts, narrow)
    assert sorted(t.target_cost for t in narrow_sets.rejected(3)) == pytest.approx(
        sorted(rejected[2])
    )

    seen = []
    real = trainer.policy.train_discriminator
    monkeypatch.setattr(
        trainer.policy,
        "train_discriminator",
        lambda *a, policy, **kw: seen.append(len(policy)) or real(*a, policy=policy, **kw),
    )
    learner = worker._load(e2.checkpoint_path, 2)
    worker.train_episode(3, learner, np.random.default_rng(0), steps=2048)
    n_envs, n_steps = config.policy.n_envs, config.policy.n_steps
    assert seen[0] == n_envs * n_steps + sum(t.length for t in got)


def test_ranking_pairs_are_the_pooled_episodes_verdicts(factory, data_dir):
    """``irl.ranking_weight``: episode 3 ranks within each of episodes 1 and 2, by their
    verdicts (skipped candidates in neither side), and each episode records how well its
    cost ranked them; episode 1 (which imitates ``B_0``) has none. Put-back candidates rank as
    the rejected ones they are."""
    from trainer.store import majority

    config = _config(beta=0.5).with_overrides(["irl.selected_episodes=2", "irl.ranking_weight=1"])
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory, skip_rate=0.3), data_dir=data_dir)
    worker.run_all()
    assert worker.sets.judged(1) == []
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)
        expected, skipped, put_back = [], 0, 0
        for e in episodes[1:]:
            members = selected_candidates(session, e.id)
            accepted = {c.id for c, r in members if r is SelectionReason.ACCEPTED}
            put_back += sum(r is SelectionReason.PUT_BACK for _, r in members)
            given = effective_verdicts(session, e.id)
            candidates = list_candidates(session, e.id)
            judged = [c for c in candidates if majority(given.get(c.id, {})) is not None]
            skipped += len(candidates) - len(judged)
            expected.append(sorted((c.true_target_cost, c.id in accepted) for c in judged))
        stats = [e.stats["train"]["ranking_accuracy"] for e in episodes[1:]]
    got = [
        sorted((t.target_cost, a) for t, a in zip(ts, acc, strict=True))
        for ts, acc in worker.sets.judged(3)
    ]
    assert (
        skipped
        and len(got) == 2
        and all(any(a for _, a in g) and not all(a for _, a in g) for g in got)
    )
    for g, e in zip(got, expected, strict=True):
        assert [a for _, a in g] == [a for _, a in e]
        assert [c for c, _ in g] == pytest.approx([c for c, _ in e])
    assert stats[0] is None and 0.0 <= stats[1] <= 1.0
    with pytest.raises(ValueError, match="ranking_weight"):
        _config().with_overrides(["irl.ranking_weight=-1"])


def test_judged_demos_join_episode_1s_batch_and_later_training_sets(factory, data_dir):
    """``policy.judged_demos``: episode 1's batch holds its 8 candidates and ``B_0`` at the
    places the run records, every one judged; episode 2's holds candidates only. The demos
    the verdicts accepted (not the put-back ones) join episode 3's training set beside
    ``B_2``; without the option they do not; with ``policy.judged_demo_weight`` they count
    that many times."""
    from trainer.episode_sets import EpisodeSets
    from trainer.types import Trajectory

    config = _config(beta=0.5).with_overrides(["policy.judged_demos=true"])
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir)
    worker.run_all()
    artifacts = data_dir / run.artifacts_dir
    places = worker.sets.demo_places()
    with factory.begin() as session:
        e0, e1, e2 = list_episodes(session, run.id)
        demos = list_candidates(session, e0.id)
        batch = list_candidates(session, e1.id)
        assert len(batch) == 8 + len(demos) and len(places) == len(demos)
        assert len(list_candidates(session, e2.id)) == 8
        assert len(effective_verdicts(session, e1.id)) == len(batch)
        reasons = {c.index: r for c, r in selected_candidates(session, e1.id)}
    shown = [Trajectory.load(str(artifacts / batch[i].traj_path)) for i in places]
    assert all(t.learned_costs is not None for t in shown)
    assert sorted(t.target_cost for t in shown) == pytest.approx(
        sorted(d.true_target_cost for d in demos)
    )
    assert places != list(range(8, len(batch)))  # at random places, not appended
    accepted = [i for i in places if reasons.get(i) is SelectionReason.ACCEPTED]
    assert accepted and any(reasons.get(i) is SelectionReason.PUT_BACK for i in places)
    want = sorted(batch[i].true_target_cost for i in accepted)
    assert sorted(t.target_cost for t, _ in worker.sets.accepted_demos()) == pytest.approx(want)
    assert len(worker.sets.training(2)) == len(reasons)  # B_1 holds them already
    b2 = sorted(t.target_cost for t, _ in worker.sets.selected_of(2))
    got = sorted(t.target_cost for t, _ in worker.sets.training(3))
    assert got == pytest.approx(sorted(b2 + want))
    plain = EpisodeSets(factory, run.id, artifacts, config.irl)
    assert len(plain.training(3)) == len(b2)
    heavy = EpisodeSets(factory, run.id, artifacts, config.irl, judged_demos=True, demo_weight=3)
    assert len(heavy.training(2)) == len(reasons) + 2 * len(want)
    got = sorted(t.target_cost for t, _ in heavy.training(3))
    assert got == pytest.approx(sorted(b2 + 3 * want))
    for other in ("policy.verdict_step=1", "policy.mirrored_candidates=true"):
        with pytest.raises(ValueError, match="judged_demos"):
            _config().with_overrides(["policy.use_sde=true", "policy.judged_demos=true", other])


def test_rejudged_demos_return_while_the_verdicts_accept_them(factory, data_dir):
    """``policy.rejudged_demos``: episode 2's batch holds its 8 candidates and the demos
    episode 1's verdicts accepted (not the put-back or rejected ones), at the places it
    records; episode 3 trains on ``B_2`` alone, which holds those episode 2 accepted again
    (with ``policy.judged_demo_weight``, each of them that many times)."""
    from trainer.episode_sets import EpisodeSets
    from trainer.types import Trajectory

    config = _config(beta=0.5).with_overrides(
        ["policy.judged_demos=true", "policy.rejudged_demos=true"]
    )
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir)
    worker.run_all()
    artifacts = data_dir / run.artifacts_dir
    kept = sorted(t.target_cost for t, _ in worker.sets.accepted_demos(1))
    places = worker.sets.demo_places(2)
    with factory.begin() as session:
        _, e1, e2 = list_episodes(session, run.id)
        batch = list_candidates(session, e2.id)
        assert len(batch) == 8 + len(kept) and len(places) == len(kept)
        assert len(effective_verdicts(session, e2.id)) == len(batch)
        assert len(list_candidates(session, e1.id)) > len(batch)  # some were not kept
    shown = [Trajectory.load(str(artifacts / batch[i].traj_path)) for i in places]
    assert sorted(t.target_cost for t in shown) == pytest.approx(kept)
    again = sorted(t.target_cost for t, _ in worker.sets.accepted_demos(2))
    assert kept and again  # else the checks below hold for nothing
    assert set(np.round(again, 6)) <= set(np.round(kept, 6))
    b2 = sorted(t.target_cost for t, _ in worker.sets.selected_of(2))
    assert sorted(t.target_cost for t, _ in worker.sets.training(3)) == pytest.approx(b2)
    heavy = EpisodeSets(
        factory,
        run.id,
        artifacts,
        config.irl,
        judged_demos=True,
        rejudged_demos=True,
        demo_weight=4,
    )  # each demo episode 2 accepted counts 4 times in episode 3's training set
    got = sorted(t.target_cost for t, _ in heavy.training(3))
    assert got == pytest.approx(sorted(b2 + 3 * again))
    weighted = resume_or_create(
        factory, config.with_overrides(["policy.judged_demo_weight=4"]), data_dir
    )  # the worker hands the run's weight to its sets, as built by hand above
    sets = TransferWorker(factory, weighted.id, _labeler(factory), data_dir=data_dir).sets
    assert (sets.demo_weight, sets.rejudged_demos, sets.judged_demos) == (4, True, True)
    with pytest.raises(ValueError, match="rejudged_demos needs"):
        _config().with_overrides(["policy.rejudged_demos=true"])
    with pytest.raises(ValueError, match="judged_demo_weight"):
        _config().with_overrides(["policy.judged_demos=true", "policy.judged_demo_weight=0"])
    with pytest.raises(ValueError, match="judged_demo_weight needs"):
        _config().with_overrides(["policy.judged_demo_weight=2"])


class _Crash(Exception):
    pass


class _CrashingLabeler:
    """Judges episode 1, then dies half-way through episode 2's batch."""

    def __init__(self, inner):
        self.inner, self.calls = inner, 0

    def label(self, episode_id, batch):
        self.calls += 1
        if self.calls == 2:
            self.inner.label(episode_id, batch[:3])
            raise _Crash
        self.inner.label(episode_id, batch)


class _RestLabeler:
    """Judges only the candidates that have no verdict yet (as people coming back would)."""

    def __init__(self, inner, factory):
        self.inner, self.factory = inner, factory

    def label(self, episode_id, batch):
        with self.factory.begin() as session:
            given = effective_verdicts(session, episode_id)
        self.inner.label(episode_id, [(c, t) for c, t in batch if c.id not in given])


def test_rejudged_selected_puts_the_last_accepted_in_the_next_batch(
    factory, data_dir, monkeypatch, capsys
):
    """``policy.rejudged_selected``: episode 2's batch holds its 8 candidates and at most 3
    of episode 1's accepted trajectories (not its put-back ones), at the places it records;
    those episode 2's verdicts accept again are in its selected set, as
    ``benchmarks/rejudged_sets.py`` counts them."""
    from trainer.types import Trajectory

    config = _config(beta=0.5).with_overrides(["policy.rejudged_selected=3"])
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir)
    worker.run_all()
    artifacts = data_dir / run.artifacts_dir
    accepted = {
        round(t.target_cost, 6)
        for t, r in worker.sets.selected_of(1)
        if r is SelectionReason.ACCEPTED
    }
    places = worker.sets.rejudged_places(2)
    assert places and worker.sets.rejudged_places(1) == []
    with factory.begin() as session:
        _, _, e2 = list_episodes(session, run.id)
        batch = list_candidates(session, e2.id)
        judged = len(effective_verdicts(session, e2.id))
        members = selected_candidates(session, e2.id)
    chosen = {c.index for c, _ in members}
    kept = {c.index for c, r in members if r is SelectionReason.ACCEPTED}
    accepted_again = [i for i in places if i in kept]
    assert judged == len(batch)  # the re-shown ones have verdicts of their own
    assert len(places) == min(3, len(accepted)) and len(batch) == 8 + len(places)
    shown = [Trajectory.load(str(artifacts / batch[i].traj_path)) for i in places]
    assert {round(t.target_cost, 6) for t in shown} <= accepted
    assert not (artifacts / "episodes/2/exploration.npy").exists()  # rows would not line up
    # Those accepted again are B_2's members, as any accepted candidate (this draw: some).
    again = [i for i in places if i in chosen]
    assert again and {round(t.target_cost, 6) for t, _ in worker.sets.training(3)} >= {
        round(Trajectory.load(str(artifacts / batch[i].traj_path)).target_cost, 6) for i in again
    }
    monkeypatch.setattr(
        sys, "argv", ["rejudged_sets.py", "--run", str(data_dir), "--episodes", "2"]
    )
    load_benchmark("rejudged_sets").main()
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| 2 |"))
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert (int(cells[4]), int(cells[5])) == (len(places), len(accepted_again))
    with pytest.raises(ValueError, match="must not be negative"):
        _config().with_overrides(["policy.rejudged_selected=-1"])
    with pytest.raises(ValueError, match="rejudged_selected works without"):
        _config().with_overrides(["policy.rejudged_selected=2", "policy.mirrored_candidates=true"])


def test_a_run_from_before_an_upgrade_that_added_options_resumes(factory, data_dir):
    """A stored config that predates some settings (here the ranking term's) is the same
    run when those settings are at their defaults; one that names a setting this version
    does not know, or is another config, is not."""
    from trainer.store.models import RunRow

    config = _config()
    first = resume_or_create(factory, config, data_dir)
    with factory.begin() as session:
        row = session.get(RunRow, first.id)
        older = {**row.config, "irl": dict(row.config["irl"])}
        del older["irl"]["ranking_weight"], older["irl"]["ranking_pairs"]
        row.config = older
    assert resume_or_create(factory, config, data_dir).id == first.id
    with factory.begin() as session:
        row = session.get(RunRow, first.id)
        row.config = {**older, "irl": {**older["irl"], "from_a_newer_version": 1}}
    second = resume_or_create(factory, config, data_dir)
    assert second.id != first.id
    other = config.with_overrides(["irl.ranking_weight=1"])
    assert resume_or_create(factory, other, data_dir).id not in (first.id, second.id)


def test_interrupted_run_resumes_from_last_completed_episode(factory, data_dir):
    run = resume_or_create(factory, _config(seed=3), data_dir)
    with pytest.raises(_Crash):
        TransferWorker(
            factory, run.id, _CrashingLabeler(_labeler(factory)), data_dir=data_dir
        ).run_all()
    with factory.begin() as session:
        states = {e.index: e.state for e in list_episodes(session, run.id)}
    assert states == {
        0: EpisodeState.SELECTED,
        1: EpisodeState.SELECTED,
        2: EpisodeState.AWAITING_VERDICTS,
    }
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)
        first = {c.traj_path for c in list_candidates(session, episodes[1].id)}
        batch = [c.id for c in list_candidates(session, episodes[2].id)]
        given = effective_verdicts(session, episodes[2].id)
    assert len(given) == 3  # acknowledged before the crash

    again = resume_or_create(factory, _config(seed=3), data_dir)
    assert again.id == run.id
    labeler = _RestLabeler(_labeler(factory), factory)
    stats = TransferWorker(factory, run.id, labeler, data_dir=data_dir).run_all()
    assert [s.episode for s in stats] == [2]  # episode 1 was not redone
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)
        assert [e.state for e in episodes] == [EpisodeState.SELECTED] * 3
        assert {c.traj_path for c in list_candidates(session, episodes[1].id)} == first
        # the same single batch, its early verdicts kept, the rest added
        assert [c.id for c in list_candidates(session, episodes[2].id)] == batch
        after = effective_verdicts(session, episodes[2].id)
        assert len(after) == 8 and all(after[c] == v for c, v in given.items())


def test_killed_cli_run_resumes(data_dir, tmp_path):
    """kill -9 of `winnow train` after episode 1, then the same command finishes the run."""
    cmd = [
        sys.executable,
        "-m",
        "server.cli",
        "train",
        "--task",
        TASK,
        "--emulator",
        "--budget",
        "smoke",
        "--no-render",
        "--data-dir",
        str(data_dir),
        "--seed",
        "5",
    ]
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    errors = tmp_path / "first-run.stderr"
    with errors.open("w") as stderr:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=stderr)
    db = data_dir / "winnow.db"
    # A generous bound: on a loaded 2-core machine the smoke episode can take minutes, and
    # the loop also stops as soon as the process exits on its own.
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline:
            exited = proc.poll() is not None
            if db.exists():
                try:
                    with sqlite3.connect(db) as conn:
                        row = conn.execute(
                            'select count(*) from episodes where "index" = 1 '
                            "and state = 'selected'"
                        ).fetchone()
                except sqlite3.OperationalError:  # the tables are not there yet
                    row = (0,)
                if row[0]:
                    break
            if exited:
                pytest.fail(
                    f"winnow train exited with {proc.returncode} before episode 1: "
                    f"{errors.read_text()[-2000:]}"
                )
            time.sleep(0.05)
        else:
            pytest.fail("episode 1 never completed")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    with sqlite3.connect(db) as conn:
        assert conn.execute("select count(*) from runs").fetchone()[0] == 1
        assert conn.execute("select state from runs").fetchone()[0] == "done"
        per_episode = conn.execute(
            'select e."index", count(c.id) from episodes e '
            "join candidates c on c.episode_id = e.id "
            'where e."index" > 0 group by e."index" order by e."index"'
        ).fetchall()
        assert per_episode == [(1, 8), (2, 8)]
        assert conn.execute("pragma integrity_check").fetchone()[0] == "ok"


@pytest.mark.gl
def test_candidates_are_offered_with_their_clips(factory, data_dir):
    """With rendering on, every candidate reaches the store with an MP4 and a poster."""
    config = TransferConfig(
        task="reacher-two-targets", budget="smoke", emulator=EmulatorSettings(temperature=2.0)
    )
    run = resume_or_create(factory, config, data_dir)
    TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir).run_all()
    with factory.begin() as session:
        for episode in list_episodes(session, run.id)[1:]:
            for c in list_candidates(session, episode.id):
                assert c.clip_path and c.poster_path
                clip = data_dir / run.artifacts_dir / c.clip_path
                assert clip.stat().st_size > 1000
                assert clip.read_bytes()[4:8] == b"ftyp"
                assert (data_dir / run.artifacts_dir / c.poster_path).stat().st_size > 500

    # `winnow render` re-renders an episode from stored qpos, here at another size.
    import imageio.v3 as iio

    from trainer.clips import rerender_episode
    from trainer.render import RenderSettings

    assert (
        rerender_episode(factory, data_dir, run.id, 1, settings=RenderSettings(width=96, height=64))
        == 8
    )
    with factory.begin() as session:
        first = list_candidates(session, list_episodes(session, run.id)[1].id)[0]
    props = iio.improps(data_dir / run.artifacts_dir / first.poster_path)
    assert props.shape[:2] == (64, 96)
    with pytest.raises(LookupError, match="no episode 7"):
        rerender_episode(factory, data_dir, run.id, 7)


def test_same_seed_same_run(tmp_path):
    """Seeding happens once at the entry point: two runs with one seed give the same batch."""
    from trainer.run import open_store

    costs = []
    for name in ("a", "b"):
        data = tmp_path / name
        data.mkdir()
        factory = open_store(data)
        run = resume_or_create(factory, _config(seed=11), data)
        TransferWorker(factory, run.id, _labeler(factory, seed=11), data_dir=data).run_all()
        with factory.begin() as session:
            episodes = list_episodes(session, run.id)
            costs.append(
                [c.true_target_cost for e in episodes[1:] for c in list_candidates(session, e.id)]
            )
    assert len(costs[0]) == 16
    assert costs[0] == costs[1]


def test_config_overrides():
    config = _config().with_overrides(
        ["policy.log_std_init=-2", "irl.hidden=32,32", "policy.use_sde=false"]
    )
    assert config.policy.log_std_init == -2.0
    assert config.irl.hidden == (32, 32)
    assert config.policy.use_sde is False
    for bad in ("policy.nope=1", "render=1", "irl.grad_penalty=abc"):
        with pytest.raises(ValueError, match="--set"):
            _config().with_overrides([bad])
    # an optional field (None by default) takes the type of its annotation, or none
    noisy = _config().with_overrides(["policy.candidate_log_std=-3.25"])
    assert noisy.policy.candidate_log_std == -3.25
    assert noisy.with_overrides(["policy.candidate_log_std=none"]).policy.candidate_log_std is None
    with pytest.raises(ValueError, match="not a valid float"):
        _config().with_overrides(["policy.candidate_log_std=wide"])


def test_pause_between_episodes_is_respected(factory, data_dir):
    """A run paused in the store (by an admin) stops after the episode at hand, not done."""
    from trainer.store import get_run, set_run_state

    run = resume_or_create(factory, _config(seed=4), data_dir)
    inner = _labeler(factory)

    class _PausingLabeler:
        def label(self, episode_id, batch):
            inner.label(episode_id, batch)
            with factory.begin() as session:
                set_run_state(session, run.id, RunState.PAUSED)

    stats = TransferWorker(factory, run.id, _PausingLabeler(), data_dir=data_dir).run_all()
    assert [s.episode for s in stats] == [1]
    with factory.begin() as session:
        assert get_run(session, run.id).state is RunState.PAUSED


def test_worker_samples_mirrored_candidates_when_set(factory, data_dir):
    """``policy.mirrored_candidates`` reaches the worker: in every stored batch, candidate
    ``j + 4`` of 8 starts where ``j`` starts and goes elsewhere."""
    from trainer.types import Trajectory

    config = _config().with_overrides(["policy.mirrored_candidates=true"])
    run = resume_or_create(factory, config, data_dir)
    TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir).run_all()
    with factory.begin() as session:
        episodes = list_episodes(session, run.id)[1:]
        batches = [list_candidates(session, e.id) for e in episodes]
    for batch in batches:
        trajs = [Trajectory.load(str(data_dir / run.artifacts_dir / c.traj_path)) for c in batch]
        for j in range(4):
            np.testing.assert_array_equal(trajs[j].obs[0], trajs[j + 4].obs[0])
            assert not np.allclose(trajs[j].actions, trajs[j + 4].actions)
        assert len({tuple(t.obs[0]) for t in trajs}) == 4


def test_new_runs_start_with_the_tasks_learner_settings():
    reacher = TransferConfig.for_task("reacher-two-targets", budget="smoke")
    assert reacher.policy.bc_epochs_per_episode == 0
    assert reacher.policy.value_warmup_rounds == 5
    assert reacher.policy.learning_rate == 1e-4
    assert reacher.irl.selected_episodes == 3
    assert reacher.policy.gamma == 0.95
    assert reacher.irl.rejected_negatives
    ant = TransferConfig.for_task("ant-direction", budget="smoke")
    assert ant.irl.rejected_negatives and ant.irl.selected_episodes == 1
    assert not ant.policy.use_sde and ant.policy.log_std_init == pytest.approx(np.log(0.15), 1e-4)
    assert ant.policy.candidate_log_std == -2.2 and ant.policy.candidate_log_std_from == 2
    assert ant.policy.judged_demos and ant.policy.learning_rate_decay == 0.9
    halfcheetah = TransferConfig.for_task("halfcheetah-backward", budget="smoke")
    assert halfcheetah.policy.judged_demos and halfcheetah.irl.basic_cost_weight == 1
    mountaincar = TransferConfig.for_task(TASK, budget="smoke")
    assert not mountaincar.policy.judged_demos and not reacher.policy.judged_demos
    assert mountaincar.policy.bc_epochs_per_episode == 100
    assert mountaincar.policy.gamma == 0.99
    assert not mountaincar.irl.rejected_negatives
    with pytest.raises(KeyError):
        TransferConfig.for_task("no-such-task")


def test_candidates_override_the_budget():
    assert _config().budget_settings.candidates == 8
    assert _config(candidates=20).budget_settings.candidates == 20
    assert _config(candidates=20).budget_settings.first_episode_steps == 4096
    with pytest.raises(ValueError, match="at least 2"):
        _config(candidates=1)


def test_episode_steps_override_the_budget_after_the_first_episode():
    budget = _config(episode_steps=5000).budget_settings
    assert (budget.first_episode_steps, budget.episode_steps) == (4096, 5000)
    assert _config(candidates=20, episode_steps=5000).budget_settings.candidates == 20
    assert _config().budget_settings.episode_steps == 2048
    with pytest.raises(ValueError, match="at least 1"):
        _config(episode_steps=0)


def test_a_loaded_learner_takes_the_learning_rates_it_is_given(tmp_path):
    import dataclasses

    from trainer.experts import load_demos, shipped_dir
    from trainer.irl import IRLSettings
    from trainer.policy import PolicySettings
    from trainer.tasks import get_task
    from trainer.transfer import Learner

    task = get_task(TASK)
    demos = load_demos(shipped_dir(task) / "demos.npz")
    policy, irl = PolicySettings(n_envs=2), IRLSettings()
    learner = Learner.fresh(
        task, demos, policy=policy, irl=irl, bc_epochs=0, seed=0, rng=np.random.default_rng(0)
    )
    learner.save(tmp_path / "checkpoint")
    loaded = Learner.load(
        tmp_path / "checkpoint",
        task,
        policy=dataclasses.replace(policy, learning_rate=1e-5),
        irl=dataclasses.replace(irl, learning_rate=2e-5),
        seed=0,
    )
    assert loaded.model.lr_schedule(1.0) == pytest.approx(1e-5)
    assert [g["lr"] for g in loaded.cost_optimizer.param_groups] == [pytest.approx(2e-5)]


def test_learning_rate_decays_per_episode_when_set(factory, data_dir):
    """``policy.learning_rate_decay``: episode ``i`` trains PPO at ``lr * decay ** (i - 1)``,
    what PPO's optimizer holds after the episode's updates; 1 keeps it constant."""
    config = _config().with_overrides(
        ["policy.learning_rate=0.0004", "policy.learning_rate_decay=0.5"]
    )
    run = resume_or_create(factory, config, data_dir)
    worker = TransferWorker(factory, run.id, _labeler(factory), data_dir=data_dir)
    worker.run_all()
    with factory.begin() as session:
        last = list_episodes(session, run.id)[-1]
    learner = worker._load(last.checkpoint_path, last.index)
    worker.train_episode(3, learner, np.random.default_rng(0), steps=1024)
    assert [g["lr"] for g in learner.model.policy.optimizer.param_groups] == [pytest.approx(1e-4)]
    with pytest.raises(ValueError, match="learning_rate_decay"):
        _config().with_overrides(["policy.learning_rate_decay=0"])


@pytest.mark.sqlite_only
def test_finished_run_opens_a_data_folders_one_run(factory, data_dir, tmp_path):
    """What the analyses under benchmarks/ open: the one run of a data folder's SQLite store."""
    from trainer.run import finished_run

    with pytest.raises(LookupError, match="no store"):
        finished_run(tmp_path / "empty")
    run = resume_or_create(factory, _config(), data_dir)
    assert finished_run(data_dir).run_id == run.id
    resume_or_create(factory, _config(seed=5), data_dir)
    with pytest.raises(LookupError, match="holds 2 runs"):
        finished_run(data_dir)
