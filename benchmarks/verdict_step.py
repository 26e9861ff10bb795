"""What one episode's verdict step does to the deterministic policy, at several sizes.

``policy.verdict_step`` moves a gSDE policy's action layer by the mean exploration matrix of
the accepted candidates less that of the whole judged batch (see its docstring). This
script reloads a finished run's checkpoint after each given episode, applies that
episode's own step (from its stored ``exploration.npy`` and the verdicts in the store) at
each given size, and prints the true costs of the deterministic policy: ``C_tar`` (what the
score measures), ``C_b`` and ``C_h = C_tar - C_b`` (what the emulator judges). Size 0 is the
policy as trained. Nothing is trained; the run must have been made with gSDE by a Winnow
that stores the matrices.

    python benchmarks/verdict_step.py \
        --run benchmarks/out/transfer-reacher-vs4/reacher-two-targets-seed0 \
        --episodes 2 4 6 8 10 --sizes 1 2 4 8 --png benchmarks/figures/verdict-step-reacher.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.emulator import hidden_cost  # noqa: E402
from trainer.policy import verdict_step  # noqa: E402
from trainer.report import shipped_references  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.types import Verdict  # noqa: E402
from trainer.worker import EXPLORATION_FILE  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[2, 5, 8])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0])
    parser.add_argument("--rollouts", type=int, default=30, help="of the deterministic policy")
    parser.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    if any(size <= 0 for size in args.sizes):
        parser.error("--sizes must be positive (size 0, the policy as trained, is always shown)")
    worker = open_run(parser, args.run)
    task = worker.task
    rng = np.random.default_rng(0)
    sizes = [0.0, *args.sizes]
    print(f"run {args.run}: deterministic policy after each episode's own verdict step")
    print("| episode | step size | move (Frobenius) | C_tar | C_b | C_h (judged) |")
    print("|---|---|---|---|---|---|")
    results: dict[int, list[tuple[float, float, float]]] = {}
    for k in args.episodes:
        path = worker.artifacts / "episodes" / str(k) / EXPLORATION_FILE
        if not path.exists():
            parser.error(
                f"{args.run}: episode {k} has no {EXPLORATION_FILE} "
                "(gSDE runs without noiseless candidates only)"
            )
        matrices = np.load(path)
        verdicts = worker.sets.verdicts_of(k)
        accepted = np.array([v is Verdict.ACCEPT for v in verdicts])
        judged = np.array([v is not None for v in verdicts])
        starts = [int(s) for s in rng.integers(2**31, size=args.rollouts)]  # the same for all
        learner = learner_after(parser, worker, k)
        weight = learner.model.policy.action_net.weight
        trained = weight.detach().clone()
        rows = []
        for size in sizes:
            with torch.no_grad():
                weight.copy_(trained)  # each size moves the policy as trained
            moved = verdict_step(learner.model, matrices, accepted, judged, size) if size else 0.0
            actor = sb3_actor(learner.model.policy, deterministic=True)
            trajs = rollout(task, actor, args.rollouts, rng, seeds=starts)
            target = float(np.mean([t.target_cost for t in trajs]))
            basic = float(np.mean([t.basic_cost for t in trajs]))
            judged_cost = float(np.mean([hidden_cost(t) for t in trajs]))
            rows.append((target, basic, judged_cost))
            print(
                f"| {k} | {size:g} | {moved:.3f} | {target:.2f} | {basic:.2f} | {judged_cost:.2f} |"
            )
        results[k] = rows

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=100)
    for i, (k, rows) in enumerate(results.items()):
        for ax, j, name in zip(
            axes, range(3), ("C_tar (scored)", "C_b", "C_h (judged)"), strict=True
        ):
            ax.plot(
                sizes, [r[j] for r in rows], "o-", color=f"C{i}", ms=3, label=f"after episode {k}"
            )
            ax.set_title(name)
            ax.set_xlabel("verdict step size")
            ax.grid(alpha=0.3)
    references = shipped_references(task)
    if references is not None:
        axes[0].axhline(references.oracle, color="green", ls="--", lw=0.8, label="oracle")
    axes[0].set_ylabel("true cost of the deterministic policy")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{task.name}: one episode's verdict step ({args.run.name})")
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png)
    plt.close(fig)
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
