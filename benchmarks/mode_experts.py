"""What imitating one demonstrated mode would score: each shipped mode expert on the target task.

``B_0`` holds noisy rollouts of the basic task's mode experts. A transfer that learned to be
exactly one of those experts (say the one whose mode is nearest the target) scores what that
expert's deterministic policy scores on ``c_tar``; the bar (0.9) then asks for more than
imitation wherever the best mode expert scores less. This prints, per task, each mode
expert's and the oracle's mean target cost over ``--rollouts`` deterministic rollouts (from
``--seed``), with its transfer score against the references in ``experts.json``.

    python benchmarks/mode_experts.py --tasks ant-direction halfcheetah-backward --rollouts 50
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trainer.experts import load_experts, load_oracle  # noqa: E402
from trainer.report import shipped_references  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.tasks import all_tasks, get_task, require_transfer  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", help="task names (default: every shipped task)")
    parser.add_argument("--rollouts", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="seeds the rollouts' resets")
    args = parser.parse_args()
    if args.rollouts < 1:
        parser.error("--rollouts must be at least 1")
    try:
        tasks = (
            [require_transfer(get_task(n)) for n in args.tasks]
            if args.tasks
            else all_tasks(transfer_only=True)
        )
    except (KeyError, ValueError) as exc:
        parser.error(exc.args[0])
    import torch

    torch.set_num_threads(1)
    print("| task | policy | target cost (mean +- std) | transfer score |")
    print("|---|---|---|---|")
    for task in tasks:
        references = shipped_references(task)
        if references is None:
            print(
                f"| {task.name} | no shipped experts (run `winnow demos --task {task.name}`) | | |"
            )
            continue
        policies = [(f"mode expert {k}", m) for k, m in enumerate(load_experts(task))]
        for label, model in [*policies, ("the oracle", load_oracle(task))]:
            act = sb3_actor(model.policy, deterministic=True)
            trajs = rollout(task, act, args.rollouts, np.random.default_rng(args.seed))
            costs = [t.target_cost for t in trajs]
            mean = float(np.mean(costs))
            print(
                f"| {task.name} | {label} | {mean:.2f} +- {np.std(costs):.2f} | "
                f"{references.score(mean):.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
