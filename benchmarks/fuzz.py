"""Fuzzing at benchmark scale: ``tests/server/test_fuzz.py`` (schemathesis, in process) with
``--examples`` generated requests per operation, each sent as the admin and again anonymously.

    python benchmarks/fuzz.py                  # 1,000 examples per operation
    python benchmarks/fuzz.py --examples 100   # a quick look

Prints a markdown section for ``benchmarks/RESULTS.md``: per operation, the requests sent and
the answers seen, and the failures (server errors, answers that break the schema, anonymous
requests let in), which must be 0.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=1000, help="per operation")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "fuzz.json"
        env = {
            **os.environ,
            "MUJOCO_GL": "osmesa",
            "WINNOW_FUZZ_EXAMPLES": str(args.examples),
            "WINNOW_FUZZ_REPORT": str(report),
        }
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             "tests/server/test_fuzz.py"],
            cwd=ROOT, env=env, capture_output=True, text=True,
        )  # fmt: skip
        seconds = time.perf_counter() - t0
        rows = json.loads(report.read_text()) if report.exists() else []
    summary = re.findall(r"(\d+) (passed|failed)", done.stdout)
    outcome = {kind: int(n) for n, kind in summary}
    by_op: dict[str, dict[str, Counter]] = defaultdict(lambda: defaultdict(Counter))
    for row in rows:
        by_op[row["operation"]][row["who"]][row["status"]] += row["n"]
    documented = {op: v for op, v in by_op.items() if set(v["admin"]) != {405}}
    undocumented = sum(sum(v["admin"].values()) for op, v in by_op.items() if op not in documented)
    stamp = f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, {os.cpu_count()} CPUs"
    print(f"## Fuzzing ({stamp}, {seconds:.0f} s)")
    print()
    print(f"    python benchmarks/fuzz.py --examples {args.examples}")
    print()
    print(
        f"schemathesis {version('schemathesis')} (hypothesis {version('hypothesis')}) in "
        f"process against the OpenAPI schema, up to {args.examples} examples per operation "
        "(valid and invalid), each sent as the admin and again with no token; checks: no 5xx, "
        "status code, content type and body as the schema says, and no anonymous request past "
        "authentication. Operations passed: "
        f"**{outcome.get('passed', 0)}**, failed: **{outcome.get('failed', 0)}**."
    )
    print()
    print("| operation | requests (admin) | admin's answers | anonymous answers |")
    print("|---|---|---|---|")
    total = 0
    for op in sorted(documented):
        admin, anonymous = documented[op]["admin"], documented[op]["anonymous"]
        total += sum(admin.values()) + sum(anonymous.values())
        print(f"| `{op}` | {sum(admin.values())} | {fmt(admin)} | {fmt(anonymous)} |")
    print()
    print(
        f"{total} requests to the {len(documented)} operations, and {undocumented} with "
        "methods the schema does not list (all 405)."
    )
    if done.returncode != 0:
        print()
        print("Failures:")
        print()
        print("```")
        print(done.stdout[-4000:])
        print("```")


def fmt(counts: Counter) -> str:
    return ", ".join(f"{code}: {n}" for code, n in sorted(counts.items()))


def version(name: str) -> str:
    from importlib.metadata import version as v

    return v(name)


if __name__ == "__main__":
    main()
