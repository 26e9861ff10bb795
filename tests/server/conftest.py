"""Fixtures for the API: an app on a real store per test (a SQLite file, or the database of
``WINNOW_TEST_DATABASE_URL``), tokens, and a run whose episode 1 awaits verdicts on fake (but
well-formed) trajectories."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.auth import ensure_admin, new_token, token_hash
from server.routes.runs import new_run
from server.settings import Settings
from trainer.config import TransferConfig
from trainer.store import (
    CandidateCreate,
    add_candidates,
    create_episode,
    create_labeler,
    grant_run,
    record_selection,
    set_labelers_per_candidate,
)
from trainer.types import CandidateSource, EpisodeState, SelectionReason, Trajectory

K = 8  # candidates per batch: at most 4 rejections


@dataclass(frozen=True)
class Batch:
    run_id: int
    episode_id: int
    candidate_ids: list[int]
    demo_id: int


@pytest.fixture
def settings(data_dir, store_url):
    return Settings(
        data_dir=data_dir,
        database_url=store_url,
        worker=False,
        default_run=False,
        replay=False,
    )


@pytest.fixture
def admin_token(factory):
    token = ensure_admin(factory)
    assert token is not None
    return token


@pytest.fixture
def client(settings, admin_token):
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {admin_token}"
        yield c


def fake_trajectory(rng: np.random.Generator, steps: int = 5) -> Trajectory:
    return Trajectory(
        obs=rng.normal(size=(steps + 1, 2)),
        actions=rng.normal(size=(steps, 1)),
        qpos=rng.normal(size=(steps + 1, 1)),
        qvel=rng.normal(size=(steps + 1, 1)),
        basic_costs=rng.random(steps),
        target_costs=rng.random(steps),
        learned_costs=rng.random(steps),
    )


def make_batch(factory, data_dir, *, labelers_per_candidate: int = 1, clips: bool = True) -> Batch:
    """A run with B_0 (one demo) and episode 1 awaiting verdicts on K candidates."""
    config = TransferConfig(task="mountaincar-two-peaks", budget="smoke", render=False)
    run = new_run(factory, config, data_dir=data_dir, labelers_per_candidate=labelers_per_candidate)
    artifacts = data_dir / run.artifacts_dir
    rng = np.random.default_rng(0)

    def creates(episode: int, n: int, source: CandidateSource) -> list[CandidateCreate]:
        out = []
        folder = artifacts / "episodes" / str(episode)
        (folder / "trajectories").mkdir(parents=True)
        (folder / "clips").mkdir()
        for i in range(n):
            traj = fake_trajectory(rng)
            rel = f"episodes/{episode}/trajectories/{i:04d}.npz"
            traj.save(str(artifacts / rel))
            clip = poster = None
            if clips and source is CandidateSource.GENERATED:
                clip, poster = (
                    f"episodes/{episode}/clips/{i:04d}.mp4",
                    f"episodes/{episode}/clips/{i:04d}.jpg",
                )
                (artifacts / clip).write_bytes(bytes(range(256)) * 40)
                (artifacts / poster).write_bytes(b"\xff\xd8" + b"x" * 600)
            out.append(
                CandidateCreate(
                    index=i,
                    source=source,
                    traj_path=rel,
                    length=traj.length,
                    true_basic_cost=traj.basic_cost,
                    true_target_cost=traj.target_cost,
                    learned_cost=float(traj.learned_costs.sum()),
                    clip_path=clip,
                    poster_path=poster,
                )
            )
        return out

    with factory.begin() as session:
        zero = create_episode(session, run.id, 0, state=EpisodeState.SELECTED)
        demos = add_candidates(session, zero.id, creates(0, 1, CandidateSource.DEMO))
        record_selection(session, zero.id, [(demos[0].id, SelectionReason.DEMO)])
        one = create_episode(session, run.id, 1, state=EpisodeState.AWAITING_VERDICTS)
        records = add_candidates(session, one.id, creates(1, K, CandidateSource.GENERATED))
        set_labelers_per_candidate(session, run.id, labelers_per_candidate)
    return Batch(run.id, one.id, [r.id for r in records], demos[0].id)


@pytest.fixture
def batch(factory, data_dir, client):
    return make_batch(factory, data_dir)


@pytest.fixture
def make_labeler(factory):
    """``make_labeler(name, run_ids)`` -> token of a new labeler granted those runs."""

    def make(name: str, run_ids: list[int] = ()) -> str:
        token = new_token()
        with factory.begin() as session:
            labeler = create_labeler(session, name, role="labeler", token_hash=token_hash(token))
            for run_id in run_ids:
                grant_run(session, labeler.id, run_id)
        return token

    return make


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}
