"""Which demonstrations episode 1's verdicts accepted, in runs with ``policy.judged_demos``.

With that option episode 1's batch holds the demonstrations ``B_0`` among its candidates, at
the places its ``judged_demos.json`` records (with ``policy.rejudged_demos`` each later
episode's batch holds those the episode before accepted, and records them too: pass
``--episodes``). This script prints, per run and episode, how many of the
demonstrations and of the policy's candidates the verdicts accepted, the accepted
demonstrations' true target cost, and the basic task's mode of each (as ``winnow demos``
recorded them in the task's ``experts.json``, numbered as there: HalfCheetah's 1 is the
backward run, the ant's 1 is +y). Read from the store: nothing is trained.

    python benchmarks/judged_demos.py --run benchmarks/out/transfer-ant-jd/ant-direction-seed0 \
        benchmarks/out/transfer-ant-jd/ant-direction-seed1
    python benchmarks/judged_demos.py --run benchmarks/out/transfer-ant-rj/ant-direction-seed0 \
        --episodes 1 2 3 4
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import open_run  # noqa: E402
from trainer.episode_sets import JUDGED_DEMOS_FILE  # noqa: E402
from trainer.experts import shipped_dir  # noqa: E402
from trainer.store import get_episode  # noqa: E402
from trainer.types import EpisodeState, Verdict  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, nargs="+", required=True, help="runs' data folders")
    parser.add_argument(
        "--episodes", type=int, nargs="+", default=[1], help="episodes to read (default: 1)"
    )
    args = parser.parse_args()
    columns = "demos accepted / of | their C_tar, mean (range) | their modes: count (mean C_tar)"
    print(f"| run | episode | {columns} | candidates accepted / of |")
    print("|---|---|---|---|---|---|")
    for folder in args.run:
        worker = open_run(parser, folder)
        modes = json.loads((shipped_dir(worker.task) / "experts.json").read_text())["demo_modes"]
        demos = [t for t, _ in worker.sets.selected_of(0)]  # B_0, in the order of demo_modes
        for episode in args.episodes:
            print(_row(parser, folder, worker, episode, modes, demos))


def _row(parser, folder, worker, episode, modes, demos) -> str:
    """One table row: what episode ``episode``'s verdicts did with its demonstrations."""
    try:
        places = set(worker.sets.demo_places(episode))
    except FileNotFoundError:
        if episode == 1:
            parser.error(f"{folder}: no {JUDGED_DEMOS_FILE}; was it run with judged_demos?")
        return f"| {folder} | {episode} | no {JUDGED_DEMOS_FILE} (not rejudged, or not run) |"
    with worker.factory.begin() as session:
        state = get_episode(session, worker.run.id, episode).state
    if state is not EpisodeState.SELECTED:
        return f"| {folder} | {episode} | not selected yet ({state.value}) |"
    shown = [t for t, _ in worker.sets.accepted_demos(episode)]
    by_mode = defaultdict(list)
    for t in shown:
        k = next(k for k, d in enumerate(demos) if np.array_equal(d.actions, t.actions))
        by_mode[modes[k]].append(t.target_cost)
    verdicts = worker.sets.verdicts_of(episode)
    accepted = sum(v is Verdict.ACCEPT for v in verdicts)
    costs = np.array([t.target_cost for t in shown])
    spread = f"{costs.mean():.0f} ({costs.min():.0f} to {costs.max():.0f})" if shown else "-"
    tally = ", ".join(f"{m}: {len(c)} ({np.mean(c):.0f})" for m, c in sorted(by_mode.items()))
    return (
        f"| {folder} | {episode} | {len(shown)} / {len(places)} | {spread} | {tally} | "
        f"{accepted - len(shown)} / {len(verdicts) - len(places)} |"
    )


if __name__ == "__main__":
    main()
