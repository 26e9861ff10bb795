"""Where a finished run's trajectories end up: its selected sets, its batches, its policy.

The transfer score rates the deterministic policy; the verdicts rate noisy candidates; the
policy imitates the accepted ones. This script prints, per episode, the mean over the last
steps (from ``--from-step``) of some observation coordinates for three sets of
trajectories: the episode's selected set, its whole batch of candidates (samples of the
policy after that episode's training), and the deterministic policy after that training
(rolled out ``--rollouts`` times). For the reacher, coordinates 6 and 7 are the fingertip's
xy, and ``--origin`` the midpoint: the numbers are then where each set parks, off the target.

    python benchmarks/tail_state.py \
        --run benchmarks/out/transfer-k100-pool2-ac0.5/reacher-two-targets-seed1 \
        --episodes 5 7 9 10 --dims 6 7 --from-step 30 --origin 0.1093 0 --scale 100
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.store import get_episode, list_candidates  # noqa: E402
from trainer.types import Trajectory  # noqa: E402


def tail_mean(trajs: list[Trajectory], dims: list[int], start: int) -> np.ndarray:
    """Mean over trajectories of each one's mean of ``obs[start:, dims]``."""
    return np.mean([t.obs[start:, dims].mean(axis=0) for t in trajs], axis=0)


def effort(trajs: list[Trajectory], start: int) -> float:
    """Mean over trajectories and steps from ``start`` of ``|a_t|^2`` (actions as applied)."""
    return float(np.mean([np.square(t.actions[start:]).sum(axis=1).mean() for t in trajs]))


def at_edge(trajs: list[Trajectory], start: int, low: np.ndarray, high: np.ndarray) -> float:
    """Fraction of action components, over the steps from ``start``, at the box's edge."""
    actions = np.concatenate([t.actions[start:] for t in trajs])
    return float(np.mean((actions <= low + 1e-6) | (actions >= high - 1e-6)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[5, 7, 9])
    parser.add_argument("--dims", type=int, nargs="+", required=True, help="obs coordinates")
    parser.add_argument("--from-step", type=int, default=30)
    parser.add_argument("--origin", type=float, nargs="+", help="subtracted, one per dim")
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies the printed values")
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument(
        "--effort", action="store_true", help="also print each set's mean |a|^2 per step"
    )
    parser.add_argument(
        "--edge",
        action="store_true",
        help="also print the fraction of action components at the action box's edge",
    )
    args = parser.parse_args()
    worker = open_run(parser, args.run, one_thread=False)
    factory = worker.factory
    origin = np.zeros(len(args.dims)) if args.origin is None else np.array(args.origin)
    if origin.shape != (len(args.dims),):
        parser.error(f"--origin needs {len(args.dims)} values, one per --dims")
    if not 0 <= args.from_step < worker.task.horizon:
        parser.error(f"--from-step must be in [0, {worker.task.horizon})")
    rng = np.random.default_rng(0)

    def show(trajs: list[Trajectory], box: gym.spaces.Box) -> str:
        values = (tail_mean(trajs, args.dims, args.from_step) - origin) * args.scale
        text = ", ".join(f"{v:+.1f}" for v in values)
        if args.effort:
            text += f"; {effort(trajs, args.from_step):.2f}"
        if args.edge:
            text += f"; {100 * at_edge(trajs, args.from_step, box.low, box.high):.0f} % at the edge"
        return text

    print(
        f"run {args.run}: mean of obs{args.dims} from step {args.from_step}, minus "
        f"{[float(v) for v in origin]}, times {args.scale}"
        + ("; then mean |a|^2 per step" if args.effort else "")
        + ("; then the action components at the box's edge" if args.edge else "")
    )
    print("| episode | selected set | all candidates | deterministic policy |")
    print("|---|---|---|---|")
    for k in args.episodes:
        learner = learner_after(parser, worker, k)
        with factory.begin() as session:
            episode = get_episode(session, worker.run_id, k)
            records = list_candidates(session, episode.id)
        batch = [Trajectory.load(str(worker.artifacts / c.traj_path)) for c in records]
        selected = [t for t, _ in worker.sets.selected_of(k)]
        act = sb3_actor(learner.model.policy, deterministic=True)
        det = rollout(worker.task, act, args.rollouts, rng)
        box = learner.model.action_space
        print(f"| {k} | {show(selected, box)} | {show(batch, box)} | {show(det, box)} |")


if __name__ == "__main__":
    main()
