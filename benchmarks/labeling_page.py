"""Labeling page speed in Debian's Chromium: keypress-to-next-candidate latency, decisions/hour.

    python benchmarks/labeling_page.py [--presses 200] [--watch-s 5]

A real uvicorn on loopback serves a batch of 8 candidates (real H.264 clips), as in the
browser end-to-end test. Latency is measured inside the page: from the keydown (captured
before the page's own handler) to the first animation frame after the next card got focus,
over ``--presses`` presses of l / h. Decisions per hour: a scripted labeler watches each
focused clip for ``--watch-s`` seconds, then presses a or r; the batch's wall time, verdicts
saved included, gives the rate (an upper bound for a person, whose clip is the limit).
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
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    from server.app import create_app
    from server.auth import ensure_admin
    from server.settings import Settings
    from tests.e2e.test_labeling_page import ARGS, CHROMIUM, LiveServer, real_clips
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
            context.close()
    per_hour = 3600.0 * len(batch.candidate_ids) / batch_s
    when = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"## Labeling page ({when}, {platform.node()}, Chromium headless)\n")
    command = "python benchmarks/labeling_page.py"
    print(f"    {command} --presses {args.presses} --watch-s {args.watch_s:g}\n")
    print("| figure | value |")
    print("|---|---|")
    print(f"| keypress to next candidate, p50 | {np.percentile(latency, 50):.1f} ms |")
    print(f"| keypress to next candidate, p99 | {np.percentile(latency, 99):.1f} ms |")
    print(f"| keypress to next candidate, max | {latency.max():.1f} ms ({len(latency)} presses) |")
    print(
        f"| decisions per hour, {args.watch_s:g}-s clips, keyboard only | {per_hour:.0f} "
        f"(8 verdicts in {batch_s:.2f} s, {batch_s - 8 * args.watch_s:.2f} s of it not watching) |"
    )


if __name__ == "__main__":
    main()
