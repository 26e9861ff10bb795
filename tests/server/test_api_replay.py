"""The replay link: the app starts the viser replay and hands out links to visible candidates."""

from __future__ import annotations

import socket

import httpx
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings
from tests.server.conftest import make_batch


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replay_link_for_visible_candidates(data_dir, store_url, factory, admin_token):
    batch = make_batch(factory, data_dir)
    port = _free_port()
    settings = Settings(
        data_dir=data_dir,
        database_url=store_url,
        worker=False,
        default_run=False,
        replay_port=port,
    )
    with TestClient(create_app(settings)) as client:
        client.headers["Authorization"] = f"Bearer {admin_token}"
        ids = batch.candidate_ids[:2]
        response = client.get("/api/replay", params={"candidates": ",".join(map(str, ids))})
        assert response.status_code == 200, response.text
        link = response.json()
        assert link["candidate_ids"] == ids
        assert link["url"].startswith("http://127.0.0.1:")
        assert f"/candidates/{ids[0]},{ids[1]}" in link["url"]
        page = httpx.get(link["url"].split("?")[0], timeout=10)  # the viser page is up
        assert page.status_code == 200
        assert client.get("/api/replay", params={"candidates": "999999"}).status_code == 404
        assert client.get("/api/replay", params={"candidates": "1;rm"}).status_code == 422
        anonymous = client.get(
            "/api/replay", params={"candidates": str(ids[0])}, headers={"Authorization": ""}
        )
        assert anonymous.status_code == 401
    # the replay stops with the app
    try:
        httpx.get(link["url"].split("?")[0], timeout=2)
        reachable = True
    except httpx.TransportError:
        reachable = False
    assert not reachable
