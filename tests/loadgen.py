"""Load and crash harness for the verdict API, shared by the tests and the benchmarks.

A real ``winnow serve`` (no worker, no replay) runs in a subprocess on loopback. Each simulated
labeler has its own token and connection and posts single verdicts with idempotency keys; a
fraction are retried after their answer (as after a lost acknowledgement) and a fraction are
sent twice at once (a double click). Afterwards :func:`check_store` reads the store directly:
every acknowledged verdict must be there exactly once.

    from tests.loadgen import prepare_store, ServerProcess, run_load, check_store
"""

from __future__ import annotations

import asyncio
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
MIB = 1 << 20


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass(frozen=True)
class Fixture:
    """What :func:`prepare_store` made: one token per client, and the candidates to judge."""

    tokens: list[str]
    labeler_ids: list[int]
    candidate_ids: list[int]


def prepare_store(
    data_dir: Path, *, clients: int, candidates: int, url: str | None = None
) -> Fixture:
    """A run whose episode 1 awaits verdicts on ``candidates``; a labeler per client."""
    from server.auth import new_token, token_hash
    from server.routes.runs import new_run
    from trainer.config import TransferConfig
    from trainer.run import open_store
    from trainer.store import (
        CandidateCreate,
        add_candidates,
        create_episode,
        create_labeler,
        grant_run,
    )
    from trainer.types import CandidateSource, EpisodeState

    factory = open_store(data_dir, url)
    config = TransferConfig(task="mountaincar-two-peaks", budget="smoke", render=False)
    run = new_run(factory, config, data_dir=data_dir)
    tokens, labeler_ids = [], []
    with factory.begin() as session:
        episode = create_episode(session, run.id, 1, state=EpisodeState.AWAITING_VERDICTS)
        records = add_candidates(
            session,
            episode.id,
            [
                CandidateCreate(
                    index=i,
                    source=CandidateSource.GENERATED,
                    traj_path=f"episodes/1/trajectories/{i:04d}.npz",
                    length=100,
                    true_basic_cost=0.0,
                    true_target_cost=0.0,
                )
                for i in range(candidates)
            ],
        )
        for c in range(clients):
            token = new_token()
            labeler = create_labeler(
                session, f"load-{c}", role="labeler", token_hash=token_hash(token)
            )
            grant_run(session, labeler.id, run.id)
            tokens.append(token)
            labeler_ids.append(labeler.id)
    factory.kw["bind"].dispose()
    return Fixture(tokens, labeler_ids, [r.id for r in records])


class ServerProcess:
    """``winnow serve --no-worker`` on a free loopback port, in its own process group."""

    def __init__(self, data_dir: Path, *, url: str | None = None, log: Path | None = None):
        self.data_dir, self.url, self.log = data_dir, url, log
        self.port = free_port()
        self.proc: subprocess.Popen | None = None

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout_s: float = 60) -> ServerProcess:
        env = {**os.environ, "WINNOW_DEFAULT_RUN": "false", "WINNOW_REPLAY": "false"}
        env["MUJOCO_GL"] = env.get("MUJOCO_GL", "osmesa")
        if self.url:
            env["WINNOW_DATABASE_URL"] = self.url
        cmd = [sys.executable, "-m", "server.cli", "serve", "--no-worker"]
        cmd += ["--data-dir", str(self.data_dir), "--port", str(self.port)]
        out = open(self.log, "ab") if self.log else subprocess.DEVNULL  # noqa: SIM115
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"winnow serve exited with {self.proc.returncode}")
            try:
                if httpx.get(f"{self.base_url}/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.kill()
        raise RuntimeError(f"winnow serve did not answer within {timeout_s} s")

    def kill(self) -> None:
        """``kill -9`` of the whole process group (no clean-up runs)."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill()

    def rss_mib(self) -> float:
        """Resident memory of the server process, from /proc."""
        assert self.proc is not None
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        raise RuntimeError("no VmRSS")

    def __enter__(self) -> ServerProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass
class LoadResult:
    """What the clients saw. Keys in ``acknowledged`` are ``(labeler index, client key)``."""

    acknowledged: set[tuple[int, str]] = field(default_factory=set)
    sent: set[tuple[int, str]] = field(default_factory=set)
    statuses: Counter = field(default_factory=Counter)
    latencies_ms: list[float] = field(default_factory=list)
    transport_errors: int = 0
    locked: int = 0  # answers that mention "database is locked"
    seconds: float = 0.0

    @property
    def server_errors(self) -> int:
        return sum(n for code, n in self.statuses.items() if code >= 500)

    @property
    def requests(self) -> int:
        return sum(self.statuses.values()) + self.transport_errors

    def pct(self, q: float) -> float:
        values = sorted(self.latencies_ms)
        return values[min(len(values) - 1, int(q * len(values)))] if values else float("nan")


async def run_load(
    base_url: str,
    fixture: Fixture,
    *,
    per_client: int,
    tag: str,
    retry_frac: float = 0.10,
    double_frac: float = 0.05,
    seconds: float = 600.0,
    seed: int = 0,
    result: LoadResult | None = None,
) -> LoadResult:
    """Each client posts ``per_client`` verdicts (or until ``seconds`` pass or the server dies).

    One in five candidates is rejected by everyone, the others accepted, so no request runs
    into the half-rejected limit: every refusal would be a fault. ``result``, when given, is
    filled as the answers come (a crash trial watches it), and returned.
    """
    result = LoadResult() if result is None else result
    stop_at = time.monotonic() + seconds
    ids = fixture.candidate_ids

    async def post(http: httpx.AsyncClient, n: int, body: dict) -> int | None:
        """The answer's status, or None when the server is unreachable."""
        t0 = time.perf_counter()
        try:
            response = await http.post("/api/verdicts", json=body)
        except httpx.TransportError:
            result.transport_errors += 1
            return None
        result.latencies_ms.append(1000 * (time.perf_counter() - t0))
        result.statuses[response.status_code] += 1
        if "locked" in response.text:
            result.locked += 1
        if response.status_code in (200, 201):
            result.acknowledged.add((n, body["idempotency_key"]))
        return response.status_code

    async def client(n: int, token: str) -> None:
        rng = random.Random(f"{seed}-{tag}-{n}")
        headers = {"Authorization": f"Bearer {token}"}
        async with httpx.AsyncClient(
            base_url=base_url,
            headers=headers,
            limits=httpx.Limits(max_connections=2),
            timeout=30,
        ) as http:
            for i in range(per_client):
                if time.monotonic() > stop_at:
                    return
                index = (n * 7 + i) % len(ids)
                body = {
                    "candidate_id": ids[index],
                    "verdict": "reject" if index % 5 == 0 else "accept",
                    "response_ms": float(rng.randint(300, 5000)),
                    "idempotency_key": f"{tag}-{n}-{i}",
                }
                result.sent.add((n, body["idempotency_key"]))
                if rng.random() < double_frac:
                    answers = await asyncio.gather(post(http, n, body), post(http, n, body))
                else:
                    answers = [await post(http, n, body)]
                if rng.random() < retry_frac:
                    answers.append(await post(http, n, body))
                if None in answers:
                    return  # the server is gone (a crash trial): this client stops

    t0 = time.perf_counter()
    await asyncio.gather(*(client(n, t) for n, t in enumerate(fixture.tokens)))
    result.seconds = time.perf_counter() - t0
    return result


@dataclass(frozen=True)
class StoreCheck:
    lost: int  # acknowledged but not stored
    duplicated: int  # stored more than once under one key
    stored: int
    integrity: str  # SQLite's PRAGMA integrity_check ("ok"), or "n/a"


def check_store(
    data_dir: Path, fixture: Fixture, acknowledged: set[tuple[int, str]], url: str | None = None
) -> StoreCheck:
    """Compare what clients were told with what the store holds, reading it directly."""
    from sqlalchemy import create_engine, text

    from trainer.store import sqlite_url

    engine = create_engine(url or sqlite_url(data_dir))
    try:
        with engine.connect() as conn:
            keys = [k for (k,) in conn.execute(text("select idempotency_key from verdicts"))]
            integrity = "n/a"
            if engine.dialect.name == "sqlite":
                integrity = conn.execute(text("pragma integrity_check")).scalar_one()
    finally:
        engine.dispose()
    index_of = {labeler: n for n, labeler in enumerate(fixture.labeler_ids)}
    stored: Counter = Counter()
    for key in keys:  # stored as "<labeler id>:<client key>"
        labeler, client_key = key.split(":", 1)
        stored[(index_of.get(int(labeler), -1), client_key)] += 1
    return StoreCheck(
        lost=len(acknowledged - set(stored)),
        duplicated=sum(n - 1 for n in stored.values()),
        stored=len(keys),
        integrity=integrity,
    )


def crash_trial(
    data_dir: Path,
    fixture: Fixture,
    *,
    tag: str,
    kill_after_s: float,
    per_client: int,
    url: str | None = None,
    log: Path | None = None,
) -> tuple[LoadResult, StoreCheck]:
    """Load a fresh server, ``kill -9`` it ``kill_after_s`` after its first acknowledged
    verdict, restart it, check the store.

    Timed from the first acknowledgement, not from the start of the load, so that a slow
    machine (or a slow database) still has verdicts in flight and acknowledged when the kill
    comes: timed from the start, a loaded CI machine once acknowledged none in three trials.
    Returns what the clients saw and the check made after the restart (the restarted server
    must answer a health check on the same store first).
    """
    server = ServerProcess(data_dir, url=url, log=log).start()

    async def load_then_kill() -> LoadResult:
        load = LoadResult()

        async def killer() -> None:
            deadline = time.monotonic() + 60.0
            while not load.acknowledged and time.monotonic() < deadline:
                await asyncio.sleep(0.01)
            await asyncio.sleep(kill_after_s)
            await asyncio.to_thread(server.kill)

        await asyncio.gather(
            run_load(server.base_url, fixture, per_client=per_client, tag=tag, result=load),
            killer(),
        )
        return load

    try:
        load = asyncio.run(load_then_kill())
    finally:
        server.kill()
    with ServerProcess(data_dir, url=url, log=log):
        check = check_store(data_dir, fixture, load.acknowledged, url)
    return load, check


@dataclass
class WorkerCrashReport:
    """What happened to a transfer run whose process was killed ``kill -9`` again and again."""

    killed_in: list[str] = field(default_factory=list)  # the episode phase at each kill
    offered_without_clip: list[int] = field(default_factory=list)  # candidate ids, ever
    batch_sizes: dict[int, int] = field(default_factory=dict)  # episode index -> candidates
    episodes_selected: int = 0
    run_state: str = ""
    missing_files: list[str] = field(default_factory=list)
    integrity: str = ""
    expected_batch: int = 0


def _watch_offers(db: Path, report: WorkerCrashReport) -> None:
    """Every candidate of an episode that awaits verdicts must have its clip and poster."""
    import sqlite3

    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
    except sqlite3.OperationalError:
        return
    try:
        rows = conn.execute(
            "select c.id, c.clip_path, c.poster_path, r.artifacts_dir from candidates c "
            "join episodes e on e.id = c.episode_id join runs r on r.id = e.run_id "
            "where e.state = 'awaiting_verdicts' and c.source = 'generated'"
        ).fetchall()
    except sqlite3.OperationalError:  # no tables yet
        rows = []
    finally:
        conn.close()
    for candidate_id, clip, poster, folder in rows:
        root = db.parent / folder
        whole = clip and poster and (root / clip).is_file() and (root / poster).is_file()
        if not whole and candidate_id not in report.offered_without_clip:
            report.offered_without_clip.append(candidate_id)


def _run_state(db: Path) -> str | None:
    """The state of the store's one run (None before it exists)."""
    import sqlite3

    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as conn:
            rows = conn.execute("select state from runs").fetchall()
    except sqlite3.OperationalError:
        return None
    if len(rows) > 1:
        raise RuntimeError(f"{len(rows)} runs in {db}: the restarts must resume one run")
    return rows[0][0] if rows else None


def _phase(db: Path) -> str:
    import sqlite3

    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as conn:
            row = conn.execute(
                'select "index", state from episodes order by "index" desc limit 1'
            ).fetchone()
    except sqlite3.OperationalError:
        return "starting"
    return "starting" if row is None else f"episode {row[0]} {row[1]}"


def worker_crash_run(
    data_dir: Path,
    *,
    kills: int,
    seed: int,
    task: str = "mountaincar-two-peaks",
    kill_window_s: tuple[float, float] = (2.0, 12.0),
    timeout_s: float = 900.0,
) -> WorkerCrashReport:
    """``winnow train --emulator`` (smoke budget, clips on), killed ``kills`` times at random
    moments and started again each time with the same command, then run to the end.

    A watcher polls the store every 50 ms: no candidate may ever be offered (its episode
    awaiting verdicts) without its clip and poster on disk. At the end each episode must have
    exactly one batch of the budget's size and the run must be done.
    """
    import sqlite3
    import threading

    from trainer.config import BUDGETS

    rng = random.Random(seed)
    cmd = [sys.executable, "-m", "server.cli", "train", "--task", task, "--emulator"]
    cmd += ["--budget", "smoke", "--data-dir", str(data_dir), "--seed", str(seed)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    db = data_dir / "winnow.db"
    report = WorkerCrashReport()
    stop = threading.Event()

    def watch() -> None:
        while not stop.wait(0.05):
            if db.exists():
                _watch_offers(db, report)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    deadline = time.monotonic() + timeout_s
    try:
        for _ in range(kills):
            proc = subprocess.Popen(
                cmd,
                cwd=ROOT,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            time.sleep(rng.uniform(*kill_window_s))
            if proc.poll() is not None:
                break  # it finished before the kill
            report.killed_in.append(_phase(db))
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
            if _run_state(db) == "done":
                break  # killed after the run had finished (while writing its report)
        if _run_state(db) != "done":
            done = subprocess.run(
                cmd,
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=max(1.0, deadline - time.monotonic()),
            )
            if done.returncode != 0:
                raise RuntimeError(f"the last run failed: {done.stderr[-2000:]}")
    finally:
        stop.set()
        watcher.join(timeout=5)
    _watch_offers(db, report)
    expected = BUDGETS["smoke"].candidates
    with sqlite3.connect(db) as conn:
        report.integrity = conn.execute("pragma integrity_check").fetchone()[0]
        (report.run_state,) = conn.execute("select state from runs").fetchone()
        for index, count in conn.execute(
            'select e."index", count(c.id) from episodes e left join candidates c '
            "on c.episode_id = e.id and c.source = 'generated' where e.\"index\" > 0 "
            'group by e.id order by e."index"'
        ):
            report.batch_sizes[index] = count
        (report.episodes_selected,) = conn.execute(
            "select count(*) from episodes where state = 'selected' and \"index\" > 0"
        ).fetchone()
        for clip, poster, traj, folder in conn.execute(
            "select c.clip_path, c.poster_path, c.traj_path, r.artifacts_dir from candidates c "
            "join episodes e on e.id = c.episode_id join runs r on r.id = e.run_id "
            "where c.source = 'generated'"
        ):
            for rel in (clip, poster, traj):
                if not rel or not (data_dir / folder / rel).is_file():
                    report.missing_files.append(str(rel))
    report.expected_batch = expected
    return report


def chunks(total: int, size: int = MIB):
    """A streamed (chunked) body of ``total`` bytes, made as it is sent."""
    block = b"[" + b"1," * (size // 2 - 1) + b"1"
    sent = 0
    while sent < total:
        piece = block[: min(size, total - sent)]
        sent += len(piece)
        yield piece


def declared_body(port: int, route: str, token: str, length: int) -> tuple[int, bytes]:
    """Send headers declaring a body of ``length`` bytes and only 1 KiB of it; the answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        head = (
            f"POST {route} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {length}\r\n\r\n"
        )
        sock.sendall(head.encode() + b"[" * 1024)
        answer = b""
        while b"\r\n\r\n" not in answer or not answer.rstrip().endswith(b"}"):
            piece = sock.recv(65536)
            if not piece:
                break
            answer += piece
    return int(answer.split(b" ", 2)[1]), answer
