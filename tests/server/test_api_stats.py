"""The task list and a run's labeling statistics: counts, median response times and
agreement between labelers, checked against hand counts."""

from __future__ import annotations

import json

from tests.server.conftest import bearer
from trainer.experts import SHIPPED


def _give(client, token, candidate_id, verdict, response_ms=None):
    body = {"candidate_id": candidate_id, "verdict": verdict, "response_ms": response_ms}
    response = client.post("/api/verdicts", json=body, headers=bearer(token))
    assert response.status_code == 201, response.text


def test_tasks_list_the_registry_with_references_for_admins_only(client, make_labeler):
    tasks = {t["name"]: t for t in client.get("/api/tasks").json()}
    assert {"mountaincar-two-peaks", "reacher-two-targets"} <= tasks.keys()
    assert "hopper" not in tasks  # no target task: POST /api/runs refuses it
    shipped = json.loads((SHIPPED / "reacher-two-targets" / "experts.json").read_text())
    reacher = tasks["reacher-two-targets"]
    assert reacher["demos"] is True and reacher["description"]
    assert reacher["references"] == {
        "basic_expert": shipped["basic_target_cost"],
        "oracle": shipped["oracle_target_cost"],
    }
    ada = make_labeler("ada")
    seen = client.get("/api/tasks", headers=bearer(ada)).json()
    assert {t["name"] for t in seen} == tasks.keys()
    assert all(t["references"] is None for t in seen)  # true costs are for admins


def test_run_stats_count_time_and_agreement(client, batch, admin_token, make_labeler):
    ada = make_labeler("ada", [batch.run_id])
    bob = make_labeler("bob", [batch.run_id])
    c = batch.candidate_ids
    # admin: accepts 0-3 (times 100, 300, 200, 400); ada: 0-2 accepted, 3 rejected, then
    # changes 0 to reject (her latest counts); bob judges nothing admin or ada did but 5.
    for i, ms in zip(range(4), (100, 300, 200, 400), strict=True):
        _give(client, admin_token, c[i], "accept", ms)
    for i, verdict in ((0, "accept"), (1, "accept"), (2, "accept"), (3, "reject")):
        _give(client, ada, c[i], verdict, 1000)
    _give(client, ada, c[0], "reject", 3000)
    _give(client, bob, c[5], "reject")
    _give(client, bob, c[1], "accept", 50)

    stats = client.get(f"/api/runs/{batch.run_id}/stats").json()
    assert stats["run_id"] == batch.run_id and stats["task"] == "mountaincar-two-peaks"
    shipped = json.loads((SHIPPED / "mountaincar-two-peaks" / "experts.json").read_text())
    assert stats["references"]["oracle"] == shipped["oracle_target_cost"]
    by_name = {lab["name"]: lab for lab in stats["labelers"]}
    admin = by_name["admin"]
    assert (admin["candidates"], admin["accepted"], admin["rejected"]) == (4, 4, 0)
    assert admin["judgements"] == 4 and admin["median_response_ms"] == 250.0
    assert (by_name["ada"]["candidates"], by_name["ada"]["judgements"]) == (4, 5)
    assert (by_name["ada"]["accepted"], by_name["ada"]["rejected"]) == (2, 2)
    assert by_name["ada"]["median_response_ms"] == 1000.0
    assert by_name["bob"]["median_response_ms"] == 50.0  # the untimed one is left out
    ids = {name: lab["labeler_id"] for name, lab in by_name.items()}
    pairs = {(p["labeler_a"], p["labeler_b"]): p for p in stats["agreement"]}
    assert len(pairs) == 3
    # admin-ada: joint 0-3, agree on 1 and 2; admin-bob: joint 1, agree; ada-bob: joint 1, agree.
    admin_ada = pairs[tuple(sorted((ids["admin"], ids["ada"])))]
    assert (admin_ada["joint"], admin_ada["agreed"], admin_ada["fraction"]) == (4, 2, 0.5)
    admin_bob = pairs[tuple(sorted((ids["admin"], ids["bob"])))]
    assert (admin_bob["joint"], admin_bob["agreed"], admin_bob["fraction"]) == (1, 1, 1.0)
    assert stats["overall_agreement"] == 4 / 6


def test_run_stats_without_verdicts_and_with_one_labeler(client, batch, admin_token):
    empty = client.get(f"/api/runs/{batch.run_id}/stats").json()
    assert empty["labelers"] == [] and empty["agreement"] == []
    assert empty["overall_agreement"] is None
    _give(client, admin_token, batch.candidate_ids[0], "reject")
    alone = client.get(f"/api/runs/{batch.run_id}/stats").json()
    assert [lab["rejected"] for lab in alone["labelers"]] == [1]
    assert alone["labelers"][0]["median_response_ms"] is None
    assert alone["agreement"] == [] and alone["overall_agreement"] is None


def test_run_stats_are_for_admins_and_bad_ids_are_refused(client, batch, make_labeler):
    ada = make_labeler("ada", [batch.run_id])
    forbidden = client.get(f"/api/runs/{batch.run_id}/stats", headers=bearer(ada))
    assert forbidden.status_code == 403 and "admin" in forbidden.json()["detail"]
    missing = client.get("/api/runs/999/stats")
    assert missing.status_code == 404 and missing.json()["detail"] == "no run with id 999"
    assert client.get("/api/runs/0/stats").status_code == 422
    assert client.get("/api/runs/abc/stats").status_code == 422
    anonymous = client.get("/api/tasks", headers={"Authorization": "Bearer nope"})
    assert anonymous.status_code == 401
