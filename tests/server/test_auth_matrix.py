"""Who may do what, table-driven: every route and method of the app against anonymous, a
revoked token, a labeler of run A, a labeler of run B (by header and by cookie) and an admin.

Each route is tried on a fresh store holding runs A and B, with ids of run A's objects; the
principals go from least to most privileged, and every refused request (401, 403, 404) must
leave the store's rows and the data folder's files exactly as they were. A route the table
does not classify fails the test, so a new route cannot slip past it.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from sqlalchemy import select
from starlette.routing import Mount, WebSocketRoute

from server.app import create_app
from server.auth import COOKIE_NAME
from server.settings import Settings
from tests.server.conftest import bearer, make_batch
from trainer.store.models import Base

PUBLIC, ANY, RUN, ADMIN = "public", "any signed-in", "run A's", "admin"

# (method, path) -> who may use it. RUN: a labeler granted the run, and admins.
ROUTES: dict[tuple[str, str], str] = {
    ("GET", "/api/health"): PUBLIC,
    ("GET", "/api/me"): ANY,
    ("GET", "/api/tasks"): ANY,
    ("GET", "/api/runs"): ANY,  # filtered: checked below
    ("POST", "/api/runs"): ADMIN,
    ("GET", "/api/runs/{run_id}"): RUN,
    ("POST", "/api/runs/{run_id}/pause"): ADMIN,
    ("POST", "/api/runs/{run_id}/resume"): ADMIN,
    ("POST", "/api/runs/{run_id}/stop"): ADMIN,
    ("GET", "/api/runs/{run_id}/episodes"): RUN,
    ("GET", "/api/runs/{run_id}/stats"): ADMIN,
    ("GET", "/api/runs/{run_id}/export/candidates.{fmt}"): ADMIN,
    ("GET", "/api/runs/{run_id}/export/verdicts.{fmt}"): ADMIN,
    ("GET", "/api/episodes/{episode_id}"): RUN,
    ("POST", "/api/episodes/{episode_id}/close"): ADMIN,
    ("GET", "/api/episodes/{episode_id}/candidates"): RUN,
    ("GET", "/api/candidates/{candidate_id}"): RUN,
    ("GET", "/api/candidates/{candidate_id}/verdicts"): RUN,
    ("GET", "/api/candidates/{candidate_id}/clip.mp4"): RUN,
    ("GET", "/api/candidates/{candidate_id}/poster.jpg"): RUN,
    ("GET", "/api/candidates/{candidate_id}/steps"): RUN,
    ("GET", "/api/candidates/{candidate_id}/trajectory.npz"): ADMIN,
    ("POST", "/api/verdicts"): RUN,
    ("POST", "/api/verdicts/batch"): RUN,
    ("GET", "/api/replay"): RUN,
    ("GET", "/api/labelers"): ADMIN,
    ("POST", "/api/labelers"): ADMIN,
    ("GET", "/api/labelers/{labeler_id}"): ADMIN,
    ("POST", "/api/labelers/{labeler_id}/token"): ADMIN,
    ("DELETE", "/api/labelers/{labeler_id}/token"): ADMIN,
    ("PUT", "/api/labelers/{labeler_id}/runs/{run_id}"): ADMIN,
    ("DELETE", "/api/labelers/{labeler_id}/runs/{run_id}"): ADMIN,
    # Pages: the sign-in form (401 with a form) for strangers, the app for everyone else.
    ("GET", "/"): ANY,
    ("POST", "/signout"): PUBLIC,
    ("GET", "/openapi.json"): ANY,
    ("GET", "/docs"): ANY,
    ("GET", "/static/{path}"): PUBLIC,  # the page's own code and styles, no data
}

PRINCIPALS = ["anonymous", "revoked", "labeler B", "labeler B (cookie)", "labeler A", "admin"]
REPORT = os.environ.get("WINNOW_AUTH_MATRIX_REPORT")  # a markdown file for the statuses seen
seen_statuses: dict[tuple[str, str], dict[str, int]] = {}


def expected(kind: str, principal: str) -> int | None:
    """The status a principal must get; None: let in (2xx, 3xx for pages, or a 409)."""
    if kind == PUBLIC or principal == "admin":
        return None
    if principal in ("anonymous", "revoked"):
        return 401
    if kind == ADMIN:
        return 403
    if kind == RUN and principal.startswith("labeler B"):
        return 404
    return None


@dataclass
class World:
    client: TestClient
    credentials: dict[str, dict]  # principal -> {"headers": ..., "cookies": ...}
    values: dict[str, object]
    run_b: int
    data_dir: Path
    factory: object


@pytest.fixture
def world(data_dir, factory, admin_token, make_labeler):
    settings = Settings(
        data_dir=data_dir, worker=False, default_run=False, replay=True, replay_port=0
    )
    with TestClient(create_app(settings)) as client:
        a = make_batch(factory, data_dir)
        b = make_batch(factory, data_dir)
        tokens = {
            "labeler A": make_labeler("ann", [a.run_id]),
            "labeler B": make_labeler("bob", [b.run_id]),
            "revoked": make_labeler("rev", [a.run_id]),
        }
        admin = bearer(admin_token)
        ids = {k: client.get("/api/me", headers=bearer(t)).json()["id"] for k, t in tokens.items()}
        assert client.delete(f"/api/labelers/{ids['revoked']}/token", headers=admin).is_success
        credentials = {
            "anonymous": {},
            "revoked": {"headers": bearer(tokens["revoked"])},
            "labeler B": {"headers": bearer(tokens["labeler B"])},
            "labeler B (cookie)": {"cookies": {COOKIE_NAME: tokens["labeler B"]}},
            "labeler A": {"headers": bearer(tokens["labeler A"])},
            "admin": {"headers": admin},
        }
        values = {
            "run_id": a.run_id,
            "episode_id": a.episode_id,
            "candidate_id": a.candidate_ids[0],
            "labeler_id": ids["labeler A"],
            "fmt": "jsonl",
            "path": "style.css",
        }
        yield World(client, credentials, values, b.run_id, data_dir, factory)


def request_for(method: str, path: str, world: World) -> dict:
    a = world.values
    url = path.format(**a)
    query, body = {}, None
    if path == "/api/replay":
        query = {"candidates": str(a["candidate_id"])}
    elif (method, path) == ("POST", "/api/runs"):
        body = {"task": "mountaincar-two-peaks", "budget": "smoke", "render": False}
    elif (method, path) == ("POST", "/api/labelers"):
        body = {"name": "newcomer", "run_ids": [a["run_id"]]}
    elif (method, path) == ("POST", "/api/verdicts"):
        body = {"candidate_id": a["candidate_id"], "verdict": "accept"}
    elif (method, path) == ("POST", "/api/verdicts/batch"):
        body = {"verdicts": [{"candidate_id": a["candidate_id"], "verdict": "reject"}]}
    return {"method": method, "url": url, "params": query, "json": body}


def snapshot(world: World) -> tuple:
    """Every row of every table, and every file of the data folder with its hash."""
    engine = world.factory.kw["bind"]
    with engine.connect() as conn:
        rows = tuple(
            tuple(sorted(map(tuple, conn.execute(select(table)).all()), key=repr))
            for table in Base.metadata.sorted_tables
        )
    files = tuple(
        (str(p.relative_to(world.data_dir)), hashlib.sha256(p.read_bytes()).hexdigest())
        for p in sorted(world.data_dir.rglob("*"))
        if p.is_file() and not p.name.startswith("winnow.db")
    )
    return rows, files


def app_routes(routes, prefix: str = "") -> set[tuple[str, str]]:
    """(method, path) of every route, walking into included routers."""
    found = set()
    for route in routes:
        assert not isinstance(route, WebSocketRoute), f"add websocket {route.path} to the table"
        if hasattr(route, "original_router"):  # FastAPI's record of include_router
            inner = prefix + route.include_context.prefix
            found |= app_routes(route.original_router.routes, inner)
        elif isinstance(route, Mount):
            found.add(("GET", prefix + route.path + "/{path}"))
        elif isinstance(route, APIRoute):
            found |= {(m, prefix + route.path) for m in route.methods - {"HEAD"}}
    return found


def test_the_table_covers_every_route_of_the_app(world):
    routes = app_routes(world.client.app.routes)
    assert routes - set(ROUTES) == set(), "classify these routes in ROUTES"
    assert set(ROUTES) - routes == set(), "these routes are gone: drop them from ROUTES"


@pytest.mark.parametrize(("method", "path"), sorted(ROUTES), ids=" ".join)
def test_route_against_every_principal(world, method, path):
    kind = ROUTES[(method, path)]
    for principal in PRINCIPALS:
        world.client.cookies.clear()
        before = snapshot(world)
        credentials = dict(world.credentials[principal])
        if path == "/" and "headers" in credentials:  # the page signs in by cookie only
            token = credentials.pop("headers")["Authorization"].removeprefix("Bearer ")
            credentials["cookies"] = {COOKIE_NAME: token}
        response = world.client.request(
            **request_for(method, path, world), **credentials, follow_redirects=False
        )
        want = expected(kind, principal)
        seen_statuses.setdefault((method, path), {})[principal] = response.status_code
        seen = f"{principal}: {method} {path} -> {response.status_code} {response.text[:200]}"
        if want is None:
            # Let in: a success, or 409 where the resource's state refuses the action (a run
            # that is not paused cannot resume, an episode without verdicts cannot close).
            assert response.status_code < 400 or response.status_code == 409, seen
            continue
        assert response.status_code == want, seen
        assert snapshot(world) == before, f"a refused request changed the store: {seen}"
        if want == 401 and path == "/":
            assert "token" in response.text.lower()  # the sign-in form, not a bare error


def test_lists_show_a_labeler_only_their_runs(world):
    for principal, visible in (("labeler A", world.values["run_id"]), ("labeler B", world.run_b)):
        runs = world.client.get("/api/runs", **world.credentials[principal]).json()
        assert [r["id"] for r in runs] == [visible], principal


def test_the_replay_websocket_shows_each_principal_only_their_candidates(world):
    """The 3D replay's websocket: a link's grant shows what its holder may see, and stops
    when their token is revoked; a hand-made path or someone else's candidate shows nothing."""
    from urllib.parse import parse_qs, urlsplit

    from server.replay.session import IDLE_STATUS
    from tests.server.test_replay import fake_client, wait_for

    replay = world.client.app.state.replay
    mine, theirs = world.values["candidate_id"], None
    admin = world.credentials["admin"]
    runs_b = world.client.get(f"/api/runs/{world.run_b}/episodes", **admin).json()
    theirs = world.client.get(f"/api/episodes/{runs_b[-1]['id']}/candidates", **admin).json()
    theirs = next(c["id"] for c in theirs if c["source"] == "generated")

    def link(principal: str, candidate: int) -> str:
        response = world.client.get(
            "/api/replay", params={"candidates": str(candidate)}, **world.credentials[principal]
        )
        assert response.status_code == 200, (principal, response.text)
        return urlsplit(parse_qs(urlsplit(response.json()["url"]).query)["websocket"][0]).path

    def shows(path: str, candidate: int) -> bool:
        before = set(replay.sessions())
        with fake_client(replay.port, path):
            assert wait_for(lambda: len(set(replay.sessions()) - before) == 1)
            (session,) = (s for k, s in replay.sessions().items() if k not in before)
            # The session is listed before it has loaded its path's candidates; a load now
            # would race that one, which may overwrite this load's status line (it did in CI).
            assert wait_for(lambda: session._status.content != IDLE_STATUS)
            loaded = session.load([candidate])
            assert loaded or "may show" in session.cost_text + session._status.content
            return loaded

    own_a = link("labeler A", mine)
    grant_b = link("labeler B", theirs).split("/candidates/")[0]
    assert shows(own_a, mine)
    assert shows(link("admin", mine), mine)
    assert not shows(f"/candidates/{mine}", mine)  # no grant: anonymous
    assert not shows(f"{grant_b}/candidates/{mine}", mine)  # B's grant, A's candidate
    assert not shows(own_a, theirs)  # A's grant, B's candidate
    labeler_a = world.values["labeler_id"]
    assert world.client.delete(f"/api/labelers/{labeler_a}/token", **admin).is_success
    assert not shows(own_a, mine)  # revoked: the old link shows nothing any more


def teardown_module() -> None:
    if not REPORT:
        return
    lines = [
        "| route | who may | " + " | ".join(PRINCIPALS) + " |",
        "|---|---|" + "---|" * len(PRINCIPALS),
    ]
    for (method, path), statuses in sorted(seen_statuses.items(), key=lambda kv: kv[0][::-1]):
        cells = " | ".join(str(statuses.get(p, "")) for p in PRINCIPALS)
        lines.append(f"| `{method} {path}` | {ROUTES[(method, path)]} | {cells} |")
    with open(REPORT, "w") as f:
        f.write("\n".join(lines) + "\n")
