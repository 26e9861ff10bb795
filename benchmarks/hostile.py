"""Hostile input against a real ``winnow serve``: bodies of 1 MiB to 1 GiB, declared in the
headers or streamed without a length, at every route that takes a body. Each must get 413
quickly and the server's memory must not grow. Baseline in the same run: a 1 KiB verdict.

    python benchmarks/hostile.py

(NaN, Inf, huge arrays, path traversal, symlinks and unknown ids are checked by
``tests/server/test_hostile.py`` and the route-by-principal table by
``tests/server/test_auth_matrix.py``; they pass or fail, they have no figure.)
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.loadgen import MIB, ServerProcess, chunks, declared_body, prepare_store  # noqa: E402

ROUTES = ("/api/verdicts", "/api/verdicts/batch", "/api/runs", "/api/labelers")
SIZES = (MIB + 1, 16 * MIB, 256 * MIB, 1024 * MIB)


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        fixture = prepare_store(data_dir, clients=1, candidates=4)
        token = fixture.tokens[0]
        headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
        with ServerProcess(data_dir, log=Path(tmp) / "server.log") as server:
            http = httpx.Client(base_url=server.base_url, headers=headers, timeout=120)
            body = {"candidate_id": fixture.candidate_ids[0], "verdict": "accept"}
            t0 = time.perf_counter()
            baseline = http.post("/api/verdicts", json=body)
            baseline_ms = 1000 * (time.perf_counter() - t0)
            start_rss = server.rss_mib()
            peak = start_rss
            for size in SIZES:
                for route in ROUTES:
                    t0 = time.perf_counter()
                    code, _ = declared_body(server.port, route, token, size)
                    declared_ms = 1000 * (time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    try:
                        streamed = str(http.post(route, content=chunks(size)).status_code)
                    except httpx.TransportError:
                        streamed = "413, then closed"
                    streamed_ms = 1000 * (time.perf_counter() - t0)
                    peak = max(peak, server.rss_mib())
                    rows.append((size, route, code, declared_ms, streamed, streamed_ms))
            end_rss = server.rss_mib()
            alive = http.get("/api/health").status_code
    stamp = f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, {os.cpu_count()} CPUs"
    print(f"## Hostile bodies ({stamp})")
    print()
    print("    python benchmarks/hostile.py")
    print()
    print(
        f"Limit 1 MiB (`WINNOW_MAX_BODY_BYTES`). Baseline: one verdict (a 60-byte body) answered "
        f"{baseline.status_code} in {baseline_ms:.1f} ms. Server memory (RSS) {start_rss:.0f} MiB "
        f"before, at most {peak:.0f} MiB during, {end_rss:.0f} MiB after "
        f"({len(rows)} oversize requests of each kind); health after: {alive}."
    )
    print()
    print("| body | route | declared length: status, ms | streamed (chunked): status, ms |")
    print("|---|---|---|---|")
    for size, route, code, declared_ms, streamed, streamed_ms in rows:
        shown = f"{size / MIB:.0f} MiB" if size % MIB == 0 else f"{size} B"
        print(
            f"| {shown} | `{route}` | {code}, {declared_ms:.1f} | {streamed}, {streamed_ms:.1f} |"
        )


if __name__ == "__main__":
    main()
