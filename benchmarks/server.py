"""REST API speed: verdicts per second and latency under 32 concurrent clients, and the time
from `winnow serve` to the first batch ready for verdicts.

Both servers run in their own process under the same uvicorn settings on loopback:

* Winnow: ``create_app`` on a fresh SQLite store holding one run whose episode awaits
  verdicts on many candidates; each client is a labeler with its own token and posts single
  verdicts (``POST /api/verdicts``) with idempotency keys, every tenth one sent twice (a retry).
* baseline: a do-nothing FastAPI endpoint that parses the same JSON body and returns it.

Each client is an ``httpx.AsyncClient`` with its own connection; a run stops after
``--requests`` per client or ``--seconds``, whichever comes first. Afterwards the store is
checked: every acknowledged verdict is there once (none lost, none duplicated).

    python benchmarks/server.py                       # two to three minutes
    python benchmarks/server.py --first-batch default # also time the default budget's batch
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import re
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import httpx
from fastapi import FastAPI
from pydantic import BaseModel

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.loadgen import free_port, prepare_store  # noqa: E402  (the shared harness)

UVICORN = {"log_level": "warning", "timeout_graceful_shutdown": 5}


class Body(BaseModel):
    """The shape of a verdict, for the do-nothing endpoint to parse."""

    candidate_id: int
    verdict: str
    response_ms: float | None = None
    idempotency_key: str | None = None


def noop_app() -> FastAPI:
    app = FastAPI()

    @app.post("/api/verdicts", status_code=201)
    def noop(body: Body) -> Body:
        return body

    return app


def serve(kind: str, port: int, data_dir: str) -> None:
    """Run one server in this process (the benchmark starts it as a subprocess)."""
    import uvicorn

    if kind == "noop":
        app = noop_app()
    else:
        sys.path.insert(0, str(ROOT))
        from server.app import create_app
        from server.settings import Settings

        app = create_app(Settings(data_dir=Path(data_dir), worker=False, default_run=False))
    uvicorn.run(app, host="127.0.0.1", port=port, **UVICORN)


@dataclass
class Load:
    latencies_ms: list[float]
    seconds: float
    acknowledged: set[str]
    errors: int

    @property
    def rate(self) -> float:
        return len(self.latencies_ms) / self.seconds

    def pct(self, q: float) -> float:
        values = sorted(self.latencies_ms)
        return values[min(len(values) - 1, int(q * len(values)))]


async def load(
    port: int,
    tokens: list[str],
    ids: list[int],
    *,
    requests: int,
    seconds: float,
    tag: str,
    reject_every: int = 0,
) -> Load:
    latencies: list[float] = []
    acknowledged: set[str] = set()
    errors = 0
    stop_at = time.perf_counter() + seconds

    async def client(n: int, token: str) -> None:
        nonlocal errors
        headers = {"Authorization": f"Bearer {token}"}
        limits = httpx.Limits(max_connections=1)
        async with httpx.AsyncClient(
            base_url=f"http://127.0.0.1:{port}", headers=headers, limits=limits, timeout=30
        ) as http:
            last: dict | None = None
            for i in range(requests):
                if time.perf_counter() > stop_at:
                    return
                if i % 10 == 1 and last is not None:  # every tenth: a retry of the last one
                    body = last
                else:
                    at = (n * 7 + i) % len(ids)
                    # Every ``reject_every``-th candidate is rejected by everyone: a share of
                    # the batch well inside the half-rejected cap, each one checked against it.
                    reject = reject_every and at % reject_every == 0
                    body = {
                        "candidate_id": ids[at],
                        "verdict": "reject" if reject else "accept",
                        "response_ms": 1000.0,
                        "idempotency_key": f"{tag}c{n}-{i}",
                    }
                t0 = time.perf_counter()
                response = await http.post("/api/verdicts", json=body)
                latencies.append(1000 * (time.perf_counter() - t0))
                if response.status_code in (200, 201):
                    acknowledged.add(body["idempotency_key"] + f"@{n}")
                else:
                    errors += 1
                last = body

    t0 = time.perf_counter()
    await asyncio.gather(*(client(n, t) for n, t in enumerate(tokens)))
    return Load(latencies, time.perf_counter() - t0, acknowledged, errors)


def uvicorn_stack() -> str:
    """Which HTTP parser and event loop uvicorn's "auto" picks here (both servers alike)."""
    import importlib.util

    http = "httptools" if importlib.util.find_spec("httptools") else "h11"
    loop = "uvloop" if importlib.util.find_spec("uvloop") else "asyncio"
    return f"{http}, {loop}"


def start(kind: str, port: int, data_dir: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, __file__, "--serve", kind, str(port), str(data_dir)],
        cwd=ROOT,
        env={**os.environ, "MUJOCO_GL": "osmesa"},
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            httpx.post(f"http://127.0.0.1:{port}/api/verdicts", json={}, timeout=1)
            return proc
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"{kind} server did not start")


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)


def check_store(data_dir: Path, acknowledged: set[str]) -> tuple[int, int]:
    """(lost, duplicated) acknowledged verdicts."""
    with sqlite3.connect(data_dir / "winnow.db") as db:
        keys = [k for (k,) in db.execute("select idempotency_key from verdicts")]
    stored = {}
    for key in keys:  # stored as "<labeler id>:<client key>"; labeler n + 1 is client n
        labeler, client_key = key.split(":", 1)
        tag = f"{client_key}@{int(labeler) - 1}"
        stored[tag] = stored.get(tag, 0) + 1
    lost = len(acknowledged - set(stored))
    duplicated = sum(n - 1 for n in stored.values())
    return lost, duplicated


def first_batch(task: str, budget: str, timeout_s: float) -> float | None:
    """Seconds from starting `winnow serve` on a fresh data folder to a batch awaiting verdicts."""
    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        cmd = [sys.executable, "-m", "server.cli", "serve", "--task", task, "--budget", budget]
        cmd += ["--port", str(port), "--data-dir", f"{tmp}/data"]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True, env={**os.environ}
        )
        try:
            line = ""
            while "token=" not in line:
                line = proc.stdout.readline()
                if not line and proc.poll() is not None:
                    raise RuntimeError("winnow serve exited")
            token = re.search(r"token=([\w-]+)", line).group(1)
            headers = {"Authorization": f"Bearer {token}"}
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", headers=headers) as http:
                while time.perf_counter() - t0 < timeout_s:
                    try:
                        episodes = http.get("/api/runs/1/episodes").json()
                        if any(e["state"] == "awaiting_verdicts" for e in episodes):
                            return time.perf_counter() - t0
                    except (httpx.TransportError, ValueError, TypeError):
                        pass
                    time.sleep(0.25)
            return None
        finally:
            proc.send_signal(2)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--requests", type=int, default=100, help="per client, at most")
    parser.add_argument("--seconds", type=float, default=30.0, help="per server, at most")
    parser.add_argument("--candidates", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs per server")
    parser.add_argument(
        "--reject-every",
        type=int,
        default=0,
        help="reject every n-th candidate (each rejection is checked against the half cap)",
    )
    parser.add_argument("--first-batch", nargs="*", default=["smoke"], help="budgets to time")
    parser.add_argument("--task", default="reacher-two-targets", help="task for the first batch")
    parser.add_argument("--first-batch-timeout", type=float, default=600.0)
    parser.add_argument("--serve", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve[0], int(args.serve[1]), args.serve[2])
        return

    results: dict[str, list[Load]] = {"noop": [], "winnow": []}
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        fixture = prepare_store(data_dir, clients=args.clients, candidates=args.candidates)
        tokens, ids = fixture.tokens, fixture.candidate_ids
        # Alternate the two servers: this machine's speed drifts within minutes.
        for repeat in range(args.repeats):
            for kind in ("noop", "winnow"):
                port = free_port()
                proc = start(kind, port, data_dir)
                try:
                    results[kind].append(
                        asyncio.run(
                            load(
                                port,
                                tokens,
                                ids,
                                requests=args.requests,
                                seconds=args.seconds,
                                tag=f"r{repeat}",
                                reject_every=args.reject_every,
                            )
                        )
                    )
                finally:
                    stop(proc)
        acknowledged = set().union(*(r.acknowledged for r in results["winnow"]))
        lost, duplicated = check_store(data_dir, acknowledged)

    def median(kind: str, metric) -> float:
        return statistics.median(metric(r) for r in results[kind])

    def ratio(metric) -> float:
        pairs = zip(results["winnow"], results["noop"], strict=True)
        return statistics.median(metric(w) / metric(b) for w, b in pairs)

    print(f"## Server ({datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()})")  # fmt: skip
    print()
    print(
        f"    python benchmarks/server.py --clients {args.clients} --requests {args.requests} "
        f"--repeats {args.repeats}"
        + (f" --reject-every {args.reject_every}" if args.reject_every else "")
    )
    print()
    print(
        f"{args.clients} concurrent clients on loopback, single verdicts, uvicorn defaults "
        f"({uvicorn_stack()}); medians of {args.repeats} alternating runs:"
    )
    print()
    print("| server | requests | verdicts/s | p50 ms | p99 ms | errors |")
    print("|---|---|---|---|---|---|")
    p50, p99 = (lambda r: r.pct(0.5)), (lambda r: r.pct(0.99))
    print(
        f"| ratio Winnow / do-nothing | | {ratio(lambda r: r.rate):.2f} | {ratio(p50):.2f} "
        f"| {ratio(p99):.2f} | |"
    )
    for name, kind in (("Winnow `POST /api/verdicts`", "winnow"), ("do-nothing", "noop")):
        count = sum(len(r.latencies_ms) for r in results[kind])
        errors = sum(r.errors for r in results[kind])
        print(
            f"| {name} | {count} | {median(kind, lambda r: r.rate):.0f} "
            f"| {median(kind, p50):.1f} | {median(kind, p99):.1f} | {errors} |"
        )
    print()
    print(f"Acknowledged verdicts lost: {lost}; duplicated: {duplicated} "
          f"(of {len(acknowledged)} distinct keys, every tenth request a retry).")  # fmt: skip
    for budget in args.first_batch:
        seconds = first_batch(args.task, budget, args.first_batch_timeout)
        shown = f"{seconds:.1f} s" if seconds is not None else f"> {args.first_batch_timeout} s"
        print()
        print(f"`winnow serve --task {args.task} --budget {budget}` to first batch: {shown}")


if __name__ == "__main__":
    main()
