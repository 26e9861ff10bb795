"""Where along a trajectory a transferred policy pays: per-step costs against the oracle's.

A transfer score says how much of the gap between the basic expert and the oracle a policy
closed, not where it lost the rest. This script rolls out the deterministic policy of the
checkpoints of a finished run (after the given episodes), the oracle and the basic expert,
and plots the mean per-step hidden cost ``c_h = c_tar - c_b`` (what the emulator judges) and
basic cost ``c_b`` over the horizon; it prints each one's totals, with ``C_tar = C_b + C_h``.

    python benchmarks/cost_profile.py \
        --run benchmarks/out/transfer-lr1e4-pool3/reacher-two-targets-seed1 \
        --episodes 1 5 10 --png benchmarks/figures/cost-profile-reacher.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.experts import basic_expert, load_experts, load_oracle  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402


def profile(trajs) -> dict[str, np.ndarray]:
    per_step = np.array([t.target_costs - t.basic_costs for t in trajs])
    basic = np.mean([t.basic_costs for t in trajs], axis=0)
    # The spread of C_h over the rollouts: from their start states alone, as the policies
    # are deterministic.
    return {"hidden": per_step.mean(axis=0), "basic": basic, "spread": per_step.sum(axis=1).std()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[1, 5, 10])
    parser.add_argument("--rollouts", type=int, default=50)
    parser.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    worker = open_run(parser, args.run)
    task = worker.task
    rng = np.random.default_rng(0)
    curves: list[tuple[str, dict[str, np.ndarray]]] = []
    for k in args.episodes:
        learner = learner_after(parser, worker, k)
        act = sb3_actor(learner.model.policy, deterministic=True)
        curves.append((f"Winnow, episode {k}", profile(rollout(task, act, args.rollouts, rng))))
    oracle = sb3_actor(load_oracle(task).policy, deterministic=True)
    curves.append(("oracle", profile(rollout(task, oracle, args.rollouts, rng))))
    expert = basic_expert(task, load_experts(task), args.rollouts, noise_std=0.0, rng=rng)
    curves.append(("basic expert", profile(rollout(task, expert, args.rollouts, rng))))

    print(f"run {args.run}, deterministic policies, {args.rollouts} rollouts each")
    print(
        "| policy | C_h (emulator) | C_b | C_tar | steps until c_h < 10% of its start "
        "| step of least c_h | mean c_h after it | C_h std over rollouts |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, c in curves:
        hidden = c["hidden"]
        below = np.flatnonzero(hidden < 0.1 * hidden[0]) if hidden[0] > 0 else np.array([])
        settle = str(int(below[0])) if len(below) else "never"
        least = int(np.argmin(hidden))
        after = f"{hidden[least + 1 :].mean():.3f}" if least + 1 < len(hidden) else "-"
        print(
            f"| {label} | {hidden.sum():.2f} | {c['basic'].sum():.2f} | "
            f"{hidden.sum() + c['basic'].sum():.2f} | {settle} | {least} | {after} | "
            f"{c['spread']:.2f} |"
        )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    for i, (label, c) in enumerate(curves):
        style = {"oracle": ("green", "--"), "basic expert": ("grey", ":")}.get(
            label, (f"C{i}", "-")
        )
        ax1.plot(c["hidden"], color=style[0], ls=style[1], label=label)
        ax2.plot(c["basic"], color=style[0], ls=style[1], label=label)
    ax1.set_title(f"{task.name}: per-step c_h = c_tar - c_b (the emulator's)")
    ax2.set_title("per-step basic cost c_b")
    for ax in (ax1, ax2):
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png)
    plt.close(fig)
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
