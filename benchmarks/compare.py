"""Transfer runs of one task under different settings, side by side: one plot, one table.

Reads the summaries that `benchmarks/transfer.py` wrote (``DIR/<task>.json``) and draws the
mean transfer score per episode of each, with its spread over seeds, in one figure.

    python benchmarks/compare.py --task reacher-two-targets \
        --png benchmarks/figures/reacher-settings.png \
        default=benchmarks/out/transfer-v2 "lr 1e-4=benchmarks/out/transfer-lr1e4"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trainer.report import References


def save_score_figure(
    fig, ax, png: Path, *, title: str, ylabel: str, legend: str, xlabel: str = "episode"
) -> None:
    """The reference lines (oracle, the bar, basic expert), axes and legend of a transfer
    score figure, written to ``png``."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    ax.axhline(1.0, color="green", ls="--", label="oracle")
    ax.axhline(0.9, color="green", ls=":", lw=0.8, label="the bar (0.9)")
    ax.axhline(0.0, color="grey", ls=":", label="basic expert")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc=legend)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--png", type=Path, required=True, help="where the figure goes")
    parser.add_argument("runs", nargs="+", metavar="LABEL=DIR", help="a benchmark's --out")
    parser.add_argument(
        "--per-seed", action="store_true", help="also print each seed's score per episode"
    )
    args = parser.parse_args()
    runs = []
    for item in args.runs:
        label, sep, folder = item.rpartition("=")
        path = Path(folder) / f"{args.task}.json"
        if not sep or not path.exists():
            parser.error(f"{item!r}: expected LABEL=DIR with {path.name} in DIR")
        runs.append((label, json.loads(path.read_text())))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for i, (label, summary) in enumerate(runs):
        rows = summary["rows"]
        ep = [r["episode"] for r in rows]
        mean = [r["score_mean"] for r in rows]
        lo = [r["score_mean"] - r["score_std"] for r in rows]
        hi = [r["score_mean"] + r["score_std"] for r in rows]
        counted = f"{summary['seeds']} seeds"
        legend = label if counted in label else f"{label} ({counted})"
        ax.plot(ep, mean, "o-", color=f"C{i}", ms=3, label=legend)
        ax.fill_between(ep, lo, hi, color=f"C{i}", alpha=0.12)
    save_score_figure(
        fig,
        ax,
        args.png,
        title=f"{args.task}: mean +- std over seeds",
        ylabel="transfer score (deterministic policy)",
        legend="lower left",
    )

    n = max(len(s["rows"]) for _, s in runs)
    print("| setting | " + " | ".join(str(i) for i in range(1, n + 1)) + " |")
    print("|---|" + "---|" * n)
    for label, summary in runs:
        cells = [f"{r['score_mean']:.2f} +- {r['score_std']:.2f}" for r in summary["rows"]]
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.per_seed:
        episodes = " | ".join(str(i) for i in range(1, n + 1))
        print(f"\n| setting | seed | {episodes} |")
        print("|---|---|" + "---|" * n)
        for label, summary in runs:
            refs = References(basic_expert=summary["basic"], oracle=summary["oracle"])
            # per_seed: each seed's deterministic target cost per episode, in --seeds order;
            # summaries written before seed_list name only the position in it.
            seeds = summary.get("seed_list") or [
                f"#{i} of --seeds" for i in range(len(summary["per_seed"]))
            ]
            for seed, costs in zip(seeds, summary["per_seed"], strict=True):
                cells = [f"{refs.score(c):.2f}" for c in costs]
                print(f"| {label} | {seed} | " + " | ".join(cells) + " |")
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
