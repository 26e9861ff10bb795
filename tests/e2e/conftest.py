"""Shared by the browser tests: Chromium's flags, a live uvicorn on loopback, and a batch of
8 candidates with real H.264 clips (a moving dot) for the page to show."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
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
