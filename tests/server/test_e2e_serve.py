"""`winnow serve` end to end: a real uvicorn process and the real worker, labelled by the
emulator over HTTP through the REST API, then Ctrl-C stops both."""

from __future__ import annotations

import contextlib
import io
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
import numpy as np
import pytest

from trainer.emulator import Emulator, EmulatorSettings
from trainer.types import Trajectory

TASK = "mountaincar-two-peaks"
DEADLINE_S = 240


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_using(data_dir: Path) -> list[int]:
    """Pids whose command line names the data folder (the server and its worker)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if str(data_dir).encode() in cmdline:
                pids.append(int(entry.name))
    return pids


def _judge(client: httpx.Client, emulator: Emulator, episode_id: int) -> int:
    """The emulator's verdicts on an episode's batch, as one idempotent batch request."""
    candidates = client.get(f"/api/episodes/{episode_id}/candidates").json()
    trajectories = []
    for c in candidates:
        npz = client.get(c["trajectory_url"])
        npz.raise_for_status()
        with np.load(io.BytesIO(npz.content)) as data:
            trajectories.append(Trajectory(**{k: data[k] for k in data.files}))
    verdicts = emulator.judge(trajectories)
    items = [
        {
            "candidate_id": c["id"],
            "verdict": v.value,
            "response_ms": 10,
            "idempotency_key": f"e2e-{c['id']}",
        }
        for c, v in zip(candidates, verdicts, strict=True)
        if v is not None
    ]
    response = client.post("/api/verdicts/batch", json={"verdicts": items})
    assert response.status_code == 200, response.text
    again = client.post("/api/verdicts/batch", json={"verdicts": items})  # a retry: no new rows
    assert [v["id"] for v in again.json()["verdicts"]] == [
        v["id"] for v in response.json()["verdicts"]
    ]
    return len(items)


def _last_episode(client: httpx.Client, run_id: int) -> int:
    return client.get(f"/api/runs/{run_id}/episodes").json()[-1]["id"]


@contextlib.contextmanager
def _serve(data_dir: Path, port: int, deadline: float):
    """`winnow serve` in a subprocess; yields its output lines; Ctrl-C and checks on exit."""
    cmd = [sys.executable, "-m", "server.cli", "serve", "--task", TASK, "--budget", "smoke"]
    cmd += ["--no-render", "--port", str(port), "--data-dir", str(data_dir)]
    env = {**os.environ, "MUJOCO_GL": "osmesa", "WINNOW_WORKER_POLL_S": "0.2"}
    server = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(server.stdout), daemon=True).start()
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as probe:
            while time.monotonic() < deadline and server.poll() is None:
                try:
                    if probe.get("/api/health").status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.1)
        assert server.poll() is None, "".join(lines)
        yield lines
    finally:
        server.send_signal(signal.SIGINT)  # Ctrl-C
        try:
            code = server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)
            raise
    assert code == 0, "".join(lines)[-3000:]
    assert not _processes_using(data_dir)  # the worker is gone too


def _label_until(client, emulator, run_id, judged, deadline, *, stop, skip=()) -> str:
    """Label every batch that awaits verdicts until ``stop(run, episodes)``; the run's state.

    ``judged`` gets the number of verdicts given on each batch; batches with a candidate id in
    ``skip`` are left alone.
    """
    while time.monotonic() < deadline:
        run = client.get(f"/api/runs/{run_id}").json()
        episodes = client.get(f"/api/runs/{run_id}/episodes").json()
        if stop(run, episodes):
            return run["state"]
        for episode in episodes:
            if episode["state"] != "awaiting_verdicts" or episode["labeling"]["judged"]:
                continue
            ids = [c["id"] for c in client.get(f"/api/episodes/{episode['id']}/candidates").json()]
            if ids and not set(ids) & set(skip):
                judged.append(_judge(client, emulator, episode["id"]))
        time.sleep(0.2)
    raise AssertionError(f"run {run_id} did not get there in time")


@pytest.mark.slow
def test_serve_runs_a_human_labelled_run_to_done_across_a_restart(tmp_path):
    data_dir = tmp_path / "data"
    port = _free_port()
    deadline = time.monotonic() + DEADLINE_S
    emulator = Emulator(EmulatorSettings(temperature=10.0), np.random.default_rng(0))
    judged: list[int] = []
    with _serve(data_dir, port, deadline) as lines:
        found = re.search(rf"http://127\.0\.0\.1:{port}/\?token=([\w-]+)", "".join(lines))
        assert found, "".join(lines)
        headers = {"Authorization": f"Bearer {found.group(1)}"}
        client = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers=headers, timeout=10)
        (default,) = client.get("/api/runs").json()  # the task's run, made on the first start
        assert default["task"] == TASK and default["config"]["render"] is False
        # Stop it, and label a run that never stops early (epsilon 0), so it has 2 episodes.
        client.post(f"/api/runs/{default['id']}/stop").raise_for_status()
        created = client.post(
            "/api/runs",
            json={"task": TASK, "budget": "smoke", "render": False, "epsilon": 0.0, "seed": 1},
        )
        run_id = created.json()["id"]
        _label_until(
            client, emulator, run_id, judged, deadline,
            stop=lambda run, eps: len(eps) == 3 and eps[2]["state"] == "awaiting_verdicts",
        )  # fmt: skip
        assert len(judged) == 1
        # Episode 2's batch is out when the server stops; after the restart the worker waits
        # for verdicts on that same batch (nothing given or offered is thrown away).
        out = [
            c["id"]
            for c in client.get(f"/api/episodes/{_last_episode(client, run_id)}/candidates").json()
        ]
    with _serve(data_dir, port, deadline) as lines:
        assert "winnow token --admin" in "".join(lines) and "?token=" not in "".join(lines)
        runs = client.get("/api/runs").json()  # the old token still works
        assert [r["state"] for r in runs] == ["stopped", "running"]
        state = _label_until(
            client, emulator, run_id, judged, deadline,
            stop=lambda run, eps: run["state"] in ("done", "failed"),
        )  # fmt: skip
        log = (data_dir / "logs" / f"worker-run-{run_id}.log").read_text()
        assert state == "done", log[-3000:]
        assert "resuming episode 2 at its verdicts" in log
        assert len(judged) == 2 and all(n > 0 for n in judged)
        episodes = client.get(f"/api/runs/{run_id}/episodes").json()
        assert [e["state"] for e in episodes] == ["selected"] * 3
        assert all(e["labeling"]["complete"] for e in episodes[1:])
        kept = [c["id"] for c in client.get(f"/api/episodes/{episodes[2]['id']}/candidates").json()]
        assert kept == out
        rows = client.get(f"/api/runs/{run_id}/export/verdicts.jsonl").text.splitlines()
        assert len(rows) == sum(judged)
        client.close()
