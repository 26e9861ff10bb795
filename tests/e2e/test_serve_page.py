"""The labeling page against a real `winnow serve` and its worker, in Debian's Chromium.

A subprocess serves a tiny task (mountaincar, smoke budget, clips rendered with osmesa) from
a temporary data folder, with no default run. The admin signs in by the printed link, creates
a run from the task list (two labelers per candidate), hands a labeler link to "ada" (who
judges five candidates through the API with that link's token), judges the whole batch with
the keyboard only, submits it (Enter closes it, since ada left three), sees episode 2 arrive
with its clips already in memory, and opens the 3D replay. The dashboard then shows the
rejection rate, the true target return against the oracle and basic-expert lines, and the
agreement of the two labelers. The README's screenshots are written from this run.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from tests.e2e.conftest import ARGS, CHROMIUM

SCREENSHOTS = Path(__file__).resolve().parents[2] / "docs" / "screenshots"
TASK = "mountaincar-two-peaks"
DEADLINE_S = 150

pytestmark = pytest.mark.slow
if not CHROMIUM.exists():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve(data_dir: Path, deadline: float):
    """`winnow serve` (with its worker) in a subprocess; yields (base url, admin link)."""
    port, replay_port = _free_port(), _free_port()
    cmd = [sys.executable, "-m", "server.cli", "serve", "--task", TASK, "--budget", "smoke"]
    cmd += ["--port", str(port), "--data-dir", str(data_dir)]
    env = {
        **os.environ,
        "MUJOCO_GL": "osmesa",
        "WINNOW_WORKER_POLL_S": "0.2",
        "WINNOW_REPLAY_PORT": str(replay_port),
        "WINNOW_DEFAULT_RUN": "false",  # the admin creates the run on the page
    }
    server = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(server.stdout), daemon=True).start()
    url = f"http://127.0.0.1:{port}"
    try:
        link = None
        while link is None and time.monotonic() < deadline and server.poll() is None:
            found = re.search(rf"{re.escape(url)}/\?token=[\w-]+", "".join(lines))
            link = found and found.group(0)
            time.sleep(0.1)
        with httpx.Client(base_url=url, timeout=5) as probe:
            while time.monotonic() < deadline and server.poll() is None:
                with contextlib.suppress(httpx.TransportError):
                    if probe.get("/api/health").status_code == 200:
                        break
                time.sleep(0.1)
        assert link and server.poll() is None, "".join(lines)
        yield url, link
    finally:
        server.send_signal(signal.SIGINT)  # Ctrl-C stops the server and the worker
        try:
            code = server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)
            raise
    assert code == 0, "".join(lines)[-3000:]


def wait_for_clips(page) -> None:
    """Every clip of the grid has a frame to show (so that screenshots show the task)."""
    page.wait_for_function(
        "() => [...document.querySelectorAll('#grid video')].every(v => v.readyState >= 2)",
        timeout=20_000,
    )


def test_a_served_run_labelled_on_the_page_end_to_end(tmp_path):
    deadline = time.monotonic() + DEADLINE_S
    expect = sync_api.expect
    with (
        serve(tmp_path / "data", deadline) as (url, link),
        sync_api.sync_playwright() as pw,
    ):
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=str(CHROMIUM),
            args=ARGS,
            headless=True,
            viewport={"width": 1280, "height": 800},
        )
        context.grant_permissions(["clipboard-read", "clipboard-write"], origin=url)
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))

        # Sign in by the link; no run yet: create one from the task list.
        page.goto(link)
        assert page.url == f"{url}/"
        expect(page.locator("#who")).to_contain_text("admin (admin)")
        expect(page.locator("#runs-empty")).to_be_visible()
        expect(page.locator('#run-task option[value="mountaincar-two-peaks"]')).to_be_attached()
        page.locator("#run-task").select_option(TASK)
        expect(page.locator("#run-task-about")).to_contain_text("oracle 42.38")
        page.locator("#run-budget").select_option("smoke")
        page.locator("#run-lpc").fill("2")
        page.locator("#run-lpc").press("Enter")  # submits the form
        expect(page.locator("#run-result")).to_contain_text("Run #1 of mountaincar-two-peaks")
        expect(page.locator("#runs tbody tr")).to_have_count(1)

        # A labeler link for ada, granted run 1, shown with a working copy button.
        page.locator("#lab-name").fill("ada")
        page.locator("#lab-run").select_option("1")
        page.get_by_role("button", name="Create labeler and sign-in link").click()
        expect(page.locator("#link-out")).to_be_visible()
        ada_link = page.locator("#link-url").input_value()
        assert ada_link.startswith(f"{url}/?token=")
        expect(page.locator("#link-copy")).to_be_focused()
        page.keyboard.press("Enter")  # the focused Copy button
        expect(page.locator("#link-result")).to_contain_text("Copied")
        assert page.evaluate("navigator.clipboard.readText()") == ada_link
        expect(page.locator("#labelers tbody tr")).to_have_count(2)
        expect(page.locator("#labelers tbody tr").nth(1)).to_contain_text("#1")
        link_box = [page.locator("#link-url")]  # a dead token, but a token: painted over
        page.locator("#admin").screenshot(path=str(SCREENSHOTS / "admin.png"), mask=link_box)

        # The worker trains and renders episode 1: the page says so, then shows the batch.
        cards = page.locator("#grid .card")
        expect(cards).to_have_count(8, timeout=60_000)
        wait_for_clips(page)
        assert page.locator("#grid video").first.evaluate("v => v.src").startswith("blob:")
        page.keyboard.press("Escape")  # from wherever the admin was: back to the candidates
        expect(cards.nth(0)).to_be_focused()
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(SCREENSHOTS / "labeling-view.png"))

        # ada signs in with her link (a cookie, like the page) and judges five candidates.
        ada = httpx.Client(base_url=url, timeout=10)
        assert ada.get(ada_link, follow_redirects=False).status_code == 303
        assert [r["id"] for r in ada.get("/api/runs").json()] == [1]
        episode = ada.get("/api/runs/1/episodes").json()[-1]
        ids = [c["id"] for c in ada.get(f"/api/episodes/{episode['id']}/candidates").json()]
        for i, candidate_id in enumerate(ids[:5]):
            verdict = "reject" if i == 0 else "accept"
            body = {"candidate_id": candidate_id, "verdict": verdict, "response_ms": 2000 + 400 * i}
            assert ada.post("/api/verdicts", json=body).status_code == 201

        # The admin judges the whole batch by keyboard: two rejections, six acceptances.
        for key in ["r", "r", *["a"] * 6]:
            page.keyboard.press(key)
            time.sleep(0.1)
        expect(page.locator("#grid .badge.accept")).to_have_count(6)
        expect(page.locator("#grid .badge.reject")).to_have_count(2)
        expect(page.locator("#counter")).to_contain_text("5 of 8 judged")  # 3 wait for ada
        page.locator(".labeling").evaluate("s => s.scrollIntoView({ block: 'start' })")
        page.screenshot(path=str(SCREENSHOTS / "labeling-judged.png"))
        page.keyboard.press("Enter")
        expect(page.locator("#message")).to_contain_text("Press Enter again to close")
        page.keyboard.press("Enter")
        expect(page.locator("#message")).to_contain_text("Episode 1 closed")

        # Episode 2 arrives with its clips fetched before it is shown.
        expect(page.locator("#episode-state")).to_contain_text(
            "Episode 2 awaits your verdicts", timeout=60_000
        )
        expect(cards).to_have_count(8)
        sources = page.locator("#grid video").evaluate_all("vs => vs.map(v => v.src)")
        assert all(src.startswith("blob:") for src in sources), sources
        wait_for_clips(page)
        expect(cards.nth(0)).to_be_focused()

        # The 3D replay of the focused candidate, by keyboard: the viser client loads.
        with context.expect_page(timeout=15_000) as opened:
            page.keyboard.press("o")
        replay = opened.value
        replay.wait_for_url(re.compile(r"^http://127\.0\.0\.1:\d+/\?websocket=ws://"))
        replay.wait_for_selector("canvas", state="attached", timeout=30_000)
        assert replay.title() != ""
        replay.close()
        # Two candidates side by side: c on the first, c on the second.
        page.keyboard.press("c")
        expect(cards.nth(0)).to_have_class(re.compile(r"\bcompare-marked\b"))
        page.keyboard.press("l")
        with context.expect_page(timeout=15_000) as opened:
            page.keyboard.press("c")
        both = opened.value
        both.wait_for_url(re.compile(r"/candidates/\d+,\d+$"))
        both.wait_for_selector("canvas", state="attached", timeout=30_000)
        both.close()
        expect(page.locator("#grid .compare-marked")).to_have_count(0)
        page.keyboard.press("h")
        page.set_viewport_size({"width": 820, "height": 1180})  # a tablet, upright
        page.evaluate("window.scrollTo(0, 0)")
        expect(cards.nth(0)).to_be_in_viewport()
        page.screenshot(path=str(SCREENSHOTS / "labeling-tablet.png"))
        page.set_viewport_size({"width": 1280, "height": 800})

        # Episode 2, the last of the smoke budget: one rejection, and Enter twice closes it.
        page.keyboard.press("Escape")
        for key in ["r", *["a"] * 7]:
            page.keyboard.press(key)
            time.sleep(0.1)
        expect(page.locator("#grid .badge.accept")).to_have_count(7)
        page.keyboard.press("Enter")
        page.keyboard.press("Enter")
        expect(page.locator("#episode-state")).to_contain_text("Run 1 is done", timeout=60_000)

        # The dashboard: the rejection rates, the true target return of both episodes against
        # the references, and the two labelers' counts and agreement (4 of 5 jointly judged).
        charts = page.locator("#charts figure")
        expect(charts.nth(0).locator("title")).to_contain_text("episode 1: 0.250, episode 2: 0.125")
        target = charts.nth(2).locator("title")
        expect(target).to_contain_text("episode 1: -")
        expect(target).to_contain_text("episode 2: -")
        expect(target).to_contain_text("oracle (PPO on c_tar) -42.4")
        expect(target).to_contain_text("basic expert -122")
        rows = page.locator("#labeler-stats tbody tr")
        expect(rows).to_have_count(2)
        expect(rows.nth(0)).to_contain_text("admin")
        expect(page.locator(".agreement")).to_contain_text("admin and ada agree on 4 of 5 (80%)")
        page.locator(".dashboard").screenshot(path=str(SCREENSHOTS / "dashboard.png"))

        token = link.split("token=")[1]
        admin = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"})
        stats = admin.get("/api/runs/1/stats").json()
        assert stats["overall_agreement"] == 0.8
        assert [lab["candidates"] for lab in stats["labelers"]] == [16, 5]
        assert stats["labelers"][1]["median_response_ms"] == 2800
        runs = admin.get("/api/runs").json()
        assert [r["state"] for r in runs] == ["done"]
        assert not errors, errors
        context.close()
