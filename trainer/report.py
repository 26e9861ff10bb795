"""Per-episode tables, transfer scores and plots, for `winnow train` and the benchmarks."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trainer.experts import shipped_dir
from trainer.tasks import Task


@dataclass(frozen=True)
class References:
    """True target costs of the fixed policies a transfer is scored against."""

    basic_expert: float
    """``C_tar`` of the basic expert (the mix of mode experts that made ``B_0``)."""
    oracle: float
    """``C_tar`` of PPO trained directly on ``c_tar``."""

    def score(self, target_cost: float | np.ndarray) -> float | np.ndarray:
        """Transfer score ``(C_tar(basic) - C_tar(pi)) / (C_tar(basic) - C_tar(oracle))``, of
        one cost or elementwise of an array of them."""
        return (self.basic_expert - target_cost) / (self.basic_expert - self.oracle)


def shipped_references(task: Task) -> References | None:
    path = shipped_dir(task) / "experts.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    return References(basic_expert=data["basic_target_cost"], oracle=data["oracle_target_cost"])


def episode_table(episodes: list[dict], references: References | None) -> str:
    """Markdown table, one row per episode (``episodes``: stored episode stats)."""
    head = (
        "| episode | target cost | score | stoch. target cost | rejected/K | put back | D acc "
        "| corr(C_theta, C_tar) | train s |"
    )
    rows = [head, "|" + "---|" * 9]
    for s in episodes:
        ev = s["evaluation"]
        score = "" if references is None else f"{references.score(ev['target_cost']):.2f}"
        rows.append(
            f"| {s['episode']} | {ev['target_cost']:.2f} | {score} | "
            f"{ev['target_cost_stochastic']:.2f} | {s['rejected']}/{s['candidates']} | "
            f"{s['put_back']} | {s['train']['discriminator_accuracy']:.2f} | "
            f"{s['cost_correlation']:.2f} | {s['seconds_train']:.0f} |"
        )
    return "\n".join(rows)


def plot_target_return(
    path: Path,
    curves: dict[str, list[tuple[int, float]]],
    references: References | None,
    *,
    title: str,
) -> None:
    """Target return ``-C_tar`` per episode, one line per curve, with reference lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for label, points in curves.items():
        if points:
            x, y = zip(*points, strict=True)
            ax.plot(x, -np.asarray(y), marker="o", label=label)
    if references is not None:
        ax.axhline(-references.oracle, color="green", linestyle="--", label="oracle (PPO on c_tar)")
        ax.axhline(-references.basic_expert, color="grey", linestyle=":", label="basic expert")
    ax.set_xlabel("episode")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("target return  (-C_tar)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
