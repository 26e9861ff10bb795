"""Transfer benchmark: target return per episode, several seeds, against the references.

For each task and seed it runs `winnow train --emulator` in its own data folder (two at a
time, one per core; rerunning the command resumes unfinished runs and reuses finished ones),
then reads every episode's stats from the store and reports, per episode, the mean and spread
over seeds of the transfer score

    (C_tar(basic expert) - C_tar(pi)) / (C_tar(basic expert) - C_tar(oracle)),

the verdicts used and the wall time, next to the basic expert, the PPO oracle trained on
c_tar (with its learning curve against environment steps: from random initialization, the
random-init baseline, unless the task starts its oracle from a mode expert) and an untrained
random policy.

    python benchmarks/transfer.py --out benchmarks/out/transfer [--seeds 0 1 2] [--no-render]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sqlite3
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trainer.config import BUDGETS  # noqa: E402
from trainer.experts import oracle_start, shipped_dir  # noqa: E402
from trainer.report import References  # noqa: E402
from trainer.tasks import get_task  # noqa: E402

log = logging.getLogger("benchmarks.transfer")
TASKS = ("mountaincar-two-peaks", "reacher-two-targets")


def run_one(
    task: str, seed: int, out: Path, *, budget: str, render: bool, extra: list[str]
) -> Path:
    data = out / f"{task}-seed{seed}"
    if finished(data):
        log.info("%s seed %d: finished earlier, reusing it", task, seed)
        return data
    cmd = [
        sys.executable,
        "-m",
        "server.cli",
        "train",
        "--task",
        task,
        "--emulator",
        "--budget",
        budget,
        "--seed",
        str(seed),
        "--data-dir",
        str(data),
        *extra,
    ]
    if not render:
        cmd.append("--no-render")
    data.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with open(data / "train.log", "a") as logfile:
        subprocess.run(
            cmd,
            check=True,
            cwd=ROOT,
            stdout=logfile,
            stderr=subprocess.STDOUT,
            env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")},
        )
    log.info("%s seed %d done in %.0f s", task, seed, time.perf_counter() - start)
    return data


def finished(data: Path) -> bool:
    """Whether the data folder's store holds a finished run."""
    if not (data / "winnow.db").exists():
        return False
    with sqlite3.connect(data / "winnow.db") as db:
        return db.execute("select count(*) from runs where state = 'done'").fetchone()[0] > 0


def episodes(data: Path) -> list[dict]:
    """Stats of the selected episodes of the data folder's (single) finished run."""
    with sqlite3.connect(data / "winnow.db") as db:
        run = db.execute("select max(id) from runs where state = 'done'").fetchone()[0]
        rows = db.execute(
            'select stats from episodes where run_id = ? and "index" > 0 and state = ? '
            'order by "index"',
            (run, "selected"),
        ).fetchall()
        # The true target cost of each episode's accepted candidates (B_i without put-back).
        accepted = dict(
            db.execute(
                'select e."index", avg(c.true_target_cost) from selections s '
                "join candidates c on s.candidate_id = c.id "
                "join episodes e on s.episode_id = e.id "
                "where e.run_id = ? and e.state = ? and s.reason = 'accepted' "
                'group by e."index"',
                (run, "selected"),
            ).fetchall()
        )
    stats = [json.loads(r[0]) for r in rows]
    for episode in stats:
        episode["accepted_target_cost"] = accepted.get(episode["episode"])
    return stats


def random_policy_cost(task_name: str, n: int = 50, *, basic: bool = False) -> float:
    """Mean target (or, with ``basic``, basic) cost of uniformly random actions."""
    from trainer.rollout import rollout

    task = get_task(task_name)
    env = task.make_env()
    rng = np.random.default_rng(0)
    space = env.action_space
    trajs = rollout(
        task, lambda obs: rng.uniform(space.low, space.high, (len(obs), space.shape[0])), n, rng
    )
    return float(np.mean([t.basic_cost if basic else t.target_cost for t in trajs]))


def _mean_of(values: list) -> float | None:
    """Mean of ``values``, or None where any is missing (an episode none of whose
    candidates was accepted, e.g. every verdict skipped)."""
    return None if any(v is None for v in values) else float(np.mean(values))


def summarize(
    task_name: str, runs: list[list[dict]], budget: str, seeds: list[int] | None = None
) -> dict:
    """The per-episode scores of ``runs`` (one per seed, of ``seeds`` in that order)."""
    task = get_task(task_name)
    ref = json.loads((shipped_dir(task) / "experts.json").read_text())
    references = References(basic_expert=ref["basic_target_cost"], oracle=ref["oracle_target_cost"])
    n_ep = max(len(r) for r in runs)
    rows = []
    for i in range(n_ep):
        # A run that stopped early (rejection rate < epsilon) keeps its last policy.
        costs = np.array([r[min(i, len(r) - 1)]["evaluation"]["target_cost"] for r in runs])
        sto = np.array(
            [r[min(i, len(r) - 1)]["evaluation"]["target_cost_stochastic"] for r in runs]
        )
        scores = references.score(costs)
        rows.append(
            {
                "episode": i + 1,
                "score_mean": float(scores.mean()),
                "score_std": float(scores.std()),
                "target_cost_mean": float(costs.mean()),
                "target_cost_std": float(costs.std()),
                "stochastic_target_cost_mean": float(sto.mean()),
                "accepted_target_cost_mean": _mean_of(
                    [r[min(i, len(r) - 1)]["accepted_target_cost"] for r in runs]
                ),
                "rejection_rate_mean": float(
                    np.mean([r[min(i, len(r) - 1)]["rejection_rate"] for r in runs])
                ),
                "verdicts_mean": float(
                    np.mean([sum(e["candidates"] for e in r[: i + 1]) for r in runs])
                ),
                "seconds_mean": float(
                    np.mean(
                        [
                            sum(
                                r[i][k]
                                for k in (
                                    "seconds_train",
                                    "seconds_sample",
                                    "seconds_render",
                                    "seconds_label",
                                )
                            )
                            for r in runs
                            if i < len(r)
                        ]
                    )
                ),
                "seconds_render_mean": float(
                    np.mean([r[i]["seconds_render"] for r in runs if i < len(r)])
                ),
            }
        )
    # Environment steps at the end of each episode, as trained (`--episode-steps` may have
    # replaced the budget's).
    longest = max(runs, key=len)
    steps = [int(s) for s in np.cumsum([e["train"]["steps"] for e in longest])]
    reach = next((r["episode"] for r in rows if r["score_mean"] >= 0.9), None)
    return {
        "task": task_name,
        "seeds": len(runs),
        "seed_list": seeds,
        "budget": budget,
        "basic": references.basic_expert,
        "basic_std": ref["basic_target_cost_std"],
        "oracle": references.oracle,
        "oracle_std": ref["oracle_target_cost_std"],
        "oracle_curve": ref["oracle_curve"],
        "oracle_start": oracle_start(task),
        "random": random_policy_cost(task_name),
        "rows": rows,
        "steps": steps,
        "episode_reaching_0.9": reach,
        "per_seed": [[e["evaluation"]["target_cost"] for e in r] for r in runs],
    }


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    for costs in summary["per_seed"]:
        ax1.plot(range(1, len(costs) + 1), -np.asarray(costs), color="C0", alpha=0.3)
    rows = summary["rows"]
    ep = [r["episode"] for r in rows]
    mean = -np.array([r["target_cost_mean"] for r in rows])
    std = np.array([r["target_cost_std"] for r in rows])
    ax1.plot(ep, mean, "o-", color="C0", label=f"Winnow, mean of {summary['seeds']} seeds")
    ax1.fill_between(ep, mean - std, mean + std, color="C0", alpha=0.15)
    for ax in (ax1, ax2):
        ax.axhline(-summary["oracle"], color="green", ls="--", label="oracle (PPO on c_tar)")
        ax.axhline(-summary["basic"], color="grey", ls=":", label="basic expert")
        ax.axhline(-summary["random"], color="red", ls="-.", lw=0.8, label="random policy")
        ax.grid(alpha=0.3)
    ax1.set_xlabel(f"episode ({rows[0]['verdicts_mean']:.0f} verdicts per episode)")
    ax1.set_ylabel("target return (-C_tar), deterministic policy")
    ax1.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax1.set_title(summary["task"])
    ax1.legend(fontsize=7)
    curve = summary["oracle_curve"]
    start = summary.get("oracle_start", "random init")
    ax2.plot(
        [p["steps"] for p in curve],
        [-p["cost"] for p in curve],
        color="green",
        label=f"the oracle: PPO on c_tar from {start}",
    )
    ax2.plot(summary["steps"], mean, "o-", color="C0", label="Winnow (verdicts only)")
    ax2.set_xlabel("environment steps")
    ax2.set_title(f"against PPO from {start} on the true target cost")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def table(summary: dict) -> str:
    lines = [
        f"### {summary['task']} ({summary['seeds']} seeds)",
        "",
        f"Target cost: basic expert {summary['basic']:.2f} +- {summary['basic_std']:.2f}, "
        f"oracle {summary['oracle']:.2f} +- {summary['oracle_std']:.2f} (std over 100 rollouts), "
        f"random policy {summary['random']:.2f}. First episode with mean score >= 0.9: "
        f"{summary['episode_reaching_0.9']}.",
        "",
        "| episode | transfer score (mean +- std) | target cost | stochastic target cost "
        "| accepted candidates' target cost | rejection rate | verdicts used | wall s (render s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        accepted = r["accepted_target_cost_mean"]
        lines.append(
            f"| {r['episode']} | {r['score_mean']:.2f} +- {r['score_std']:.2f} | "
            f"{r['target_cost_mean']:.2f} +- {r['target_cost_std']:.2f} | "
            f"{r['stochastic_target_cost_mean']:.2f} | "
            f"{'' if accepted is None else f'{accepted:.2f}'} | {r['rejection_rate_mean']:.2f} | "
            f"{r['verdicts_mean']:.0f} | {r['seconds_mean']:.0f} ({r['seconds_render_mean']:.0f}) |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "transfer")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--budget", default="default", choices=sorted(BUDGETS))
    parser.add_argument("--no-render", action="store_true")
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("extra", nargs="*", help="more `winnow train` flags, after --")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    jobs = [(t, s) for t in args.tasks for s in args.seeds]
    with ThreadPoolExecutor(args.parallel) as pool:
        dirs = list(
            pool.map(
                lambda job: run_one(
                    job[0],
                    job[1],
                    args.out,
                    budget=args.budget,
                    render=not args.no_render,
                    extra=args.extra,
                ),
                jobs,
            )
        )
    by_task: dict[str, list[list[dict]]] = {}
    for (task, _), data in zip(jobs, dirs, strict=True):
        by_task.setdefault(task, []).append(episodes(data))
    report = []
    for task, runs in by_task.items():
        summary = summarize(task, runs, args.budget, args.seeds)
        plot(summary, args.out / f"{task}.png")
        (args.out / f"{task}.json").write_text(json.dumps(summary, indent=1))
        report.append(table(summary))
    text = "\n\n".join(report)
    (args.out / "report.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
