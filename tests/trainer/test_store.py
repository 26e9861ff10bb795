"""Tests of the store against a real SQLite file per test (or the database of
``WINNOW_TEST_DATABASE_URL``, see tests/conftest.py)."""

from __future__ import annotations

import fcntl
import math
import sqlite3
import threading
import time
from collections.abc import Iterator
from datetime import UTC
from pathlib import Path

import pytest
from sqlalchemy import Engine, func, select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from trainer import store
from trainer.store import CandidateCreate, VerdictCreate
from trainer.store.models import CandidateRow, LabelerRow, SelectionRow, VerdictRow
from trainer.types import (
    CandidateSource,
    EpisodeState,
    LabelerKind,
    RunState,
    SelectionReason,
    Verdict,
)


@pytest.fixture
def engine(tmp_path: Path, store_url: str | None) -> Iterator[Engine]:
    engine = store.make_engine(store_url or store.sqlite_url(tmp_path))
    yield engine
    engine.dispose()


@pytest.fixture
def factory(engine: Engine) -> sessionmaker[Session]:
    return store.session_factory(engine)


@pytest.fixture
def run_id(factory: sessionmaker[Session]) -> int:
    with factory.begin() as session:
        run = store.create_run(
            session, task="reacher_two_targets", seed=3, config={"k": 8}, artifacts_dir="/a"
        )
    return run.id


@pytest.fixture
def episode_id(factory: sessionmaker[Session], run_id: int) -> int:
    """Episode 1 of the run, with candidates 0..3."""
    with factory.begin() as session:
        episode = store.create_episode(session, run_id, 1, state=EpisodeState.AWAITING_VERDICTS)
        store.add_candidates(session, episode.id, [make_candidate(i) for i in range(4)])
    return episode.id


def make_candidate(index: int, source: CandidateSource = CandidateSource.GENERATED):
    return CandidateCreate(
        index=index,
        source=source,
        traj_path=f"ep/cand_{index}.npz",
        length=50,
        true_basic_cost=1.5 * index,
        true_target_cost=-2.0 * index,
        learned_cost=0.25 * index,
    )


def labeler_ids(factory: sessionmaker[Session], *names: str) -> list[int]:
    with factory.begin() as session:
        return [
            store.get_or_create_labeler(session, name, kind=LabelerKind.HUMAN).id for name in names
        ]


def candidate_ids(factory: sessionmaker[Session], episode_id: int) -> list[int]:
    with factory.begin() as session:
        return [c.id for c in store.list_candidates(session, episode_id)]


def count_rows(factory: sessionmaker[Session], model: type) -> int:
    with factory.begin() as session:
        return session.scalar(select(func.count()).select_from(model))


# --- engine -------------------------------------------------------------------------------


@pytest.mark.sqlite_only
def test_sqlite_file_in_wal_mode_with_foreign_keys(engine: Engine, tmp_path: Path) -> None:
    assert store.sqlite_url(tmp_path) == f"sqlite:///{tmp_path}/winnow.db"
    assert (tmp_path / "winnow.db").is_file()
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 10_000
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 1  # NORMAL


@pytest.mark.sqlite_only
def test_transactions_take_the_write_lock_at_begin(
    engine: Engine, factory: sessionmaker[Session], tmp_path: Path
) -> None:
    other = sqlite3.connect(tmp_path / "winnow.db", timeout=0, isolation_level=None)
    try:
        with factory.begin() as session:
            session.execute(text("SELECT 1"))  # a read only, yet the write lock is held
            with pytest.raises(sqlite3.OperationalError, match="locked"):
                other.execute("BEGIN IMMEDIATE")
        with store.session_factory(engine, read_only=True).begin() as session:
            session.execute(text("SELECT 1"))
            other.execute("BEGIN IMMEDIATE")  # a deferred reader leaves the lock free
            other.execute("ROLLBACK")
    finally:
        other.close()


def test_processes_starting_together_make_the_tables_once(
    tmp_path: Path, store_url: str | None
) -> None:
    url = store_url or store.sqlite_url(tmp_path / "fresh")
    if store_url is not None:  # start from an empty database
        empty = store.make_engine(url)
        store.Base.metadata.drop_all(empty)
        empty.dispose()
    assert [str(error) for error in _make_engines_together(url)] == []  # str names the SQL
    engine = store.make_engine(url)
    try:
        with store.session_factory(engine).begin() as session:
            assert store.list_runs(session) == []
    finally:
        engine.dispose()


@pytest.mark.sqlite_only
def test_connections_opening_fresh_files_together_all_get_wal(tmp_path: Path) -> None:
    # Without the retry in _switch_to_wal (and before the setup lock), one trial in about
    # seven failed with "database is locked"; forty trials make a miss of that bug unlikely
    # (0.86**40 < 0.3 %).
    for trial in range(40):
        data_dir = tmp_path / f"fresh-{trial}"
        errors = [str(error) for error in _make_engines_together(store.sqlite_url(data_dir))]
        assert errors == [], f"trial {trial}"
        with sqlite3.connect(data_dir / "winnow.db") as check:
            assert check.execute("PRAGMA journal_mode").fetchone() == ("wal",)


@pytest.mark.sqlite_only
def test_a_fresh_file_is_set_up_by_one_process_at_a_time(tmp_path: Path) -> None:
    url = store.sqlite_url(tmp_path)
    done = threading.Event()

    def make() -> None:
        store.make_engine(url).dispose()
        done.set()

    with open(tmp_path / "winnow.db.setup-lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # as another process setting the file up would
        maker = threading.Thread(target=make)
        maker.start()
        assert not done.wait(timeout=0.5)  # it waits for the turn
        check = sqlite3.connect(tmp_path / "winnow.db")
        try:
            tables = check.execute("SELECT count(*) FROM sqlite_master WHERE type = 'table'")
            assert tables.fetchone() == (0,)
        finally:
            check.close()
    maker.join(timeout=30)
    assert done.is_set()


def _make_engines_together(url: str, count: int = 4) -> list[BaseException]:
    """Make ``count`` engines for ``url`` in threads released at once; the errors raised."""
    barrier = threading.Barrier(count)
    errors: list[BaseException] = []

    def start() -> None:
        barrier.wait()
        try:
            store.make_engine(url).dispose()
        except BaseException as error:  # reported by the caller
            errors.append(error)

    threads = [threading.Thread(target=start) for _ in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    return errors


# --- round trip ---------------------------------------------------------------------------


def test_full_round_trip_returns_records_with_enums(
    factory: sessionmaker[Session], run_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    with factory.begin() as session:
        demos = store.create_episode(session, run_id, 0, state=EpisodeState.SELECTED)
        demo_rows = store.add_candidates(
            session, demos.id, [make_candidate(i, CandidateSource.DEMO) for i in range(2)]
        )
        store.record_selection(session, demos.id, [(c.id, SelectionReason.DEMO) for c in demo_rows])
        episode = store.create_episode(session, run_id, 1, state=EpisodeState.TRAINING)
        cands = store.add_candidates(session, episode.id, [make_candidate(i) for i in (2, 0, 1)])
        store.set_candidate_clip(session, cands[0].id, clip_path="c.mp4", poster_path="c.png")
        store.add_verdicts(
            session,
            [
                VerdictCreate(cands[0].id, alice, Verdict.ACCEPT, response_ms=812.5),
                VerdictCreate(cands[1].id, alice, Verdict.REJECT),
                VerdictCreate(cands[2].id, alice, Verdict.ACCEPT),
            ],
        )
        store.record_selection(
            session,
            episode.id,
            [(cands[0].id, SelectionReason.ACCEPTED), (cands[1].id, SelectionReason.PUT_BACK)],
        )
        store.set_episode_state(
            session, episode.id, EpisodeState.SELECTED, stats={"rejected": 1}, checkpoint_path="k"
        )
        store.set_run_state(session, run_id, RunState.RUNNING)

    with factory.begin() as session:
        run = store.get_run(session, run_id)
        assert run is not None
        assert run.state is RunState.RUNNING
        assert (run.task, run.seed, run.config, run.artifacts_dir) == (
            "reacher_two_targets",
            3,
            {"k": 8},
            "/a",
        )
        assert run.created_at.tzinfo is UTC and run.updated_at >= run.created_at
        assert [r.id for r in store.list_runs(session)] == [run_id]

        episodes = store.list_episodes(session, run_id)
        assert [e.index for e in episodes] == [0, 1]
        ep = episodes[1]
        assert ep.state is EpisodeState.SELECTED
        assert (ep.stats, ep.checkpoint_path) == ({"rejected": 1}, "k")
        assert ep.finished_at is not None and ep.finished_at.tzinfo is UTC
        assert store.get_episode(session, run_id, 1) == ep
        assert store.get_episode_by_id(session, ep.id) == ep

        listed = store.list_candidates(session, ep.id)
        assert [c.index for c in listed] == [0, 1, 2]
        first = listed[0]
        assert first.source is CandidateSource.GENERATED
        assert (first.traj_path, first.length, first.learned_cost) == ("ep/cand_0.npz", 50, 0.0)
        by_index = {c.index: c for c in listed}
        assert by_index[2].clip_path == "c.mp4" and by_index[2].poster_path == "c.png"
        assert by_index[2].true_target_cost == -4.0
        assert store.get_candidate(session, first.id) == first

        assert store.effective_verdicts(session, ep.id) == {
            cands[0].id: {alice: Verdict.ACCEPT},
            cands[1].id: {alice: Verdict.REJECT},
            cands[2].id: {alice: Verdict.ACCEPT},
        }
        counts = store.count_verdicts(session, ep.id)
        assert counts == {Verdict.ACCEPT: 2, Verdict.REJECT: 1}
        assert all(isinstance(v, Verdict) for v in counts)

        selected = store.selected_candidates(session, ep.id)
        assert [(c.index, reason) for c, reason in selected] == [
            (0, SelectionReason.PUT_BACK),
            (2, SelectionReason.ACCEPTED),
        ]
        assert all(type(reason) is SelectionReason for _, reason in selected)
        demo_selected = store.selected_candidates(session, demos.id)
        assert [(c.source, r) for c, r in demo_selected] == [
            (CandidateSource.DEMO, SelectionReason.DEMO)
        ] * 2


def test_set_episode_state_keeps_stats_unless_given(
    factory: sessionmaker[Session], episode_id: int
) -> None:
    with factory.begin() as session:
        store.set_episode_state(
            session, episode_id, EpisodeState.RENDERING, stats={"a": 1}, checkpoint_path="p"
        )
        ep = store.set_episode_state(session, episode_id, EpisodeState.AWAITING_VERDICTS)
    assert (ep.stats, ep.checkpoint_path, ep.finished_at) == ({"a": 1}, "p", None)


def test_missing_rows(factory: sessionmaker[Session]) -> None:
    with factory.begin() as session:
        assert store.get_run(session, 99) is None
        assert store.get_episode(session, 99, 0) is None
        with pytest.raises(store.NotFoundError):
            store.set_run_state(session, 99, RunState.DONE)
        with pytest.raises(store.NotFoundError):
            store.set_episode_state(session, 99, EpisodeState.SELECTED)


# --- atomicity and constraints ------------------------------------------------------------


def test_batch_with_a_bad_row_adds_no_candidate(
    factory: sessionmaker[Session], run_id: int
) -> None:
    with factory.begin() as session:
        ep = store.create_episode(session, run_id, 1, state=EpisodeState.RENDERING)
    batch = [make_candidate(0), make_candidate(1), make_candidate(1)]
    with pytest.raises(IntegrityError), factory.begin() as session:
        store.add_candidates(session, ep.id, batch)
    with factory.begin() as session:
        assert store.list_candidates(session, ep.id) == []


@pytest.mark.parametrize(
    "bad_row",
    [
        pytest.param(
            lambda s, run, ep: store.create_episode(s, run, 1, state=EpisodeState.TRAINING),
            id="dup-episode",
        ),
        pytest.param(lambda s, run, ep: store.add_candidates(s, 999, [make_candidate(0)]), id="fk"),
        pytest.param(
            lambda s, run, ep: s.add(
                CandidateRow(
                    episode_id=ep,
                    index=9,
                    source="generated",
                    traj_path="x",
                    length=-1,
                    true_basic_cost=0.0,
                    true_target_cost=0.0,
                )
            ),
            id="check-length",
        ),
        pytest.param(
            lambda s, run, ep: s.add(LabelerRow(name="x", kind="human", role="god")),
            id="check-role",
        ),
        pytest.param(
            lambda s, run, ep: store.add_verdicts(s, [VerdictCreate(1, 999, Verdict.ACCEPT)]),
            id="fk-labeler",
        ),
        pytest.param(
            lambda s, run, ep: store.record_selection(
                s, ep, [(1, SelectionReason.ACCEPTED), (1, SelectionReason.PUT_BACK)]
            ),
            id="dup-selection",
        ),
    ],
)
def test_schema_rejects_bad_rows(
    factory: sessionmaker[Session], run_id: int, episode_id: int, bad_row
) -> None:
    with pytest.raises(IntegrityError), factory.begin() as session:
        bad_row(session, run_id, episode_id)
        session.flush()


def test_labeler_names_and_token_hashes_are_unique(factory: sessionmaker[Session]) -> None:
    with factory.begin() as session:
        first = store.get_or_create_labeler(session, "bob", kind=LabelerKind.EMULATOR)
        again = store.get_or_create_labeler(session, "bob", kind=LabelerKind.EMULATOR)
        assert again == first and first.kind is LabelerKind.EMULATOR and first.role == "labeler"
        session.add(LabelerRow(name="a", kind=LabelerKind.HUMAN, role="admin", token_hash="h"))
    with pytest.raises(IntegrityError), factory.begin() as session:
        session.add(LabelerRow(name="bob", kind=LabelerKind.HUMAN, role="labeler"))
    with pytest.raises(IntegrityError), factory.begin() as session:
        session.add(LabelerRow(name="c", kind=LabelerKind.HUMAN, role="labeler", token_hash="h"))


def test_deleting_a_run_cascades_to_its_episodes(
    factory: sessionmaker[Session], run_id: int, episode_id: int
) -> None:
    with factory.begin() as session:
        session.execute(text("DELETE FROM runs WHERE id = :id"), {"id": run_id})
    with factory.begin() as session:
        assert store.get_episode_by_id(session, episode_id) is None
        assert store.list_candidates(session, episode_id) == []


# --- verdicts -----------------------------------------------------------------------------


def test_retry_with_an_idempotency_key_returns_the_stored_verdict(
    factory: sessionmaker[Session], episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    cand = candidate_ids(factory, episode_id)[0]
    verdict = VerdictCreate(cand, alice, Verdict.ACCEPT, response_ms=5.0, idempotency_key="k1")
    with factory.begin() as session:
        (first,) = store.add_verdicts(session, [verdict])
    with factory.begin() as session:
        (retry,) = store.add_verdicts(session, [verdict])
        twice = store.add_verdicts(session, [verdict, verdict])  # and within one batch
    assert retry == first and [v.id for v in twice] == [first.id] * 2
    assert count_rows(factory, VerdictRow) == 1

    with factory.begin() as session:
        fresh = VerdictCreate(cand, alice, Verdict.REJECT, idempotency_key="k2")
        a, b = store.add_verdicts(session, [fresh, fresh])
    assert a.id == b.id != first.id
    assert count_rows(factory, VerdictRow) == 2

    with pytest.raises(store.IdempotencyConflictError), factory.begin() as session:
        store.add_verdicts(session, [VerdictCreate(cand, alice, Verdict.REJECT, None, "k1")])


def test_changed_verdict_adds_a_row_and_the_latest_counts(
    factory: sessionmaker[Session], episode_id: int
) -> None:
    alice, bob = labeler_ids(factory, "alice", "bob")
    c0, c1, *_ = candidate_ids(factory, episode_id)
    with factory.begin() as session:
        store.add_verdicts(
            session,
            [
                VerdictCreate(c0, alice, Verdict.ACCEPT),
                VerdictCreate(c0, bob, Verdict.REJECT),
                VerdictCreate(c1, alice, Verdict.ACCEPT),
            ],
        )
    with factory.begin() as session:
        store.add_verdicts(session, [VerdictCreate(c0, alice, Verdict.REJECT)])
    with factory.begin() as session:
        store.add_verdicts(session, [VerdictCreate(c0, alice, Verdict.REJECT)])
    assert count_rows(factory, VerdictRow) == 5
    with factory.begin() as session:
        assert store.effective_verdicts(session, episode_id) == {
            c0: {alice: Verdict.REJECT, bob: Verdict.REJECT},
            c1: {alice: Verdict.ACCEPT},
        }
        assert store.count_verdicts(session, episode_id) == {
            Verdict.ACCEPT: 1,
            Verdict.REJECT: 2,
        }


def test_rejections_after_agrees_with_labeling_status(
    factory: sessionmaker[Session], run_id: int
) -> None:
    """The verdict route's one-aggregate count against the full status, over random
    histories of changed verdicts by three labelers, with random requested changes (a tie
    rejects in both)."""
    import random

    labelers = labeler_ids(factory, "a", "b", "c")
    rng = random.Random(0)
    with factory.begin() as session:
        episode = store.create_episode(session, run_id, 1, state=EpisodeState.AWAITING_VERDICTS)
        cands = [
            c.id
            for c in store.add_candidates(
                session, episode.id, [make_candidate(i) for i in range(8)]
            )
        ]
        demo = store.add_candidates(session, episode.id, [make_candidate(8, CandidateSource.DEMO)])
        store.add_verdicts(session, [VerdictCreate(demo[0].id, labelers[0], Verdict.REJECT)])
    for _ in range(25):
        with factory.begin() as session:
            history = [
                VerdictCreate(rng.choice(cands), rng.choice(labelers), rng.choice(list(Verdict)))
                for _ in range(rng.randrange(6))
            ]
            store.add_verdicts(session, history)
            changes = {
                (rng.choice(cands), rng.choice(labelers)): rng.choice(list(Verdict))
                for _ in range(rng.randrange(4))
            }
            full = store.labeling_status(session, episode.id, required=1, changes=changes)
            assert store.rejections_after(session, episode.id, changes) == (
                full.candidates,
                full.rejected,
            )


def test_verdict_target_and_a_closure_of_a_thrown_away_batch(
    factory: sessionmaker[Session], run_id: int, episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    first = candidate_ids(factory, episode_id)[0]
    with factory.begin() as session:
        target = store.verdict_target(session, first)
        assert (target.episode_id, target.run_id, target.closed) == (episode_id, run_id, False)
        assert target.source is CandidateSource.GENERATED
        assert target.episode_state is EpisodeState.AWAITING_VERDICTS
        assert store.verdict_target(session, 10**9) is None
        store.close_episode(session, episode_id, closed_by=alice)
        assert store.verdict_target(session, first).closed and store.is_closed(session, episode_id)
    # A worker that redoes the episode throws the batch away and adds a new one: the old
    # closure does not close it.
    time.sleep(0.01)
    with factory.begin() as session:
        store.delete_episode_candidates(session, episode_id)
        (fresh,) = store.add_candidates(session, episode_id, [make_candidate(0)])
    with factory.begin() as session:
        assert not store.verdict_target(session, fresh.id).closed
        assert not store.is_closed(session, episode_id)


def test_verdicts_of_other_episodes_are_not_counted(
    factory: sessionmaker[Session], run_id: int, episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    with factory.begin() as session:
        other = store.create_episode(session, run_id, 2, state=EpisodeState.AWAITING_VERDICTS)
        (cand,) = store.add_candidates(session, other.id, [make_candidate(0)])
        store.add_verdicts(session, [VerdictCreate(cand.id, alice, Verdict.ACCEPT)])
        assert store.count_verdicts(session, episode_id) == {Verdict.ACCEPT: 0, Verdict.REJECT: 0}
        assert store.effective_verdicts(session, episode_id) == {}
        assert store.count_verdicts(session, other.id)[Verdict.ACCEPT] == 1


def test_concurrent_writers_do_not_lock_each_other_out(
    factory: sessionmaker[Session], episode_id: int
) -> None:
    labelers = labeler_ids(factory, "t0", "t1")
    cands = candidate_ids(factory, episode_id)
    rows_per_thread = 50
    barrier = threading.Barrier(len(labelers))
    errors: list[BaseException] = []

    def write(labeler: int) -> None:
        try:
            barrier.wait()
            for i in range(rows_per_thread):
                # Each transaction reads (the idempotency lookup) before it writes: with a
                # deferred BEGIN two such transactions fail on the lock upgrade.
                with factory.begin() as session:
                    verdict = Verdict.ACCEPT if i % 2 else Verdict.REJECT
                    key = f"{labeler}-{i}"
                    store.add_verdicts(
                        session, [VerdictCreate(cands[i % len(cands)], labeler, verdict, 1.0, key)]
                    )
        except BaseException as error:  # reported by the main thread
            errors.append(error)

    threads = [threading.Thread(target=write, args=(labeler,)) for labeler in labelers]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    assert not any(thread.is_alive() for thread in threads)
    assert errors == []
    assert count_rows(factory, VerdictRow) == rows_per_thread * len(labelers)


# --- resume -------------------------------------------------------------------------------


def test_last_selected_episode(factory: sessionmaker[Session], run_id: int) -> None:
    with factory.begin() as session:
        assert store.last_selected_episode(session, run_id) is None
        e0 = store.create_episode(session, run_id, 0, state=EpisodeState.SELECTED)
        e1 = store.create_episode(session, run_id, 1, state=EpisodeState.TRAINING)
        assert store.last_selected_episode(session, run_id) == e0
        store.set_episode_state(session, e1.id, EpisodeState.SELECTED)
        store.create_episode(session, run_id, 2, state=EpisodeState.AWAITING_VERDICTS)
        last = store.last_selected_episode(session, run_id)
    assert last is not None and last.index == 1 and last.finished_at is not None


def test_delete_episode_candidates_removes_verdicts_and_selections(
    factory: sessionmaker[Session], run_id: int, episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    cands = candidate_ids(factory, episode_id)
    with factory.begin() as session:
        keep = store.create_episode(session, run_id, 0, state=EpisodeState.SELECTED)
        (demo,) = store.add_candidates(session, keep.id, [make_candidate(0, CandidateSource.DEMO)])
        store.record_selection(session, keep.id, [(demo.id, SelectionReason.DEMO)])
        store.add_verdicts(session, [VerdictCreate(c, alice, Verdict.ACCEPT) for c in cands])
        store.add_verdicts(session, [VerdictCreate(demo.id, alice, Verdict.ACCEPT)])
        store.record_selection(session, episode_id, [(cands[0], SelectionReason.ACCEPTED)])
    with factory.begin() as session:
        assert store.delete_episode_candidates(session, episode_id) == len(cands)
    with factory.begin() as session:
        assert store.list_candidates(session, episode_id) == []
        assert store.selected_candidates(session, episode_id) == []
        assert store.effective_verdicts(session, episode_id) == {}
        # The other episode is untouched, and the episode itself stays for the redo.
        assert [c.id for c, _ in store.selected_candidates(session, keep.id)] == [demo.id]
        assert store.get_episode_by_id(session, episode_id) is not None
    assert count_rows(factory, VerdictRow) == 1
    assert count_rows(factory, SelectionRow) == 1


# --- concurrent "look, then add" writes ---------------------------------------------------


def race(factory: sessionmaker[Session], write) -> dict:
    """``write(session)`` in two transactions: the second starts while the first, which has
    written but not committed, is open, and waits on it; then the first commits.

    On SQLite the second waits at ``BEGIN IMMEDIATE``, so it sees the first's rows; on
    PostgreSQL it looks first, sees nothing, and waits on the unique key when it inserts.

    Returns:
        ``{"value": ...}`` or ``{"error": ...}`` from the second transaction.
    """
    engine = factory.kw["bind"]
    outcome: dict = {}

    def second() -> None:
        try:
            with factory.begin() as session:
                outcome["value"] = write(session)
        except Exception as error:  # reported by the main thread
            outcome["error"] = error

    thread = threading.Thread(target=second)
    with factory.begin() as session:
        write(session)
        thread.start()
        if engine.dialect.name == "postgresql":
            with engine.connect() as watcher:
                waiting = text(
                    "SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock'"
                    " AND datname = current_database()"
                )
                deadline = time.monotonic() + 10
                while not watcher.execute(waiting).scalar() and time.monotonic() < deadline:
                    watcher.rollback()  # a transaction sees one snapshot of pg_stat_activity
                    time.sleep(0.01)
                assert time.monotonic() < deadline, "the second transaction never waited"
        else:
            time.sleep(0.3)  # the second is blocked in BEGIN IMMEDIATE (busy_timeout 10 s)
    thread.join(timeout=30)
    assert not thread.is_alive() and outcome
    return outcome


def test_a_key_stored_concurrently_is_replayed_or_retried(
    factory: sessionmaker[Session], episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    cand = candidate_ids(factory, episode_id)[0]
    verdict = VerdictCreate(cand, alice, Verdict.ACCEPT, idempotency_key="k1")
    outcome = race(factory, lambda s: store.add_verdicts(s, [verdict]))
    if factory.kw["bind"].dialect.name == "sqlite":
        (replayed,) = outcome["value"]  # writers are serialized: the key was found
    else:
        assert isinstance(outcome.get("error"), store.IdempotencyRaceError), outcome
        with factory.begin() as session:  # the retry finds the stored verdict
            (replayed,) = store.add_verdicts(session, [verdict])
    assert replayed.idempotency_key == "k1" and count_rows(factory, VerdictRow) == 1


def test_concurrent_grants_labelers_settings_and_closures_do_not_clash(
    factory: sessionmaker[Session], run_id: int, episode_id: int
) -> None:
    (alice,) = labeler_ids(factory, "alice")
    assert "error" not in race(factory, lambda s: store.grant_run(s, alice, run_id))
    with factory.begin() as session:
        assert store.granted_run_ids(session, alice) == {run_id}

    outcome = race(factory, lambda s: store.get_or_create_labeler(s, "bob", kind="human"))
    assert count_rows(factory, LabelerRow) == 2 and outcome["value"].name == "bob"

    outcome = race(factory, lambda s: store.set_labelers_per_candidate(s, run_id, 3))
    assert "error" not in outcome
    with factory.begin() as session:
        assert store.labelers_per_candidate(session, run_id) == 3

    assert "error" not in race(
        factory, lambda s: store.close_episode(s, episode_id, closed_by=alice)
    )

    outcome = race(
        factory, lambda s: store.create_labeler(s, "carol", role="labeler", token_hash="x")
    )
    assert isinstance(outcome.get("error"), store.NameTakenError), outcome
    assert count_rows(factory, LabelerRow) == 3


# --- values PostgreSQL treats differently -------------------------------------------------


def test_64_bit_ids_are_looked_up_not_refused(factory: sessionmaker[Session]) -> None:
    # PostgreSQL's INTEGER is 32-bit: a lookup of a larger id failed with "out of range".
    for big in (2**31, 2**63 - 1):
        with factory.begin() as session:
            assert store.get_run(session, big) is None
            assert store.get_candidate(session, big) is None
            assert store.verdict_target(session, big) is None
            assert store.granted_run_ids(session, big) == set()
            store.lock_episodes(session, {big})
    with factory.begin() as session:
        run = store.create_run(session, task="t", seed=2**40, config={}, artifacts_dir="a")
    with factory.begin() as session:
        assert store.get_run(session, run.id).seed == 2**40


def test_non_finite_stats_are_stored(factory: sessionmaker[Session], episode_id: int) -> None:
    stats = {"loss": math.nan, "bounds": [math.inf, -math.inf, 1.5], "n": 3}
    with factory.begin() as session:
        store.set_episode_state(session, episode_id, EpisodeState.SELECTED, stats=stats)
    with factory.begin() as session:
        stored = store.get_episode_by_id(session, episode_id).stats
    assert stored["n"] == 3 and stored["bounds"][2] == 1.5
    if factory.kw["bind"].dialect.name == "sqlite":  # SQLite keeps Python's NaN as is
        assert math.isnan(stored["loss"]) and stored["bounds"][:2] == [math.inf, -math.inf]
    else:  # JSON has no NaN: null instead of a refused row
        assert stored["loss"] is None and stored["bounds"][:2] == [None, None]
