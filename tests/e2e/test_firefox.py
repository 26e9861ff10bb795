"""The labeling page in Debian's firefox-esr: a smoke test through puppeteer-core over WebDriver
BiDi (``firefox_smoke.mjs``), since Playwright's Python package drives only its own patched
Firefox build. Sign in by the token link, judge two candidates by keyboard, check the store."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIREFOX = Path("/usr/bin/firefox-esr")
SCRIPT = Path(__file__).with_name("firefox_smoke.mjs")

pytestmark = pytest.mark.slow
if not FIREFOX.exists():
    pytest.skip(f"{FIREFOX} is missing (apt-get install firefox-esr)", allow_module_level=True)
if shutil.which("node") is None:
    pytest.skip("node is not installed (apt-get install nodejs)", allow_module_level=True)
if not (ROOT / "node_modules" / "puppeteer-core").is_dir():
    pytest.skip("node_modules/puppeteer-core is missing (npm ci)", allow_module_level=True)


def test_firefox_signs_in_and_judges_by_keyboard(live, tmp_path):
    server, token, batch = live
    profile = tmp_path / "firefox-profile"
    profile.mkdir()
    done = subprocess.run(
        ["node", str(SCRIPT), server.url, token, str(profile)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert seen["version"].startswith("firefox/")
    assert seen["url"] == f"{server.url}/"  # the cookie is set and the token left the address
    assert seen["cards"] == len(batch.candidate_ids) and seen["focusedFirst"]
    assert seen["focusAfterReject"] == 1  # the focus moved on after the verdict
    assert "2 of 8 judged" in seen["counter"]
    assert seen["video"]["error"] is None and seen["video"]["readyState"] >= 2  # H.264 decodes
    assert seen["errors"] == []

    api = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
    candidates = api.get(f"/api/episodes/{batch.episode_id}/candidates").json()
    verdicts = [c["my_verdict"] for c in sorted(candidates, key=lambda c: c["index"])]
    assert verdicts == ["reject", "accept", *[None] * 6]
    [row] = api.get(f"/api/candidates/{candidates[0]['id']}/verdicts").json()
    assert row["response_ms"] is not None
