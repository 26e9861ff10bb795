"""Hostile input: huge bodies, NaN and Inf, huge numbers and arrays, path traversal and
symlinks against the file routes, unknown ids. Every one gets a 4xx with a message and leaves
the store as it was; none gets a 5xx or a file from outside the data folder."""

from __future__ import annotations

import json
import os

import httpx
import pytest

from tests.loadgen import MIB, ServerProcess, chunks, declared_body, prepare_store
from tests.server.conftest import bearer
from tests.server.test_auth_matrix import World, snapshot
from tests.server.test_auth_matrix import world as world  # the fixture, shared

URL = os.environ.get("WINNOW_TEST_DATABASE_URL")


@pytest.mark.slow
def test_bodies_of_1_mib_to_1_gib_get_413_and_the_server_does_not_grow(tmp_path):
    if URL:
        pytest.skip("runs its own server on SQLite")
    data_dir = tmp_path / "data"
    fixture = prepare_store(data_dir, clients=1, candidates=4)
    token = fixture.tokens[0]
    headers = {**bearer(token), "Content-Type": "application/json"}
    with ServerProcess(data_dir, log=tmp_path / "server.log") as server:
        http = httpx.Client(base_url=server.base_url, headers=headers, timeout=60)
        first = {"candidate_id": fixture.candidate_ids[0], "verdict": "accept"}
        assert http.post("/api/verdicts", json=first).status_code == 201
        before = server.rss_mib()
        for size in (MIB + 1, 64 * MIB, 1024 * MIB):
            for route in ("/api/verdicts", "/api/verdicts/batch", "/api/runs"):
                # Declared: refused from the headers alone, the body never read.
                code, answer = declared_body(server.port, route, token, size)
                assert code == 413 and b"over" in answer, (size, route, answer[:300])
                # Streamed (chunked, no length): counted as it arrives, refused past 1 MiB.
                try:
                    streamed = http.post(route, content=chunks(size))
                    assert streamed.status_code == 413, (size, route, streamed.text)
                    assert "over" in streamed.json()["detail"]
                except httpx.TransportError:
                    pass  # the server closed the connection mid-upload, after its 413
        grown = server.rss_mib() - before
        assert http.get("/api/health").status_code == 200
        assert http.get("/api/me").json()["name"] == "load-0"
    assert grown < 32, f"the server grew by {grown:.0f} MiB"


def post_raw(world: World, url: str, text: str, who: str = "admin") -> httpx.Response:
    return world.client.post(
        url,
        content=text.encode(),
        headers={**world.credentials[who]["headers"], "Content-Type": "application/json"},
    )


@pytest.mark.parametrize(
    ("url", "body"),
    [
        ("/api/verdicts", '{"candidate_id": %(c)d, "verdict": "accept", "response_ms": NaN}'),
        ("/api/verdicts", '{"candidate_id": %(c)d, "verdict": "accept", "response_ms": Infinity}'),
        ("/api/verdicts", '{"candidate_id": %(c)d, "verdict": "accept", "response_ms": -1e400}'),
        ("/api/verdicts", '{"candidate_id": 1e400, "verdict": "accept"}'),
        ("/api/verdicts", '{"candidate_id": 99999999999999999999999999999, "verdict": "accept"}'),
        (
            "/api/verdicts",
            '{"candidate_id": %(c)d, "verdict": "accept", "idempotency_key": "%(k)s"}',
        ),
        ("/api/verdicts", '{"candidate_id": %(c)d, "verdict": "maybe"}'),
        ("/api/verdicts", '{"candidate_id": [%(c)d], "verdict": "accept"}'),
        ("/api/verdicts", "[" * 5000 + "]" * 5000),
        ("/api/verdicts/batch", '{"verdicts": [%(many)s]}'),
        ("/api/verdicts/batch", '{"verdicts": []}'),
        ("/api/runs", '{"task": "mountaincar-two-peaks", "beta": NaN}'),
        ("/api/runs", '{"task": "mountaincar-two-peaks", "emulator": {"temperature": Infinity}}'),
        ("/api/runs", '{"task": "mountaincar-two-peaks", "seed": 1e400}'),
        ("/api/runs", '{"task": "../../etc/passwd"}'),
        ("/api/runs", '{"task": "mountaincar-two-peaks", "budget": "%(k)s"}'),
        ("/api/labelers", '{"name": "%(k)s", "run_ids": []}'),
        ("/api/labelers", '{"name": "x", "run_ids": [%(many_ids)s]}'),
    ],
    ids=lambda v: v[:40] if isinstance(v, str) else v,
)
def test_bad_numbers_and_huge_values_get_422_and_change_nothing(world, url, body):
    candidate = world.values["candidate_id"]
    text = body % {
        "c": candidate,
        "k": "k" * 100_000,
        "many": ",".join(
            f'{{"candidate_id": {candidate}, "verdict": "accept"}}' for _ in range(5000)
        ),
        "many_ids": ",".join("1" for _ in range(100_000)),
    }
    before = snapshot(world)
    response = post_raw(world, url, text)
    assert response.status_code in (400, 413, 422), (response.status_code, response.text[:300])
    assert response.json()["detail"], response.text[:300]
    assert snapshot(world) == before


TRAVERSALS = [
    "/static/../server/app.py",
    "/static/%2e%2e/server/app.py",
    "/static/..%2fserver%2fapp.py",
    "/static/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
    "/static//etc/passwd",
    "/static/..\\server\\app.py",
    "/api/candidates/1/../../../winnow.db",
    "/api/candidates/%2e%2e%2fwinnow.db/clip.mp4",
    "/api/candidates/1%2f..%2f..%2fwinnow.db/poster.jpg",
    "/api/runs/1/export/candidates.%2e%2e%2fwinnow.db",
    "/api/runs/1/export/..%2f..%2fwinnow.db",
    "/api/candidates/1/trajectory.npz/../../../../winnow.db",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_path_traversal_gets_404_or_422_and_no_file(world, path):
    response = world.client.get(path, headers=world.credentials["admin"]["headers"])
    assert response.status_code in (404, 422), (path, response.status_code)
    assert b"SQLite format" not in response.content and b"create_app" not in response.content
    assert b"root:" not in response.content


def test_symlinks_out_of_the_artifacts_are_refused(world, tmp_path):
    """A clip, poster or trajectory path that resolves outside the run's folder gets 404."""
    secret = tmp_path / "secret.txt"
    secret.write_text("not for labelers")
    client = world.client
    # The fixture's files sit under runs/<task>-<id>/episodes/1/...: swap them for symlinks.
    swapped = 0
    for folder in world.data_dir.rglob("episodes/1"):
        for path in list(folder.rglob("*")):
            if path.is_file():
                path.unlink()
                path.symlink_to(secret)
                swapped += 1
    assert swapped
    for route in ("clip.mp4", "poster.jpg", "trajectory.npz", "steps"):
        for who in ("admin", "labeler A"):
            response = client.get(
                f"/api/candidates/{world.values['candidate_id']}/{route}",
                **world.credentials[who],
            )
            assert response.status_code in (403, 404), (route, who, response.status_code)
            assert b"not for labelers" not in response.content


def test_a_symlink_in_the_static_folder_is_not_followed_out(tmp_path):
    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from server.pages import add_pages

    frontend = tmp_path / "frontend"
    frontend.mkdir()
    (frontend / "index.html").write_text("<!doctype html><title>x</title>")
    (tmp_path / "secret.txt").write_text("not for anyone")
    (frontend / "leak.txt").symlink_to(tmp_path / "secret.txt")
    app = FastAPI()
    add_pages(app, frontend)
    with TestClient(app) as client:
        response = client.get("/static/leak.txt")
    assert response.status_code == 404
    assert b"not for anyone" not in response.content


def unknown(path: str) -> str:
    return path.format(
        run_id=987654,
        episode_id=987654,
        candidate_id=987654,
        labeler_id=987654,
        fmt="jsonl",
        path="nothing.js",
    )


def test_unknown_ids_get_404_and_change_nothing(world):
    from tests.server.test_auth_matrix import ROUTES, request_for

    client, admin = world.client, world.credentials["admin"]["headers"]
    for (method, path), _ in sorted(ROUTES.items()):
        if "{" not in path and method == "GET":
            continue
        request = request_for(method, path, world)
        request["url"] = unknown(path)
        if request["json"] and "candidate_id" in json.dumps(request["json"]):
            request["json"] = json.loads(
                json.dumps(request["json"]).replace(str(world.values["candidate_id"]), "987654")
            )
        if request["params"]:
            request["params"] = {"candidates": "987654"}
        if request["json"] and "run_ids" in request["json"]:
            request["json"]["run_ids"] = [987654]
        if "{" not in path and not any(
            k in json.dumps(request["json"] or {}) + json.dumps(request["params"])
            for k in ("987654",)
        ):
            continue  # nothing of this route names an id
        before = snapshot(world)
        response = client.request(**request, headers=admin)
        assert response.status_code == 404, (method, path, response.status_code, response.text)
        assert (
            "987654" in response.text or "Not Found" in response.text or path.startswith("/static")
        )
        assert snapshot(world) == before, (method, path)
