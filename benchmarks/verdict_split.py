"""What the verdicts of a finished run told apart: the start of a trajectory, its rest, effort.

The emulator judges a candidate by its whole hidden cost ``C_h``. This script splits each
stored candidate's ``C_h`` at step ``--split`` (for the reacher: the approach, and the time
spent parked) and reports, per episode, the batch's spread of each part and how the accepted
candidates differ from the rejected ones in each, and in effort ``sum_t |a_t|^2``, which
``C_h`` never sees. Read from the store alone: nothing is rolled out or trained.

    python benchmarks/verdict_split.py \
        --run benchmarks/out/transfer-g95-rn-k100-pool2/reacher-two-targets-seed4 \
        --episodes 3 6 9 --split 15
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import batch_of, open_run  # noqa: E402
from trainer.store import effective_verdicts, majority  # noqa: E402
from trainer.types import Trajectory, Verdict  # noqa: E402


def split_row(trajs: list[Trajectory], verdicts: list[Verdict | None], split: int) -> dict:
    """Spread of the two parts of ``C_h`` and accepted-minus-rejected means of each."""
    hidden = np.array([t.target_costs - t.basic_costs for t in trajs])
    head, tail = hidden[:, :split].sum(axis=1), hidden[:, split:].sum(axis=1)
    effort = np.array([np.square(t.actions).sum() for t in trajs])
    accepted = np.array([v is Verdict.ACCEPT for v in verdicts])
    rejected = np.array([v is Verdict.REJECT for v in verdicts])

    def gap(x: np.ndarray) -> float:
        if not accepted.any() or not rejected.any():
            return float("nan")
        return float(x[accepted].mean() - x[rejected].mean())

    return {
        "head": (float(head.mean()), float(head.std())),
        "tail": (float(tail.mean()), float(tail.std())),
        "gap_head": gap(head),
        "gap_tail": gap(tail),
        "gap_effort": gap(effort),
        "accepted": int(accepted.sum()),
        "rejected": int(rejected.sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[3, 6, 9])
    parser.add_argument("--split", type=int, default=15, help="first step of the second part")
    args = parser.parse_args()
    worker = open_run(parser, args.run, one_thread=False)
    factory = worker.factory
    if not 0 < args.split < worker.task.horizon:
        parser.error(f"--split must be between 1 and {worker.task.horizon - 1}")
    print(f"run {args.run}: C_h of steps [0, {args.split}) and [{args.split}, end)")
    print(
        "| episode | accepted / rejected | C_h before (mean +- std) | C_h after (mean +- std) "
        "| accepted - rejected: before | after | effort sum |a|^2 |"
    )
    print("|---|---|---|---|---|---|---|")
    for k in args.episodes:
        episode, records, trajs = batch_of(parser, worker, k)
        with factory.begin() as session:
            given = effective_verdicts(session, episode.id)
        row = split_row(trajs, [majority(given.get(c.id, {})) for c in records], args.split)
        print(
            f"| {k} | {row['accepted']} / {row['rejected']} | {row['head'][0]:.2f} +- "
            f"{row['head'][1]:.2f} | {row['tail'][0]:.2f} +- {row['tail'][1]:.2f} | "
            f"{row['gap_head']:+.2f} | {row['gap_tail']:+.2f} | {row['gap_effort']:+.2f} |"
        )


if __name__ == "__main__":
    main()
