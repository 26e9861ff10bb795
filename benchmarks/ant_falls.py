"""How the ant's deterministic policy misses the oracle: by falling over, or by running slower.

The transfer score averages the deterministic policy's target cost over its evaluation
rollouts, so a few rollouts that end on the ant's back (the torso's up axis pointing below the
horizon) pull it down as much as a slower gait does. This script rolls out the policy
checkpointed after each ``--episodes`` episode of each ``--run`` (and the shipped oracle, for
comparison) ``--rollouts`` times from a fixed seed, and prints per row the score, the number of
rollouts that end upside down, and the score, mean ``v_y`` and net sideways drift (the
absolute value of each rollout's mean ``v_x``) of the others;
then the same for the shipped oracle and for the ``--experts`` mode experts (the +y one by
default, whose noisy rollouts are ``B_0``'s +y demonstrations).

    python benchmarks/ant_falls.py --run benchmarks/out/transfer-ant-jd-6s/ant-direction-seed? \\
        --episodes 4 6 8 10 --rollouts 20
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.experts import load_experts, load_oracle  # noqa: E402
from trainer.report import shipped_references  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.tasks.ant import DIRECTIONS, VX, VY  # noqa: E402
from trainer.types import Trajectory  # noqa: E402


def upside_down(traj: Trajectory) -> bool:
    """Whether the torso ends with its up axis below the horizon (``qpos[3:7]`` is its
    quaternion ``w, x, y, z``; the up axis's world z is ``1 - 2 (x^2 + y^2)``)."""
    _, x, y, _ = traj.qpos[-1, 3:7]
    return 1.0 - 2.0 * (x * x + y * y) < 0.0


def row(label: str, trajs: list[Trajectory], score) -> str:
    costs = np.array([t.target_cost for t in trajs])
    fallen = np.array([upside_down(t) for t in trajs])
    rest = [t for t, f in zip(trajs, fallen, strict=True) if not f]
    if rest:
        vy = np.mean([t.obs[:, VY].mean() for t in rest])
        vx = np.mean([abs(t.obs[:, VX].mean()) for t in rest])
        others = f"{score(costs[~fallen].mean()):.2f} | {vy:.2f} | {vx:.2f}"
    else:
        others = "| |"
    return f"| {label} | {score(costs.mean()):.2f} | {fallen.sum()}/{len(trajs)} | {others} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, nargs="+", required=True, help="data folders")
    parser.add_argument("--episodes", type=int, nargs="+", default=[4, 6, 8, 10])
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument("--no-oracle", action="store_true", help="leave out the oracle's row")
    parser.add_argument(
        "--experts",
        type=int,
        nargs="*",
        default=[1],
        help="mode experts to add a row for (default: 1, the +y one that made B_0's +y demos)",
    )
    args = parser.parse_args()
    if args.rollouts < 1:
        parser.error("--rollouts must be at least 1")
    if any(not 0 <= k < len(DIRECTIONS) for k in args.experts):
        parser.error(f"--experts takes mode numbers 0-{len(DIRECTIONS) - 1} (+x, +y, -x, -y)")
    workers = []
    for folder in args.run:  # every folder checked before minutes of rollouts
        worker = open_run(parser, folder)
        if worker.task.name != "ant-direction":
            parser.error(f"{folder} is a run of {worker.task.name}, not ant-direction")
        workers.append((folder, worker))
    task = workers[0][1].task
    score = shipped_references(task).score
    print(
        "| policy | score | upside down at the end | score of the others | "
        "their mean v_y (m/s) | their abs(mean v_x) (m/s) |"
    )
    print("|---|---|---|---|---|---|")
    for folder, worker in workers:
        for k in args.episodes:
            learner = learner_after(parser, worker, k)
            act = sb3_actor(learner.model.policy, deterministic=True)
            trajs = rollout(task, act, args.rollouts, np.random.default_rng(0))
            print(row(f"{folder.name}, episode {k}", trajs, score), flush=True)
    references = ([] if args.no_oracle else [("the oracle", load_oracle(task))]) + [
        (f"mode expert {k}", load_experts(task)[k]) for k in args.experts
    ]
    for label, model in references:
        act = sb3_actor(model.policy, deterministic=True)
        trajs = rollout(task, act, args.rollouts, np.random.default_rng(0))
        print(row(label, trajs, score), flush=True)


if __name__ == "__main__":
    main()
