"""One episode of imitation, replayed: how much of a selection does the next batch keep?

Algorithm 1 moves the policy by selection and imitation. The emulator's accepted half of a
batch has a lower hidden cost ``C_h`` than the batch; a perfect imitation step would make the
next batch as good as that half. This script takes a finished transfer run, reloads its
checkpoint after episode ``k - 1`` and the selected set(s) episode ``k`` imitates, trains that
one episode again under the given settings, samples a fresh batch and reports the
*transmission*

    (C_h(batch k-1) - C_h(batch k)) / (C_h(batch k-1) - C_h(selected k-1))

(1: the new batch is as good as what was selected; 0: nothing kept; negative: worse), with the
deterministic policy's true target cost before and after. Under a minute per replay here,
against about 5 minutes for a whole 3-seed run, so settings of the imitation step can be
compared directly.

    python benchmarks/imitation_step.py \
        --run benchmarks/out/transfer-lr1e4/reacher-two-targets-seed0 \
        --episodes 3 6 9 --seeds 0 1 -- --set irl.state_only=true
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import open_run  # noqa: E402
from trainer.emulator import hidden_cost  # noqa: E402
from trainer.policy import candidate_log_std  # noqa: E402
from trainer.store import get_episode, list_candidates, selected_candidates  # noqa: E402
from trainer.transfer import evaluate, sample_candidates  # noqa: E402
from trainer.types import Trajectory  # noqa: E402
from trainer.worker import TransferWorker  # noqa: E402


def batch_hidden(worker: TransferWorker, index: int) -> tuple[float, float]:
    """Mean ``C_h`` of episode ``index``'s candidates and of its selected ones."""
    with worker.factory.begin() as session:
        episode = get_episode(session, worker.run_id, index)
        records = list_candidates(session, episode.id)
        chosen = {c.id for c, _ in selected_candidates(session, episode.id)}
    load = [(r.id, Trajectory.load(str(worker.artifacts / r.traj_path))) for r in records]
    every = [hidden_cost(t) for _, t in load]
    kept = [hidden_cost(t) for i, t in load if i in chosen]
    return float(np.mean(every)), float(np.mean(kept))


def replay(
    worker: TransferWorker,
    index: int,
    seed: int,
    hidden: tuple[float, float],
    *,
    candidates: int,
    steps: int | None,
) -> dict[str, float]:
    """Episode ``index`` again, from the checkpoint after ``index - 1``, under
    ``worker.config``; ``hidden`` is ``batch_hidden`` of episode ``index - 1``."""
    config = worker.config
    with worker.factory.begin() as session:
        previous = get_episode(session, worker.run_id, index - 1)
    learner = worker.learner_after(index - 1)  # with config's rates
    before, selected = hidden
    rng = np.random.default_rng([seed, index, 7])
    import torch

    torch.manual_seed(seed)
    budget = config.budget_settings
    train = worker.train_episode(index, learner, rng, steps=steps or budget.episode_steps)
    batch = sample_candidates(
        worker.task,
        learner,
        candidates,
        rng,
        mirrored=config.policy.mirrored_candidates,
        log_std=candidate_log_std(config.policy, index),
    )
    after = float(np.mean([hidden_cost(t) for t in batch]))
    det = evaluate(worker.task, learner, budget.eval_episodes, rng)
    det_before = previous.stats["evaluation"]["target_cost"]
    return {
        "episode": index,
        "seed": seed,
        "hidden_before": before,
        "hidden_selected": selected,
        "hidden_after": after,
        "transmission": (before - after) / (before - selected),
        "target_cost_before": det_before,
        "target_cost_after": det.target_cost,
        "discriminator_accuracy": train.discriminator_accuracy,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[2, 5, 8])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--candidates", type=int, default=100)
    parser.add_argument("--steps", type=int, help="environment steps (default: the budget's)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("overrides", nargs=argparse.REMAINDER, help="-- --set section.field=v")
    args = parser.parse_args()
    extra = [a for a in args.overrides if a != "--"]
    overrides = [v for flag, v in zip(extra[::2], extra[1::2], strict=True) if flag == "--set"]
    worker = open_run(parser, args.run)
    config = worker.config.with_overrides(overrides)
    original = worker.config.irl
    if (config.irl.hidden, config.irl.state_only) != (original.hidden, original.state_only):
        parser.error("irl.hidden and irl.state_only change the cost net: run a whole run")
    worker.config = config
    hidden = {k: batch_hidden(worker, k - 1) for k in args.episodes}  # once per episode
    rows = [
        replay(worker, k, s, hidden[k], candidates=args.candidates, steps=args.steps)
        for k in args.episodes
        for s in args.seeds
    ]
    print(f"run {args.run}, settings {overrides or 'as the run'}")
    print(
        "| episode | seed | C_h batch k-1 | selected | batch k | transmission | "
        "target cost k-1 -> k | D acc |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['episode']} | {r['seed']} | {r['hidden_before']:.2f} | "
            f"{r['hidden_selected']:.2f} | {r['hidden_after']:.2f} | {r['transmission']:+.2f} | "
            f"{r['target_cost_before']:.2f} -> {r['target_cost_after']:.2f} | "
            f"{r['discriminator_accuracy']:.2f} |"
        )
    t = np.array([r["transmission"] for r in rows])
    print(f"mean transmission {t.mean():+.2f} +- {t.std():.2f} over {len(rows)} replays")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
