"""The labeling page in a real browser: Debian's Chromium, driven by Playwright, against a real
uvicorn on loopback with a batch of 8 candidates (real H.264 clips of a moving dot).

Sign in by the token link, judge the whole batch with the keyboard only, and check through the
API that every verdict landed, with its response time and idempotency key. Screenshots of the
labeling view go to ``docs/screenshots/``.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOTS = Path(__file__).resolve().parents[2] / "docs" / "screenshots"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = pytest.mark.slow
if not CHROMIUM.exists():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")


def dot_frames(seed: int, n: int = 30, size: int = 96) -> list[np.ndarray]:
    """A dot crossing a grey square: enough of a clip for a browser to decode and loop."""
    rng = np.random.default_rng(seed)
    start, speed = rng.uniform(10, size - 10, 2), rng.uniform(-2, 2, 2)
    frames = []
    for t in range(n):
        frame = np.full((size, size, 3), 60, np.uint8)
        x, y = np.clip(start + speed * t, 6, size - 6).astype(int)
        frame[y - 5 : y + 5, x - 5 : x + 5] = (230, 200, 40)
        frames.append(frame)
    return frames


def real_clips(factory, data_dir, batch) -> None:
    """Replace the fixture's placeholder clip bytes by real H.264 clips and JPEG posters."""
    from trainer.render.clip import write_clip
    from trainer.store import get_candidate, get_episode_by_id, get_run

    with factory.begin() as session:
        run = get_run(session, get_episode_by_id(session, batch.episode_id).run_id)
        rows = [get_candidate(session, i) for i in batch.candidate_ids]
    for row in rows:
        root = data_dir / run.artifacts_dir
        write_clip(
            dot_frames(row.index),
            mp4_path=root / row.clip_path,
            poster_path=root / row.poster_path,
            fps=15,
            crf=30,
        )


class LiveServer:
    """uvicorn on 127.0.0.1 in a thread, stopped when the context ends."""

    def __init__(self, app) -> None:
        import uvicorn

        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        config = uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.url = f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.05)
        return self

    def __exit__(self, *exc) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=20)


@pytest.fixture
def live(factory, data_dir, tmp_path):
    from server.app import create_app
    from server.auth import ensure_admin
    from server.settings import Settings
    from tests.server.conftest import make_batch

    token = ensure_admin(factory)
    batch = make_batch(factory, data_dir)
    real_clips(factory, data_dir, batch)
    settings = Settings(data_dir=data_dir, worker=False, default_run=False, replay=False)
    with LiveServer(create_app(settings)) as server:
        yield server, token, batch


@pytest.fixture
def page(tmp_path):
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=str(CHROMIUM),
            args=ARGS,
            headless=True,
            viewport={"width": 1280, "height": 800},
        )
        try:
            yield context.new_page()
        finally:
            context.close()


def test_a_batch_judged_with_the_keyboard_only(live, page, factory):
    import httpx

    server, token, batch = live
    expect = sync_api.expect
    page.goto(f"{server.url}/?token={token}")
    assert page.url == f"{server.url}/"  # the cookie is set and the token left the address
    cards = page.locator("#grid .card")
    expect(cards).to_have_count(len(batch.candidate_ids))
    expect(page.locator("#counter")).to_contain_text("4 more may be rejected")
    expect(page.locator("#grid .spark polyline")).to_have_count(len(batch.candidate_ids))
    expect(cards.nth(0)).to_be_focused()
    first_clip = page.locator("#grid video").first
    first_clip.evaluate("v => v.readyState >= 1 || new Promise(r => (v.onloadeddata = r))")
    page.screenshot(path=str(SCREENSHOTS / "labeling-view.png"))

    paused = first_clip.evaluate("v => v.paused")
    page.keyboard.press(" ")  # space plays or pauses the focused clip
    assert first_clip.evaluate("v => v.paused") is not paused

    # Three rejections, l and h move away and back, a fourth; a fifth is refused on the page
    # (at most half of 8), and the focus stays for an accept.
    def press(*keys: str) -> None:
        for key in keys:
            page.keyboard.press(key)
            time.sleep(0.15)  # a person's pace; the page saves each verdict as it is given

    press("r", "r", "r", "l", "h", "r")
    expect(page.locator("#counter")).to_contain_text("0 more may be rejected")
    press("r")
    expect(page.locator("#message")).to_contain_text("No rejection left")
    expect(cards.nth(4)).to_be_focused()
    press("a", "a", "a", "a")
    expect(page.locator("#counter")).to_contain_text("8 of 8 judged")
    expect(page.locator("#counter")).to_contain_text("0 more may be rejected")
    page.keyboard.press("u")  # undo the last accept: the focus goes back to it
    expect(page.locator("#message")).to_contain_text("stays stored")
    expect(cards.nth(7)).to_be_focused()
    page.screenshot(path=str(SCREENSHOTS / "labeling-judged.png"))
    page.set_viewport_size({"width": 820, "height": 1180})  # a tablet, upright
    expect(cards.nth(0)).to_be_visible()
    page.screenshot(path=str(SCREENSHOTS / "labeling-tablet.png"))

    api = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
    me = api.get("/api/me").json()["id"]
    candidates = api.get(f"/api/episodes/{batch.episode_id}/candidates").json()
    verdicts = [c["my_verdict"] for c in sorted(candidates, key=lambda c: c["index"])]
    assert verdicts == [*["reject"] * 4, *["accept"] * 4]
    episode = api.get(f"/api/episodes/{batch.episode_id}").json()
    assert episode["labeling"]["complete"] and episode["labeling"]["rejected"] == 4
    for c in candidates:
        [row] = api.get(f"/api/candidates/{c['id']}/verdicts").json()
        assert row["idempotency_key"] == f"page-{c['id']}-{me}-1"
        assert row["response_ms"] is not None and row["response_ms"] >= 0

    # The worker selects the batch and trains the next episode: the page says so, and the
    # dashboard draws the episode's rejection rate and (for an admin) its true target cost.
    from trainer.store import create_episode, get_episode, set_episode_state
    from trainer.types import EpisodeState

    with factory.begin() as session:
        zero = get_episode(session, batch.run_id, 0)
        set_episode_state(session, zero.id, EpisodeState.SELECTED, stats={"demo_target_cost": 3.0})
        stats = {"evaluation": {"target_cost": 5.0}}
        set_episode_state(session, batch.episode_id, EpisodeState.SELECTED, stats=stats)
        create_episode(session, batch.run_id, 2, state=EpisodeState.TRAINING)
    expect(page.locator("#episode-state")).to_contain_text("Episode 2: The worker is training")
    expect(cards).to_have_count(0)
    charts = page.locator("#charts figure")
    expect(charts).to_have_count(2)
    expect(charts.nth(0).locator("title")).to_contain_text("episode 1: 0.500")
    expect(charts.nth(1).locator("title")).to_contain_text("episode 1: 5.00")
    page.locator(".dashboard").screenshot(path=str(SCREENSHOTS / "dashboard.png"))


def test_a_labeler_signs_in_with_the_form_and_gets_no_admin_controls(live, page, factory):
    from server.auth import new_token, token_hash
    from trainer.store import create_labeler, grant_run

    server, _, batch = live
    expect = sync_api.expect
    token = new_token()
    with factory.begin() as session:
        ada = create_labeler(session, "ada", role="labeler", token_hash=token_hash(token))
        grant_run(session, ada.id, batch.run_id)
    page.goto(server.url)
    page.locator("#token").fill(token)  # pasted into the sign-in form
    page.keyboard.press("Enter")
    expect(page.locator("#who")).to_contain_text("ada (labeler)")
    expect(page.locator("#grid .card")).to_have_count(len(batch.candidate_ids))
    expect(page.locator("#runs tbody tr")).to_have_count(1)
    expect(page.get_by_role("button", name=f"Label run {batch.run_id}")).to_be_visible()
    expect(page.get_by_role("button", name=f"Pause run {batch.run_id}")).to_have_count(0)
    expect(page.locator("#charts figure")).to_have_count(1)  # no true costs for labelers
    assert token not in page.url
