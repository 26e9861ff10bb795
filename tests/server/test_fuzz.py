"""Schemathesis against the OpenAPI schema, in process: every operation with generated valid
and invalid requests, sent as the admin (who may reach everything) and again anonymously.

Checks: no server error, every response conforms to the schema (status code, content type,
body), and an anonymous request never gets past authentication. Each operation runs on a
fresh store holding a run whose episode awaits verdicts, so ids from 1 up hit real objects.

``WINNOW_FUZZ_EXAMPLES`` sets the examples per operation (CI: 25; ``benchmarks/fuzz.py``
runs 1,000); ``WINNOW_FUZZ_REPORT`` names a JSON file that collects what was sent.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from server.app import create_app
from server.settings import Settings
from tests.server.conftest import bearer, make_batch

EXAMPLES = int(os.environ.get("WINNOW_FUZZ_EXAMPLES", "25"))
REPORT = os.environ.get("WINNOW_FUZZ_REPORT")
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]
PUBLIC = {"/api/health"}

pytestmark = pytest.mark.slow
sent: Counter = Counter()  # (operation, who, status) -> requests


@pytest.fixture
def api(data_dir, factory, admin_token):
    app = create_app(
        Settings(data_dir=data_dir, worker=False, default_run=False, replay=True, replay_port=0)
    )
    with TestClient(app, raise_server_exceptions=False) as client:
        make_batch(factory, data_dir)
        make_batch(factory, data_dir, labelers_per_candidate=2)
        client.admin = bearer(admin_token)
        client.admin_id = client.get("/api/me", headers=client.admin).json()["id"]
        yield client


# The schema only: create_app makes nothing until its lifespan starts (in the fixture).
schema = schemathesis.openapi.from_dict(create_app(Settings(worker=False)).openapi())


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
def test_no_server_error_no_schema_break_no_way_in_without_a_token(case, api):
    operation = f"{case.method.upper()} {case.path}"
    kwargs = case.as_transport_kwargs(base_url="http://testserver")
    kwargs.pop("cookies", None)
    headers = {k: v for k, v in (kwargs.pop("headers", None) or {}).items()}
    headers.pop("Authorization", None)

    response = api.request(**kwargs, headers={**headers, **api.admin})
    if (
        operation == "POST /api/labelers/{labeler_id}/token"
        and response.status_code == 200
        and response.json()["id"] == api.admin_id
    ):
        api.admin = bearer(response.json()["token"])  # the admin's own token was rotated
    sent[(operation, "admin", response.status_code)] += 1
    case.validate_response(response, checks=CHECKS)

    anonymous = api.request(**kwargs, headers=headers)
    sent[(operation, "anonymous", anonymous.status_code)] += 1
    if case.path not in PUBLIC:
        assert_kept_out(anonymous, f"anonymous {operation}")


def assert_kept_out(response, what: str) -> None:
    """401; or, telling nothing about any stored object: a body that is not JSON (FastAPI
    decodes the body before any dependency runs) or a path that matched no route."""
    seen = f"{what} -> {response.status_code} {response.text[:300]}"
    if response.status_code == 401:
        return
    detail = response.json().get("detail") if "json" in response.headers["content-type"] else ""
    if response.status_code == 422:
        assert detail and all(error["type"] == "json_invalid" for error in detail), seen
    elif response.status_code == 400:
        assert detail == "There was an error parsing the body", seen
    else:
        assert response.status_code in (404, 405), seen
        assert detail in ("Not Found", "Method Not Allowed"), seen


def teardown_module() -> None:
    if REPORT:
        path = Path(REPORT)
        old = json.loads(path.read_text()) if path.exists() else []
        rows = [{"operation": o, "who": w, "status": s, "n": n} for (o, w, s), n in sent.items()]
        path.write_text(json.dumps(old + rows, indent=1))
