"""Runs, episodes, candidates, clip files, per-step data, export and the body limit."""

from __future__ import annotations

import csv
import io
import json

import numpy as np

from tests.server.conftest import K
from trainer.store import list_runs
from trainer.types import RunState


def test_create_run_then_pause_resume_stop(client, factory):
    created = client.post(
        "/api/runs",
        json={"task": "mountaincar-two-peaks", "budget": "smoke", "render": False, "seed": 3},
    )
    assert created.status_code == 201
    run = created.json()
    assert run["state"] == "created" and run["config"]["seed"] == 3
    assert run["config"]["render"] is False and run["labelers_per_candidate"] == 1
    with factory.begin() as session:
        assert [r.state for r in list_runs(session)] == [RunState.CREATED]
    rid = run["id"]
    assert client.post(f"/api/runs/{rid}/pause").json()["state"] == "paused"
    assert client.post(f"/api/runs/{rid}/pause").status_code == 409
    assert client.post(f"/api/runs/{rid}/resume").json()["state"] == "running"
    assert client.post(f"/api/runs/{rid}/stop").json()["state"] == "stopped"
    refused = client.post(f"/api/runs/{rid}/resume")
    assert refused.status_code == 409 and "stopped" in refused.json()["detail"]
    assert client.post("/api/runs/999/stop").status_code == 404
    assert client.get("/api/runs/999").status_code == 404


def test_create_run_validates_fields(client):
    cases = [
        ({"task": "no-such-task"}, "task"),
        ({"task": "hopper"}, "task"),
        ({"task": "mountaincar-two-peaks", "budget": "huge"}, "budget"),
        ({"task": "mountaincar-two-peaks", "beta": 2}, "beta"),
        ({"task": "mountaincar-two-peaks", "labelers_per_candidate": 0}, "labelers_per_candidate"),
        ({"task": "mountaincar-two-peaks", "emulator": {"temperature": -1}}, "temperature"),
        ({}, "task"),
    ]
    for body, field in cases:
        response = client.post("/api/runs", json=body)
        assert response.status_code == 422, body
        assert response.json()["detail"][0]["loc"][-1] == field, response.json()
    assert "known tasks" in client.post("/api/runs", json={"task": "x"}).json()["detail"][0]["msg"]
    refused = client.post("/api/runs", json={"task": "hopper"}).json()["detail"][0]["msg"]
    assert "distribution learning only" in refused and "reacher-two-targets" in refused


def test_episodes_and_candidates(client, batch):
    episodes = client.get(f"/api/runs/{batch.run_id}/episodes").json()
    assert [(e["index"], e["state"]) for e in episodes] == [
        (0, "selected"),
        (1, "awaiting_verdicts"),
    ]
    labeling = episodes[1]["labeling"]
    assert labeling == {
        "candidates": K,
        "judged": 0,
        "accepted": 0,
        "rejected": 0,
        "max_rejections": K // 2,
        "labelers_per_candidate": 1,
        "closed": False,
        "complete": False,
    }
    run = client.get(f"/api/runs/{batch.run_id}").json()
    assert run["current_episode"] == {"index": 1, "state": "awaiting_verdicts"}
    candidates = client.get(f"/api/episodes/{batch.episode_id}/candidates").json()
    assert [c["id"] for c in candidates] == batch.candidate_ids
    first = candidates[0]
    assert first["clip_url"] == f"/api/candidates/{first['id']}/clip.mp4"
    assert first["my_verdict"] is None and first["judged"] is False
    assert client.get("/api/episodes/999").status_code == 404
    assert client.get("/api/episodes/999/candidates").status_code == 404
    assert client.get("/api/runs/999/episodes").status_code == 404
    assert client.get("/api/candidates/999").status_code == 404


def test_clip_supports_range_requests(client, batch):
    url = f"/api/candidates/{batch.candidate_ids[0]}/clip.mp4"
    whole = client.get(url)
    assert whole.status_code == 200 and whole.headers["content-type"] == "video/mp4"
    assert whole.headers["accept-ranges"] == "bytes"
    part = client.get(url, headers={"Range": "bytes=100-199"})
    assert part.status_code == 206
    assert part.content == whole.content[100:200]
    assert part.headers["content-range"] == f"bytes 100-199/{len(whole.content)}"
    poster = client.get(f"/api/candidates/{batch.candidate_ids[0]}/poster.jpg")
    assert poster.status_code == 200 and poster.content.startswith(b"\xff\xd8")
    assert client.get(f"/api/candidates/{batch.demo_id}/clip.mp4").status_code == 404


def test_steps_have_the_arrays_but_no_true_costs(client, batch, data_dir):
    body = client.get(f"/api/candidates/{batch.candidate_ids[0]}/steps").json()
    assert body["length"] == 5 and len(body["obs"]) == 6 and len(body["actions"]) == 5
    assert len(body["qpos"]) == 6 and len(body["learned_costs"]) == 5 and body["dt"] > 0
    assert not {"basic_costs", "target_costs"} & set(body)


def test_export_candidates_verdicts_and_trajectories(client, batch):
    c = batch.candidate_ids
    client.post("/api/verdicts", json={"candidate_id": c[0], "verdict": "reject"})
    client.post("/api/verdicts", json={"candidate_id": c[0], "verdict": "accept", "response_ms": 5})
    client.post("/api/verdicts", json={"candidate_id": c[1], "verdict": "reject"})
    lines = client.get(f"/api/runs/{batch.run_id}/export/verdicts.jsonl")
    assert lines.headers["content-type"].startswith("application/x-ndjson")
    rows = [json.loads(line) for line in lines.text.splitlines()]
    assert [(r["candidate_id"], r["verdict"]) for r in rows] == [
        (c[0], "reject"),
        (c[0], "accept"),
        (c[1], "reject"),
    ]
    assert rows[1]["response_ms"] == 5 and rows[0]["labeler"] == "admin"
    table = client.get(f"/api/runs/{batch.run_id}/export/candidates.csv")
    assert table.headers["content-type"].startswith("text/csv")
    records = list(csv.DictReader(io.StringIO(table.text)))
    assert len(records) == 1 + K  # the demo and the batch
    by_id = {int(r["candidate_id"]): r for r in records}
    assert by_id[c[0]]["verdict"] == "accept" and by_id[c[1]]["verdict"] == "reject"
    assert by_id[batch.demo_id]["selection"] == "demo" and float(by_id[c[0]]["true_target_cost"])
    assert client.get(f"/api/runs/{batch.run_id}/export/verdicts.xml").status_code == 422
    assert client.get("/api/runs/999/export/verdicts.csv").status_code == 404
    npz = client.get(f"/api/candidates/{c[0]}/trajectory.npz")
    with np.load(io.BytesIO(npz.content)) as data:
        assert data["target_costs"].shape == (5,) and data["qpos"].shape == (6, 1)


def test_oversize_bodies_get_413_declared_or_streamed(client, batch):
    big = b'{"verdicts": [' + b" " * (1 << 20) + b"]}"
    declared = client.post(
        "/api/verdicts/batch", content=big, headers={"Content-Type": "application/json"}
    )
    assert declared.status_code == 413

    def chunks():
        for _ in range(20):
            yield b" " * 65536

    streamed = client.post(
        "/api/verdicts/batch", content=chunks(), headers={"Content-Type": "application/json"}
    )
    assert streamed.status_code == 413
    assert client.get("/api/health").status_code == 200
