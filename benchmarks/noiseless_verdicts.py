"""How the verdicts of a finished run treated its noiseless candidates.

A noiseless candidate (`policy.noiseless_candidates`) is a rollout of the deterministic
policy, the one the transfer score measures. This script finds them in each stored batch (a
candidate whose every action is the clipped mean of the policy checkpointed with that batch)
and reports, per episode, how many there were, how many of them and of the noisy ones were
accepted, and the mean hidden cost ``C_h = C_tar - C_b`` of each group. Read from the store
and the checkpoints: nothing is trained.

    python benchmarks/noiseless_verdicts.py \
        --run benchmarks/out/transfer-reacher-k100-bound1-noiseless10/reacher-two-targets-seed0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.rollout import follows_mean  # noqa: E402
from trainer.store import effective_verdicts, get_episode, list_candidates, majority  # noqa: E402
from trainer.types import CandidateSource, Trajectory, Verdict  # noqa: E402


def group_row(trajs: list[Trajectory], verdicts: list[Verdict | None], noiseless: list[bool]):
    """Count, accepted count and mean ``C_h`` of the noiseless and of the noisy candidates."""
    hidden = np.array([float(t.target_costs.sum() - t.basic_costs.sum()) for t in trajs])
    accepted = np.array([v is Verdict.ACCEPT for v in verdicts])
    mask = np.array(noiseless)
    out = {}
    for name, members in (("noiseless", mask), ("noisy", ~mask)):
        out[name] = (
            int(members.sum()),
            int((accepted & members).sum()),
            float(hidden[members].mean()) if members.any() else float("nan"),
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=list(range(1, 11)))
    args = parser.parse_args()
    worker = open_run(parser, args.run)
    env = worker.task.make_env()
    space = env.action_space
    env.close()
    print(f"run {args.run}: the noiseless candidates' verdicts and C_h, per episode")
    print(
        "| episode | noiseless: accepted / of | noisy: accepted / of | C_h noiseless | C_h noisy |"
    )
    print("|---|---|---|---|---|")
    for k in args.episodes:
        with worker.factory.begin() as session:
            episode = get_episode(session, worker.run_id, k)
            if episode is None:
                break
            records = list_candidates(session, episode.id)
            given = effective_verdicts(session, episode.id)
        records = [c for c in records if c.source is CandidateSource.GENERATED]
        policy = learner_after(parser, worker, k).model.policy
        trajs = [Trajectory.load(str(worker.artifacts / c.traj_path)) for c in records]
        flags = [follows_mean(policy, t, space.low, space.high) for t in trajs]
        row = group_row(trajs, [majority(given.get(c.id, {})) for c in records], flags)
        (n_q, a_q, h_q), (n_n, a_n, h_n) = row["noiseless"], row["noisy"]
        print(f"| {k} | {a_q} / {n_q} | {a_n} / {n_n} | {h_q:.2f} | {h_n:.2f} |")


if __name__ == "__main__":
    main()
