"""Verdicts: idempotent, changeable until selection, at most half of a batch rejected."""

from __future__ import annotations

import threading

from tests.server.conftest import K, bearer, make_batch
from trainer.human_labeler import StoreLabeler
from trainer.store import effective_verdicts, set_episode_state
from trainer.types import EpisodeState, Verdict


def _verdict(client, candidate_id, verdict="accept", **kw):
    return client.post(
        "/api/verdicts", json={"candidate_id": candidate_id, "verdict": verdict, **kw}
    )


def test_a_verdict_is_stored_and_a_key_replays_it(client, batch, factory):
    c = batch.candidate_ids[0]
    first = _verdict(client, c, response_ms=1200, idempotency_key="k-1")
    assert first.status_code == 201
    again = _verdict(client, c, response_ms=1200, idempotency_key="k-1")
    assert again.status_code == 200 and again.json()["id"] == first.json()["id"]
    assert again.json()["idempotency_key"] == "k-1" and again.json()["response_ms"] == 1200
    conflict = _verdict(client, c, "reject", idempotency_key="k-1")
    assert conflict.status_code == 409
    history = client.get(f"/api/candidates/{c}/verdicts").json()
    assert len(history) == 1


def test_a_change_adds_a_row_and_the_latest_counts(client, batch, factory):
    c = batch.candidate_ids[0]
    _verdict(client, c, "reject")
    _verdict(client, c, "accept")
    history = client.get(f"/api/candidates/{c}/verdicts").json()
    assert [v["verdict"] for v in history] == ["reject", "accept"]
    with factory.begin() as session:
        given = effective_verdicts(session, batch.episode_id)
    assert list(given[c].values()) == [Verdict.ACCEPT]
    candidate = client.get(f"/api/candidates/{c}").json()
    assert candidate["my_verdict"] == "accept" and candidate["verdicts"] == {
        "accept": 1,
        "reject": 0,
    }


def test_idempotency_keys_are_per_labeler(client, batch, make_labeler):
    ada = bearer(make_labeler("ada", [batch.run_id]))
    c = batch.candidate_ids[0]
    assert _verdict(client, c, idempotency_key="same").status_code == 201
    mine = client.post(
        "/api/verdicts",
        json={"candidate_id": c, "verdict": "reject", "idempotency_key": "same"},
        headers=ada,
    )
    assert mine.status_code == 201 and mine.json()["labeler_id"] != 1


def test_a_batch_over_the_rejection_limit_is_refused_whole(client, batch):
    items = [{"candidate_id": c, "verdict": "reject"} for c in batch.candidate_ids[: K // 2 + 1]]
    response = client.post("/api/verdicts/batch", json={"verdicts": items})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert "at most 4" in detail["msg"] and "half" in detail["msg"]
    assert detail["loc"] == ["body", "verdicts", K // 2, "verdict"]
    assert client.get(f"/api/episodes/{batch.episode_id}").json()["labeling"]["rejected"] == 0
    ok = client.post("/api/verdicts/batch", json={"verdicts": items[: K // 2]})
    assert ok.status_code == 200 and len(ok.json()["verdicts"]) == K // 2
    one_more = _verdict(client, batch.candidate_ids[-1], "reject")
    assert one_more.status_code == 422
    assert one_more.json()["detail"][0]["loc"] == ["body", "verdict"]
    # Turning a rejection into an acceptance makes room again.
    assert _verdict(client, batch.candidate_ids[0], "accept").status_code == 201
    assert _verdict(client, batch.candidate_ids[-1], "reject").status_code == 201


def test_bad_verdicts_name_the_field(client, batch):
    cases = [
        ({"candidate_id": batch.candidate_ids[0], "verdict": "maybe"}, "verdict"),
        (
            {"candidate_id": batch.candidate_ids[0], "verdict": "accept", "response_ms": -1},
            "response_ms",
        ),
        ({"candidate_id": "x", "verdict": "accept"}, "candidate_id"),
        ({"verdict": "accept"}, "candidate_id"),
        ({"candidate_id": 1, "verdict": "accept", "idempotency_key": "a b"}, "idempotency_key"),
        ({"candidate_id": 1, "verdict": "accept", "extra": 1}, "extra"),
    ]
    for body, field in cases:
        response = client.post("/api/verdicts", json=body)
        assert response.status_code == 422, body
        assert response.json()["detail"][0]["loc"][-1] == field
    malformed = client.post(
        "/api/verdicts", content=b"{not json", headers={"Content-Type": "application/json"}
    )
    assert malformed.status_code == 422
    assert client.post("/api/verdicts/batch", json={"verdicts": []}).status_code == 422


def test_unknown_demo_and_closed_candidates(client, batch, factory):
    assert _verdict(client, 99_999).status_code == 404
    assert _verdict(client, batch.demo_id).status_code == 409
    with factory.begin() as session:
        set_episode_state(session, batch.episode_id, EpisodeState.SELECTED)
    late = _verdict(client, batch.candidate_ids[0])
    assert late.status_code == 409 and "selected" in late.json()["detail"]


def test_close_needs_a_verdict_then_ends_the_labeling(client, batch):
    close = f"/api/episodes/{batch.episode_id}/close"
    assert client.post(close).status_code == 409
    _verdict(client, batch.candidate_ids[0])
    closed = client.post(close)
    assert closed.status_code == 200 and closed.json()["labeling"]["closed"] is True
    assert _verdict(client, batch.candidate_ids[1]).status_code == 409
    assert client.post("/api/episodes/999/close").status_code == 404


def test_store_labeler_waits_for_every_required_verdict(client, factory, data_dir, make_labeler):
    batch = make_batch(factory, data_dir, labelers_per_candidate=2)
    ada = bearer(make_labeler("ada", [batch.run_id]))
    labeler = StoreLabeler(factory, batch.run_id, poll_s=0.01)
    done = threading.Event()
    thread = threading.Thread(target=lambda: (labeler.label(batch.episode_id, []), done.set()))
    thread.start()
    try:
        items = [{"candidate_id": c, "verdict": "accept"} for c in batch.candidate_ids]
        assert client.post("/api/verdicts/batch", json={"verdicts": items}).status_code == 200
        assert not done.wait(0.3)  # one labeler of two: not judged yet
        status = client.get(f"/api/episodes/{batch.episode_id}").json()["labeling"]
        assert status["judged"] == 0 and status["labelers_per_candidate"] == 2
        response = client.post("/api/verdicts/batch", json={"verdicts": items}, headers=ada)
        assert response.status_code == 200
        assert done.wait(5)
    finally:
        done.wait(5)
        thread.join(5)
    assert client.get(f"/api/episodes/{batch.episode_id}").json()["labeling"]["complete"]


def test_store_labeler_returns_when_an_admin_closes(client, batch, factory):
    labeler = StoreLabeler(factory, batch.run_id, poll_s=0.01)
    assert not labeler.status(batch.episode_id).closed
    _verdict(client, batch.candidate_ids[0])
    client.post(f"/api/episodes/{batch.episode_id}/close")
    labeler.label(batch.episode_id, [])  # returns at once
    assert labeler.status(batch.episode_id).closed


def test_a_closure_does_not_outlive_its_batch(client, batch, factory):
    """A worker that redoes an episode adds a new batch under the same id: it is open."""
    from trainer.store import add_candidates, delete_episode_candidates, list_candidates

    _verdict(client, batch.candidate_ids[0])
    assert client.post(f"/api/episodes/{batch.episode_id}/close").status_code == 200
    with factory.begin() as session:
        old = list_candidates(session, batch.episode_id)
        delete_episode_candidates(session, batch.episode_id)
    with factory.begin() as session:
        new = add_candidates(session, batch.episode_id, [_recreate(c) for c in old])
    labeling = client.get(f"/api/episodes/{batch.episode_id}").json()["labeling"]
    assert labeling["closed"] is False and labeling["judged"] == 0
    assert min(c.id for c in new) > max(batch.candidate_ids)  # ids are not reused
    assert _verdict(client, new[0].id).status_code == 201


def _recreate(c):
    from trainer.store import CandidateCreate

    return CandidateCreate(
        index=c.index,
        source=c.source,
        traj_path=c.traj_path,
        length=c.length,
        true_basic_cost=c.true_basic_cost,
        true_target_cost=c.true_target_cost,
    )
