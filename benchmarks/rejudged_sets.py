"""What a finished run's batches held: new candidates against the previous episode's
accepted trajectories judged again (``policy.rejudged_selected``; none in other runs).

Per episode: the new candidates' mean, std and best ``C_h`` (what the emulator judges), how many
trajectories the batch showed again and how many of them the verdicts kept, and the mean
``C_h`` of the selected set ``B_i`` that the next episode imitates. Where the new
candidates' best no longer beats the set, the set stops improving. Read from the store
alone: nothing is rolled out or trained.

    python benchmarks/rejudged_sets.py \
        --run benchmarks/out/rj50p1-lsd10/reacher-two-targets-seed0 --episodes 2 4 6 8 10
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import batch_of, open_run  # noqa: E402
from trainer.emulator import hidden_cost  # noqa: E402
from trainer.store import selected_candidates  # noqa: E402
from trainer.types import SelectionReason  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[2, 4, 6, 8, 10])
    args = parser.parse_args()
    worker = open_run(parser, args.run, one_thread=False)
    print(f"run {args.run}: C_h of each batch's parts and of its selected set")
    print(
        "| episode | new candidates: mean C_h | std | best | shown again | kept | "
        "selected set: size | mean C_h | of them new |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for k in args.episodes:
        episode, records, trajs = batch_of(parser, worker, k)
        with worker.factory.begin() as session:
            members = selected_candidates(session, episode.id)
        chosen = {c.id for c, r in members if r is SelectionReason.ACCEPTED}
        places = set(worker.sets.rejudged_places(k))
        cost = {c.id: hidden_cost(t) for c, t in zip(records, trajs, strict=True)}
        new = [cost[c.id] for c in records if c.index not in places]
        kept = sum(c.id in chosen for c in records if c.index in places)
        selected = [cost[c.id] for c in records if c.id in chosen]
        print(
            f"| {k} | {np.mean(new):.2f} | {np.std(new):.2f} | {min(new):.2f} | "
            f"{len(places)} | {kept} | {len(selected)} | {np.mean(selected):.2f} | "
            f"{len(selected) - kept} |"
        )


if __name__ == "__main__":
    main()
