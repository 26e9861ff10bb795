"""Nothing lost: load, server crashes and worker crashes at full scale (issue: load, fault and
hostile-input tests). The CI runs the same harness (``tests/loadgen.py``) at a smaller scale.

1. Load: 32 labelers x 250 verdicts against a real ``winnow serve`` (SQLite), 10 % retried
   with the same idempotency key after their answer, 5 % sent twice at once. Baseline in the
   same run: the same clients against a do-nothing FastAPI endpoint (``benchmarks/server.py``).
2. Server crashes: ``kill -9`` of the server at a random moment during that load, then a
   restart on the same store, ``--trials`` times: every acknowledged verdict is there exactly
   once, and ``PRAGMA integrity_check`` says ok.
3. Worker crashes: ``winnow train --emulator`` (smoke budget, clips on) killed ``--worker-kills``
   times at random moments, then run to the end, for ``--worker-runs`` seeds.

    python benchmarks/faults.py                      # about 10-15 minutes on 2 cores
    python benchmarks/faults.py --trials 5 --worker-runs 1   # a quick look

Prints a markdown section for ``benchmarks/RESULTS.md`` and writes a plot of the acknowledged
and stored verdicts per crash trial.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import random
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.loadgen import (  # noqa: E402
    ServerProcess,
    check_store,
    crash_trial,
    free_port,
    prepare_store,
    run_load,
    worker_crash_run,
)

FIGURES = ROOT / "benchmarks" / "figures"


def noop_server(port: int) -> subprocess.Popen:
    """The do-nothing endpoint of ``benchmarks/server.py`` in its own process."""
    import httpx

    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "benchmarks" / "server.py"), "--serve", "noop", str(port), "-"],
        cwd=ROOT,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            httpx.post(f"http://127.0.0.1:{port}/api/verdicts", json={}, timeout=1)
            return proc
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("the do-nothing server did not start")


def load_section(args: argparse.Namespace, tmp: Path) -> list[str]:
    data_dir = tmp / "load"
    fixture = prepare_store(data_dir, clients=args.clients, candidates=args.candidates)
    with ServerProcess(data_dir, log=tmp / "server.log") as server:
        ours = asyncio.run(run_load(server.base_url, fixture, per_client=args.verdicts, tag="load"))
    check = check_store(data_dir, fixture, ours.acknowledged)
    port = free_port()
    proc = noop_server(port)
    try:
        base = asyncio.run(
            run_load(f"http://127.0.0.1:{port}", fixture, per_client=args.verdicts, tag="noop")
        )
    finally:
        proc.terminate()
        proc.wait(timeout=15)

    def rate(result) -> float:
        return result.requests / result.seconds

    statuses = ", ".join(f"{code}: {n}" for code, n in sorted(ours.statuses.items()))
    return [
        f"{args.clients} labelers x {args.verdicts} verdicts, 10 % retried with the same key, "
        "5 % sent twice at once, one connection pair per labeler, loopback:",
        "",
        '| server | requests | verdicts/s | p50 ms | p99 ms | 5xx | "database is locked" |',
        "|---|---|---|---|---|---|---|",
        f"| ratio Winnow / do-nothing | | {rate(ours) / rate(base):.2f} "
        f"| {ours.pct(0.5) / base.pct(0.5):.2f} | {ours.pct(0.99) / base.pct(0.99):.2f} | | |",
        f"| Winnow (SQLite) | {ours.requests} | {ours.requests / ours.seconds:.0f} "
        f"| {ours.pct(0.5):.1f} | {ours.pct(0.99):.1f} | {ours.server_errors} | {ours.locked} |",
        f"| do-nothing | {base.requests} | {base.requests / base.seconds:.0f} "
        f"| {base.pct(0.5):.1f} | {base.pct(0.99):.1f} | {base.server_errors} | |",
        "",
        f"Answers: {statuses}; transport errors {ours.transport_errors}. Keys sent "
        f"{len(ours.sent)}, acknowledged {len(ours.acknowledged)}, stored {check.stored}: "
        f"**lost {check.lost}, duplicated {check.duplicated}**, integrity_check {check.integrity}.",
    ]


def crash_section(args: argparse.Namespace, tmp: Path) -> tuple[list[str], list[dict]]:
    data_dir = tmp / "crash"
    fixture = prepare_store(data_dir, clients=args.clients, candidates=args.candidates)
    rng = random.Random(args.seed)
    rows, all_acked, stored_before = [], set(), 0
    for trial in range(args.trials):
        kill_after = rng.uniform(0.5, 6.0)
        load, check = crash_trial(
            data_dir,
            fixture,
            tag=f"t{trial}",
            kill_after_s=kill_after,
            per_client=args.verdicts,
            log=tmp / "crash.log",
        )
        all_acked |= load.acknowledged
        stored, stored_before = check.stored - stored_before, check.stored
        rows.append(
            {
                "trial": trial,
                "kill_after_s": kill_after,
                "sent": len(load.sent),
                "acknowledged": len(load.acknowledged),
                "stored": stored,  # this trial's verdicts
                "lost": check.lost,
                "duplicated": check.duplicated,
                "server_errors": load.server_errors,
                "locked": load.locked,
                "integrity": check.integrity,
                "mid_load": load.transport_errors > 0,
            }
        )
        print(f"crash trial {trial}: {rows[-1]}", file=sys.stderr)
    final = check_store(data_dir, fixture, all_acked)
    lost = sum(r["lost"] for r in rows)
    dup = sum(r["duplicated"] for r in rows)
    bad = sum(r["integrity"] != "ok" for r in rows)
    kills = [r["kill_after_s"] for r in rows]
    errors = sum(r["server_errors"] + r["locked"] for r in rows)
    lines = [
        f"`kill -9` of the server (its whole process group) at a random moment 0.5-6 s after "
        f"the first acknowledged verdict of the load above, {args.trials} trials on one store, "
        "each followed by a restart and a direct read of the store:",
        "",
        "| trials | killed mid-load | killed after (s) | acknowledged | lost | duplicated "
        "| 5xx or locked | integrity_check not ok |",
        "|---|---|---|---|---|---|---|---|",
        f"| {args.trials} | {sum(r['mid_load'] for r in rows)} | {min(kills):.1f}-"
        f"{max(kills):.1f} | {len(all_acked)} | **{lost}** | **{dup}** "
        f"| {errors} | {bad} |",
        "",
        f"After the last trial the store holds {final.stored} verdicts; every one of the "
        f"{len(all_acked)} acknowledged ones is among them (lost {final.lost}).",
    ]
    return lines, rows


def worker_section(args: argparse.Namespace, tmp: Path) -> list[str]:
    lines = [
        f"`winnow train --task mountaincar-two-peaks --emulator --budget smoke` (clips on), "
        f"`kill -9` {args.worker_kills} times at random moments 2-12 s after each start, then "
        "run to the end; a watcher reads the store every 50 ms:",
        "",
        "| seed | killed while | run | batches (size) | offered without clip | missing files "
        "| integrity |",
        "|---|---|---|---|---|---|---|",
    ]
    for seed in range(args.worker_runs):
        report = worker_crash_run(tmp / f"worker-{seed}", kills=args.worker_kills, seed=100 + seed)
        sizes = sorted(set(report.batch_sizes.values()))
        lines.append(
            f"| {100 + seed} | {'; '.join(report.killed_in)} | {report.run_state} "
            f"| {len(report.batch_sizes)} ({', '.join(map(str, sizes))}; budget "
            f"{report.expected_batch}) | {len(report.offered_without_clip)} "
            f"| {len(report.missing_files)} | {report.integrity} |"
        )
        print(lines[-1], file=sys.stderr)
    return lines


def plot(rows: list[dict]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.2))
    trials = [r["trial"] for r in rows]
    ax.bar(trials, [r["sent"] for r in rows], color="#ddd", label="sent")
    ax.bar(trials, [r["acknowledged"] for r in rows], color="#4c72b0", label="acknowledged")
    ax.plot(
        trials, [r["stored"] for r in rows], "o", color="#dd8452", label="stored (after restart)"
    )
    ax.set_xticks(trials)
    ax.set_xlabel("crash trial")
    ax.set_ylabel("verdicts in the trial")
    ax.set_title("kill -9 of the server during load: every acknowledged verdict is stored")
    ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "faults_crash_trials.png"
    fig.savefig(path, dpi=120)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--verdicts", type=int, default=250, help="per labeler")
    parser.add_argument("--candidates", type=int, default=256)
    parser.add_argument("--trials", type=int, default=20, help="server crash trials")
    parser.add_argument("--worker-runs", type=int, default=3)
    parser.add_argument("--worker-kills", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        load = load_section(args, tmp)
        crashes, rows = crash_section(args, tmp)
        workers = worker_section(args, tmp) if args.worker_runs else []
    figure = plot(rows)
    stamp = f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, {os.cpu_count()} CPUs"
    print(f"## Faults ({stamp}, {time.perf_counter() - t0:.0f} s)")
    print()
    print(
        f"    python benchmarks/faults.py --clients {args.clients} --verdicts {args.verdicts} "
        f"--trials {args.trials} --worker-runs {args.worker_runs} "
        f"--worker-kills {args.worker_kills}"
    )
    print()
    for block in (load, crashes, workers):
        print("\n".join(block))
        print()
    print(f"![crash trials]({figure.relative_to(ROOT / 'benchmarks')})")


if __name__ == "__main__":
    main()
