"""Tokens, roles, grants, the sign-in link, CORS and the protected docs."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import MetaData, select

from tests.server.conftest import bearer


def test_health_needs_no_token_and_everything_else_does(client, batch):
    anonymous = TestClient(client.app)
    assert anonymous.get("/api/health").json() == {"status": "ok"}
    for path in ("/api/runs", f"/api/episodes/{batch.episode_id}", "/api/me", "/openapi.json"):
        response = anonymous.get(path)
        assert response.status_code == 401, path
        assert response.headers["www-authenticate"] == "Bearer"
    assert anonymous.get("/api/runs", headers=bearer("not-a-token")).status_code == 401


def test_token_link_sets_a_cookie_that_signs_in(client, admin_token):
    browser = TestClient(client.app)
    response = browser.get(f"/?token={admin_token}", follow_redirects=False)
    assert response.status_code == 303 and response.headers["location"] == "/"
    cookie = response.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=strict" in cookie
    assert browser.get("/api/me").json()["role"] == "admin"
    page = browser.get("/")
    assert page.status_code == 200 and "/docs" in page.text
    assert TestClient(client.app).get("/?token=wrong", follow_redirects=False).status_code == 401


def test_tokens_are_stored_hashed(client, admin_token, factory, make_labeler):
    labeler = make_labeler("ada")
    tables = MetaData()
    with factory.kw["bind"].connect() as conn:
        tables.reflect(conn)  # every table in the store, not only the models'
        dump = "\n".join(repr(conn.execute(select(t)).all()) for t in tables.sorted_tables)
    assert "ada" in dump  # the dump does hold the rows
    assert admin_token not in dump and labeler not in dump


def test_labeler_sees_only_granted_runs_and_no_true_costs(
    client, batch, factory, data_dir, make_labeler
):
    from tests.server.conftest import make_batch

    other = make_batch(factory, data_dir)
    ada = bearer(make_labeler("ada", [batch.run_id]))
    assert [r["id"] for r in client.get("/api/runs", headers=ada).json()] == [batch.run_id]
    assert client.get(f"/api/runs/{other.run_id}", headers=ada).status_code == 404
    assert (
        client.get(f"/api/episodes/{other.episode_id}/candidates", headers=ada).status_code == 404
    )
    hidden = client.post(
        "/api/verdicts",
        json={"candidate_id": other.candidate_ids[0], "verdict": "accept"},
        headers=ada,
    )
    assert hidden.status_code == 404
    candidates = client.get(f"/api/episodes/{batch.episode_id}/candidates", headers=ada).json()
    assert all(c["true_target_cost"] is None and c["trajectory_url"] is None for c in candidates)
    episode = client.get(f"/api/episodes/{batch.episode_id}", headers=ada).json()
    assert episode["stats"] is None
    as_admin = client.get(f"/api/episodes/{batch.episode_id}/candidates").json()
    assert all(c["true_target_cost"] is not None for c in as_admin)


def test_admin_only_routes_refuse_labelers(client, batch, make_labeler):
    ada = bearer(make_labeler("ada", [batch.run_id]))
    forbidden = [
        ("post", "/api/runs", {"task": "mountaincar-two-peaks"}),
        ("post", f"/api/runs/{batch.run_id}/pause", None),
        ("post", f"/api/episodes/{batch.episode_id}/close", None),
        ("get", "/api/labelers", None),
        ("post", "/api/labelers", {"name": "eve"}),
        ("get", f"/api/runs/{batch.run_id}/export/verdicts.csv", None),
        ("get", f"/api/candidates/{batch.candidate_ids[0]}/trajectory.npz", None),
    ]
    for method, path, body in forbidden:
        response = client.request(method, path, json=body, headers=ada)
        assert response.status_code == 403, path


def test_admin_creates_grants_rotates_and_revokes_labelers(client, batch):
    created = client.post("/api/labelers", json={"name": "ada", "run_ids": [batch.run_id]})
    assert created.status_code == 201
    body = created.json()
    assert body["run_ids"] == [batch.run_id] and body["login_url"].endswith(body["token"])
    ada = bearer(body["token"])
    assert client.get("/api/me", headers=ada).json()["run_ids"] == [batch.run_id]
    assert client.post("/api/labelers", json={"name": "ada"}).status_code == 409

    labeler_id = body["id"]
    assert client.delete(f"/api/labelers/{labeler_id}/runs/{batch.run_id}").json()["run_ids"] == []
    assert client.get(f"/api/runs/{batch.run_id}", headers=ada).status_code == 404
    assert client.put(f"/api/labelers/{labeler_id}/runs/{batch.run_id}").status_code == 200
    assert client.get(f"/api/runs/{batch.run_id}", headers=ada).status_code == 200

    rotated = client.post(f"/api/labelers/{labeler_id}/token").json()
    assert client.get("/api/me", headers=ada).status_code == 401
    new = bearer(rotated["token"])
    assert client.get("/api/me", headers=new).status_code == 200
    revoked = client.delete(f"/api/labelers/{labeler_id}/token").json()
    assert revoked["revoked_at"] is not None
    assert client.get("/api/me", headers=new).status_code == 401
    assert client.delete("/api/labelers/999/token").status_code == 404
    assert client.post("/api/labelers", json={"name": "x", "run_ids": [999]}).status_code == 404


def test_cors_is_closed_by_default(client):
    response = client.options(
        "/api/runs",
        headers={"Origin": "https://evil.example", "Access-Control-Request-Method": "GET"},
    )
    assert "access-control-allow-origin" not in response.headers


def test_openapi_is_complete_with_examples(client):
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    for path in (
        "/api/runs",
        "/api/runs/{run_id}/pause",
        "/api/episodes/{episode_id}/candidates",
        "/api/candidates/{candidate_id}/clip.mp4",
        "/api/verdicts",
        "/api/verdicts/batch",
        "/api/labelers",
        "/api/runs/{run_id}/export/candidates.{fmt}",
    ):
        assert path in paths, path
    schemas = spec["components"]["schemas"]
    for name in ("VerdictCreate", "VerdictBatchCreate", "RunCreate", "LabelerCreate"):
        assert schemas[name].get("examples"), name
    assert "HTTPBearer" in spec["components"]["securitySchemes"]
    assert client.get("/docs").status_code == 200


def test_winnow_token_mints_a_new_admin_link(
    data_dir, store_url, factory, admin_token, capsys, monkeypatch
):
    from server.auth import authenticate
    from server.cli import main

    if store_url is not None:  # `winnow token` finds a database other than SQLite this way
        monkeypatch.setenv("WINNOW_DATABASE_URL", store_url)

    assert main(["token", "--admin", "--data-dir", str(data_dir), "--port", "8123"]) == 0
    link = capsys.readouterr().out.strip()
    assert link.startswith("http://127.0.0.1:8123/?token=")
    with factory.begin() as session:
        assert authenticate(session, link.split("token=")[1]).role == "admin"
        assert authenticate(session, admin_token) is None  # the old link stops working
