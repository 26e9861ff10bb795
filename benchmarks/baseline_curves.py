"""Baseline runs of `benchmarks/paper.py baselines` made under different settings, side by
side: one plot of the transfer score per environment step, one table.

Reads the cached runs (``DIR/baselines/<task>-<method>-seed<k>.json``) that each
``paper.py baselines --out DIR`` wrote, and scores them against the task's shipped
references, so that runs of one method under several ``--set`` settings can be compared
(``LABEL=DIR:METHOD`` reads another method's runs from that folder):

    python benchmarks/baseline_curves.py --task reacher-two-targets --method bc-finetune-learner \
        --png benchmarks/figures/reacher-learner-ceiling.png \
        "the task's settings=benchmarks/out/paper-reacher-lb" \
        "learned std=benchmarks/out/paper-reacher-lb-ls" \
        "the oracle's settings=benchmarks/out/paper-reacher-bc:bc-finetune"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.compare import save_score_figure
from trainer.report import shipped_references
from trainer.tasks import get_task


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--method", default="bc-finetune-learner", help="a paper.py baseline")
    parser.add_argument("--png", type=Path, required=True, help="where the figure goes")
    parser.add_argument(
        "runs", nargs="+", metavar="LABEL=DIR[:METHOD]", help="a paper.py --out (and method)"
    )
    args = parser.parse_args()
    references = shipped_references(get_task(args.task))
    if references is None:
        parser.error(f"{args.task} ships no references to score against")
    runs = []
    for item in args.runs:
        label, sep, folder = item.rpartition("=")
        folder, _, method = folder.partition(":")
        method = method or args.method
        paths = sorted((Path(folder) / "baselines").glob(f"{args.task}-{method}-seed*.json"))
        if not sep or not paths:
            parser.error(f"{item!r}: expected LABEL=DIR with {method} runs in DIR/baselines")
        runs.append((label, [json.loads(p.read_text()) for p in paths]))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    print("| setting | seeds | final score (mean +- std) | per seed | best mean | steps to 0.9 |")
    print("|---|---|---|---|---|---|")
    for i, (label, seeds) in enumerate(runs):
        n = min(len(r["curve"]) for r in seeds)
        steps = np.array([p["steps"] for p in seeds[0]["curve"][:n]])
        scores = np.array([[references.score(p["cost"]) for p in r["curve"][:n]] for r in seeds])
        mean, std = scores.mean(0), scores.std(0)
        ax.plot(steps, mean, "o-", color=f"C{i}", ms=3, label=f"{label} ({len(seeds)} seeds)")
        ax.fill_between(steps, mean - std, mean + std, color=f"C{i}", alpha=0.12)
        reach = next((int(s) for s, v in zip(steps, mean, strict=True) if v >= 0.9), None)
        finals = " / ".join(f"{s:.2f}" for s in scores[:, -1])
        print(
            f"| {label} | {len(seeds)} | {mean[-1]:.2f} +- {std[-1]:.2f} | {finals} | "
            f"{mean.max():.2f} | {reach if reach is not None else f'> {int(steps[-1])}'} |"
        )
    save_score_figure(
        fig,
        ax,
        args.png,
        title=f"{args.task}: PPO on the true target cost, mean +- std over seeds",
        ylabel="transfer score (deterministic policy)",
        legend="lower right",
        xlabel="environment steps",
    )
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
