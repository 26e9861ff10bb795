"""Labeling page speed in Debian's Chromium: keypress-to-next-candidate latency, decisions/hour.

    python benchmarks/labeling_page.py [--presses 200] [--watch-s 5] [--batches 4]

A real uvicorn on loopback serves a batch of 8 candidates (real H.264 clips), as in the
browser end-to-end test. Latency is measured inside the page: from the keydown (captured
before the page's own handler) to the first animation frame after the next card got focus,
over ``--presses`` presses of l / h. Decisions per hour: a scripted labeler watches each
focused clip for ``--watch-s`` seconds, then presses a or r; the batch's wall time, verdicts
saved included, gives the rate (an upper bound for a person, whose clip is the limit).

Next batch: the store flips to a new batch of 8 real clips (as the worker does: the batch
appears whole) and the page, over an emulated network (``--rtt-ms`` round trip, ``--mbit``),
picks it up; timed inside the page from its request for the new batch's candidates (so the
poll interval drops out) to the new grid shown and to every clip of it playable, with the
page's preloading on and off (``/?preload=off``), ``--batches`` times each.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PROBE = """() => {
  window.__lat = [];
  document.addEventListener('keydown', () => { window.__t0 = performance.now(); }, true);
  document.addEventListener('focusin', () => {
    if (window.__t0 !== undefined) {
      const t0 = window.__t0;
      requestAnimationFrame(() => window.__lat.push(performance.now() - t0));
      window.__t0 = undefined;
    }
  }, true);
}"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presses", type=int, default=200)
    parser.add_argument("--watch-s", type=float, default=5.0)
    parser.add_argument("--batches", type=int, default=4)
    parser.add_argument("--rtt-ms", type=float, default=60.0)
    parser.add_argument("--mbit", type=float, default=20.0)
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    from server.app import create_app
    from server.auth import ensure_admin
    from server.settings import Settings
    from tests.e2e.conftest import ARGS, CHROMIUM, LiveServer, real_clips
    from tests.server.conftest import make_batch
    from trainer.run import open_store

    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        data_dir.mkdir()
        factory = open_store(data_dir)
        token = ensure_admin(factory)
        batch = make_batch(factory, data_dir)
        real_clips(factory, data_dir, batch)
        settings = Settings(data_dir=data_dir, worker=False, default_run=False, replay=False)
        with (
            LiveServer(create_app(settings)) as server,
            sync_playwright() as pw,
        ):
            context = pw.chromium.launch_persistent_context(
                str(Path(tmp) / "profile"),
                executable_path=str(CHROMIUM),
                args=ARGS,
                headless=True,
                viewport={"width": 1280, "height": 800},
            )
            page = context.new_page()
            page.goto(f"{server.url}/?token={token}")
            cards = page.locator("#grid .card")
            cards.nth(len(batch.candidate_ids) - 1).wait_for()
            page.evaluate(PROBE)
            for i in range(args.presses):
                page.keyboard.press("l" if i % 2 == 0 else "h")
            page.wait_for_function(f"window.__lat.length >= {args.presses}", timeout=30_000)
            latency = np.array(page.evaluate("window.__lat"))

            start = time.perf_counter()
            for i in range(len(batch.candidate_ids)):
                time.sleep(args.watch_s)  # watching the focused clip
                page.keyboard.press("r" if i < 2 else "a")
            page.locator("#counter").filter(has_text="8 of 8 judged").wait_for(timeout=30_000)
            batch_s = time.perf_counter() - start

            cdp = context.new_cdp_session(page)
            cdp.send("Network.enable")
            rate = args.mbit * 1e6 / 8  # bytes per second
            cdp.send(
                "Network.emulateNetworkConditions",
                {
                    "offline": False,
                    "latency": args.rtt_ms,
                    "downloadThroughput": rate,
                    "uploadThroughput": rate,
                },
            )
            timings: dict[str, list[tuple[float, float]]] = {"on": [], "off": []}
            index = 2
            for mode in ["on", "off"] * args.batches:
                if mode == "off" and "preload=off" not in page.url:
                    page.goto(f"{server.url}/?preload=off")
                elif mode == "on" and "preload=off" in page.url:
                    page.goto(f"{server.url}/")
                page.wait_for_function("document.querySelectorAll('#grid .card').length > 0")
                timings[mode].append(next_batch_timing(page, factory, data_dir, batch, index))
                index += 1
            context.close()
    per_hour = 3600.0 * len(batch.candidate_ids) / batch_s
    shown = {m: np.median([t[0] for t in ts]) for m, ts in timings.items()}
    ready = {m: np.median([t[1] for t in ts]) for m, ts in timings.items()}
    when = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"## Labeling page ({when}, {platform.node()}, Chromium headless)\n")
    command = "python benchmarks/labeling_page.py"
    flags = f"--presses {args.presses} --watch-s {args.watch_s:g} --batches {args.batches}"
    print(f"    {command} {flags} --rtt-ms {args.rtt_ms:g} --mbit {args.mbit:g}\n")
    print("| figure | value |")
    print("|---|---|")
    print(f"| keypress to next candidate, p50 | {np.percentile(latency, 50):.1f} ms |")
    print(f"| keypress to next candidate, p99 | {np.percentile(latency, 99):.1f} ms |")
    print(f"| keypress to next candidate, max | {latency.max():.1f} ms ({len(latency)} presses) |")
    print(
        f"| decisions per hour, {args.watch_s:g}-s clips, keyboard only | {per_hour:.0f} "
        f"(8 verdicts in {batch_s:.2f} s, {batch_s - 8 * args.watch_s:.2f} s of it not watching) |"
    )
    net = f"{args.rtt_ms:g} ms RTT, {args.mbit:g} Mbit/s, median of {args.batches}"
    for mode, label in (("on", "preloaded"), ("off", "not preloaded")):
        print(
            f"| next batch {label} ({net}): asked to grid shown / every clip playable | "
            f"{1000 * shown[mode]:.0f} ms / {1000 * ready[mode]:.0f} ms |"
        )
    after = {m: 1000 * (ready[m] - shown[m]) for m in ready}
    print(
        "| next batch: clips playable after the grid is shown, preloaded vs not | "
        f"{after['on']:.0f} ms vs {after['off']:.0f} ms |"
    )


# performance.now() once the new batch (episode ``index``) is shown / has every clip playable.
SHOWN = """(index) => document.querySelector('#episode-state').textContent
  .includes(`Episode ${index} awaits`) && document.querySelectorAll('#grid video').length === 8
  && performance.now()"""
ALL_PLAYABLE = """(index) => {
  const videos = [...document.querySelectorAll('#grid video')];
  return document.querySelector('#episode-state').textContent.includes(`Episode ${index} `) &&
    videos.length === 8 && videos.every((v) => v.readyState >= 2) && performance.now();
}"""
ASKED = """(id) => performance.getEntriesByType('resource')
  .find((e) => e.name.endsWith(`/api/episodes/${id}/candidates`)).startTime"""


def next_batch_timing(page, factory, data_dir: Path, batch, index: int) -> tuple[float, float]:
    """Select the open episode and put out episode ``index`` with 8 real clips, as the worker
    does; seconds from the page's request for them until it shows the grid, and until every
    clip plays."""
    from tests.e2e.conftest import dot_frames
    from trainer.render.clip import write_clip
    from trainer.store import (
        CandidateCreate,
        add_candidates,
        create_episode,
        get_run,
        list_episodes,
        set_episode_state,
    )
    from trainer.types import CandidateSource, EpisodeState

    with factory.begin() as session:
        run = get_run(session, batch.run_id)
    artifacts = data_dir / run.artifacts_dir
    folder = artifacts / "episodes" / str(index)
    creates = []
    for i in range(8):
        rel = f"episodes/{index}/clips/{i:04d}"
        folder.joinpath("clips").mkdir(parents=True, exist_ok=True)
        write_clip(
            dot_frames(100 * index + i, n=75),
            mp4_path=artifacts / f"{rel}.mp4",
            poster_path=artifacts / f"{rel}.jpg",
            fps=15,
            crf=30,
        )
        creates.append(
            CandidateCreate(
                index=i,
                source=CandidateSource.GENERATED,
                traj_path=f"episodes/1/trajectories/{i:04d}.npz",
                length=5,
                true_basic_cost=0.0,
                true_target_cost=0.0,
                clip_path=f"{rel}.mp4",
                poster_path=f"{rel}.jpg",
            )
        )
    with factory.begin() as session:
        for episode in list_episodes(session, batch.run_id):
            if episode.state is EpisodeState.AWAITING_VERDICTS:
                set_episode_state(session, episode.id, EpisodeState.SELECTED)
        new = create_episode(session, batch.run_id, index, state=EpisodeState.RENDERING)
        add_candidates(session, new.id, creates)
        set_episode_state(session, new.id, EpisodeState.AWAITING_VERDICTS)
    shown = page.wait_for_function(SHOWN, arg=index, timeout=30_000, polling="raf").json_value()
    ready = page.wait_for_function(ALL_PLAYABLE, arg=index, timeout=30_000, polling="raf")
    asked = page.evaluate(ASKED, new.id)
    return (shown - asked) / 1000, (ready.json_value() - asked) / 1000


if __name__ == "__main__":
    main()
