"""The labeling page in a real browser: Debian's Chromium, driven by Playwright, against a real
uvicorn on loopback with a batch of 8 candidates (real H.264 clips of a moving dot).

Sign in by the token link, judge the whole batch with the keyboard only, and check through the
API that every verdict landed, with its response time and idempotency key. (The README's
screenshots come from real rendered clips, in ``test_serve_page.py``; these go to a temporary
folder, for a look when a test fails.)
"""

from __future__ import annotations

import time

import pytest

from tests.e2e.conftest import ARGS, CHROMIUM

pytestmark = pytest.mark.slow
if not CHROMIUM.exists():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")


@pytest.fixture
def shots(tmp_path):
    return tmp_path / "screenshots"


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
        errors: list[str] = []
        try:
            page = context.new_page()
            page.on("pageerror", lambda error: errors.append(str(error)))
            yield page
            assert not errors, errors  # no uncaught exception in the page's modules
        finally:
            context.close()


def test_a_batch_judged_with_the_keyboard_only(live, page, factory, shots):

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
    page.screenshot(path=str(shots / "labeling-view.png"))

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
    page.screenshot(path=str(shots / "labeling-judged.png"))
    page.set_viewport_size({"width": 820, "height": 1180})  # a tablet, upright
    expect(cards.nth(0)).to_be_visible()
    page.screenshot(path=str(shots / "labeling-tablet.png"))

    api = _api(server, token)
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
    expect(charts).to_have_count(4)  # rejection rate, accepted, target return, labelers
    expect(charts.nth(0).locator("title")).to_contain_text("episode 1: 0.500")
    expect(charts.nth(1).locator("title")).to_contain_text("episode 1: 4.00")
    expect(charts.nth(2).locator("title")).to_contain_text("episode 1: -5.00")
    expect(charts.nth(2).locator("title")).to_contain_text("oracle (PPO on c_tar) -42.4")
    expect(page.locator("#labeler-stats tbody tr")).to_have_count(1)
    expect(page.locator("#labeler-stats tbody tr td").nth(1)).to_have_text("8")
    page.locator(".dashboard").screenshot(path=str(shots / "dashboard.png"))


class HeldCounts:
    """Holds the page's requests for the batch's rejection count (the run's episode listing
    that the page polls, and the episode that it asks for after each stored verdict), each
    answered as the server saw it when it was asked, so a test decides when they arrive."""

    def __init__(self, page, server_url: str, episode_id: int) -> None:
        self.page = page
        self.held: list[tuple[object, object]] = []  # (route, response as it was when asked)
        self.holding = False
        for pattern in (
            f"{server_url}/api/runs/*/episodes",
            f"{server_url}/api/episodes/{episode_id}",
        ):
            page.route(pattern, self._on_request)

    def _on_request(self, route) -> None:
        if not self.holding:
            route.continue_()
            return
        self.held.append((route, route.fetch()))

    def polls(self) -> list[int]:
        return [
            i for i, (route, _) in enumerate(self.held) if route.request.url.endswith("/episodes")
        ]

    def wait_for(self, condition, what: str, timeout_s: float = 15.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.page.wait_for_timeout(50)

    def release(self, index: int) -> None:
        route, response = self.held[index]
        route.fulfill(response=response)


def _api(server, token: str):
    import httpx

    return httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})


def _held_from_the_next_poll(live, page) -> HeldCounts:
    """The page signed in on the batch, with its count requests held from the next poll on
    (that poll is asked before any verdict)."""
    server, token, batch = live
    held = HeldCounts(page, server.url, batch.episode_id)
    page.goto(f"{server.url}/?token={token}")
    sync_api.expect(page.locator("#counter")).to_contain_text("4 more may be rejected")
    held.holding = True
    held.wait_for(lambda: len(held.polls()) == 1, "a poll asked before any verdict")
    return held


def _reject_four_then_a_fifth(page, held: HeldCounts | None = None) -> None:
    expect = sync_api.expect
    for n in range(4):
        page.keyboard.press("r")
        expect(page.locator("#grid .card.rejected")).to_have_count(n + 1)
        if held is not None:  # each stored verdict asks for the count: held too
            held.wait_for(lambda n=n: len(held.held) >= n + 2, f"the count asked after #{n + 1}")
    expect(page.locator("#counter")).to_contain_text("0 more may be rejected")


def _rejections_stored(server, token: str, episode_id: int) -> list[str]:
    candidates = _api(server, token).get(f"/api/episodes/{episode_id}/candidates").json()
    return [c["my_verdict"] for c in sorted(candidates, key=lambda c: c["index"])]


def test_a_rejection_meets_the_limit_before_the_servers_count_arrives(live, page):
    """Every count the page asks for is held: the page's own tally of its stored rejections
    refuses the fifth (at most 4 of 8) on the page, not by the server's 422."""
    server, token, batch = live
    expect = sync_api.expect
    held = _held_from_the_next_poll(live, page)
    _reject_four_then_a_fifth(page, held)
    page.keyboard.press("r")
    expect(page.locator("#message")).to_contain_text("No rejection left")
    expect(page.locator("#grid .card.rejected")).to_have_count(4)
    assert _rejections_stored(server, token, batch.episode_id) == [*["reject"] * 4, *[None] * 4]


def test_a_count_sent_before_a_verdict_was_stored_does_not_undo_it(live, page):
    """A poll asked for before four rejections, answered after them (0 rejected so far), is
    stale: the page keeps its count of 4 and refuses a fifth itself; a later poll's count,
    with a verdict given through the API meanwhile, still reaches the page."""
    server, token, batch = live
    expect = sync_api.expect
    held = _held_from_the_next_poll(live, page)
    _reject_four_then_a_fifth(page, held)
    for index in range(1, len(held.held)):  # the fresh counts after each verdict, in order
        held.release(index)
    expect(page.locator("#counter")).to_contain_text("0 more may be rejected")
    held.release(0)  # the stale poll, answered last
    held.wait_for(lambda: len(held.polls()) == 2, "the poll after the stale one")  # it was read
    expect(page.locator("#counter")).to_contain_text("0 more may be rejected")
    page.keyboard.press("r")
    expect(page.locator("#message")).to_contain_text("No rejection left")
    assert _rejections_stored(server, token, batch.episode_id) == [*["reject"] * 4, *[None] * 4]
    # Counts no longer held: a verdict given elsewhere (the API, as a batch tool would) is
    # not one of the page's saves, so the next poll's count reaches the page.
    held.holding = False
    held.release(len(held.held) - 1)
    given = _api(server, token).post(
        "/api/verdicts", json={"candidate_id": batch.candidate_ids[7], "verdict": "accept"}
    )
    assert given.status_code == 201, given.text
    expect(page.locator("#counter")).to_contain_text("5 of 8 judged")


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
    expect(page.locator("#charts figure")).to_have_count(2)  # no true costs for labelers
    expect(page.locator("#admin")).to_be_hidden()
    assert token not in page.url


FOCUS_PROBE = """() => {
  const el = document.activeElement;
  const style = getComputedStyle(el);
  const byId = (ids) =>
    ids.split(/\\s+/).map((id) => document.getElementById(id)?.textContent ?? "").join(" ");
  window.__seen = window.__seen ?? new Map(); // element -> a number, to know it again
  if (!window.__seen.has(el)) window.__seen.set(el, window.__seen.size);
  const name =
    el.getAttribute("aria-label") ||
    (el.getAttribute("aria-labelledby") && byId(el.getAttribute("aria-labelledby"))) ||
    (el.labels && el.labels.length ? el.labels[0].textContent : "") ||
    el.textContent ||
    el.title || "";
  return {
    key: `${window.__seen.get(el)}:${el.id || el.tagName}`,
    tag: el.tagName,
    name: name.trim(),
    outline: style.outlineStyle,
    width: parseFloat(style.outlineWidth),
    visible: el.matches(":focus-visible"),
  };
}"""

# The enabled, shown controls that Tab never reached (by id, or tag and text). The cards are
# one roving stop (only the current card is in the tab order, and it moves with the focus).
MISSED = """() => [...document.querySelectorAll('a[href], button, input, select, [tabindex="0"]')]
  .filter((el) => !el.matches("#grid .card"))
  .filter((el) => !el.disabled && el.offsetParent !== null && el.tabIndex >= 0)
  .filter((el) => !window.__seen.has(el))
  .map((el) => el.id || `${el.tagName}: ${el.textContent.trim().slice(0, 40)}`)"""


def test_every_control_is_reachable_by_tab_labelled_and_visibly_focused(live, page):
    """Tab round the whole page: every control (admin forms included) once, then back."""
    server, token, batch = live
    expect = sync_api.expect
    page.goto(f"{server.url}/?token={token}")
    expect(page.locator("#grid .card")).to_have_count(len(batch.candidate_ids))
    expect(page.locator("#labelers tbody tr")).to_have_count(1)
    expect(page.locator('#run-task option[value="mountaincar-two-peaks"]')).to_be_attached()
    page.locator("#runs").evaluate(
        "t => { window.__redraws = 0; new MutationObserver(() => window.__redraws++)"
        ".observe(t.tBodies[0], { childList: true }); }"
    )
    page.get_by_role("link", name="API docs").focus()  # the first control of the page
    reached: dict[str, dict] = {}
    for _ in range(120):
        page.keyboard.press("Tab")
        seen = page.evaluate(FOCUS_PROBE)
        if seen["key"] in reached:  # round the page once, wrapping past its end
            break
        if seen["tag"] != "BODY":
            reached[seen["key"]] = seen
    assert page.evaluate(MISSED) == []  # every enabled, shown control, once
    assert page.evaluate("window.__redraws") == 0  # (a redraw would move the focus)
    assert [s["name"] for s in reached.values() if s["tag"] == "ARTICLE"] == ["Candidate 1 of 8"]
    ids = {s["key"].split(":", 1)[1] for s in reached.values()}
    assert {"run-task", "run-budget", "run-seed", "run-lpc", "run-render", "lab-name"} <= ids
    unnamed = [s for s in reached.values() if not s["name"]]
    assert not unnamed
    unfocused = [s for s in reached.values() if s["outline"] == "none" or s["width"] < 2]
    assert not unfocused, unfocused
    assert all(s["visible"] for s in reached.values())
    names = {s["name"] for s in reached.values()}
    assert {"Create run", "Create labeler and sign-in link", "Accept candidate 1"} <= names


def test_the_admin_forms_report_a_refusal_and_a_new_run(live, page):
    server, token, batch = live
    expect = sync_api.expect
    page.goto(f"{server.url}/?token={token}")
    expect(page.locator("#grid .card")).to_have_count(len(batch.candidate_ids))
    page.locator("#lab-name").fill("admin")  # taken: the server's 409 is shown, no link
    page.locator("#lab-name").press("Enter")
    result = page.locator("#labeler-result")
    expect(result).to_contain_text("Could not create the labeler")
    expect(result).to_contain_text("admin")
    expect(result).to_have_class("result error")
    expect(page.locator("#link-out")).to_be_hidden()
    page.locator("#run-task").select_option("reacher-two-targets")
    page.locator("#run-seed").fill("7")
    page.get_by_role("button", name="Create run").click()
    expect(page.locator("#run-result")).to_contain_text("Run #2 of reacher-two-targets")
    expect(page.locator("#runs tbody tr")).to_have_count(2)
    expect(page.locator("#lab-run option")).to_have_count(3)  # none, run 1, run 2
    import httpx

    api = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
    made = api.get("/api/runs/2").json()
    assert (made["task"], made["seed"], made["budget"], made["state"]) == (
        "reacher-two-targets",
        7,
        "default",
        "created",
    )
