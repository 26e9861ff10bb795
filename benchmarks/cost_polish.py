"""PPO on a finished run's frozen learned cost at less noise: does the mean policy improve?

A learner with a fixed action noise is trained, on the learned cost, as a noisy policy; the
transfer score rates its mean. This script reloads the learner after episode ``--episode``
of a finished run, freezes its cost net (no discriminator step changes it; no new verdicts),
and goes on training PPO on ``-c_theta`` for ``--steps``, once at the run's own noise (the
baseline: more steps alone) and once for each ``--log-stds``, printing the deterministic
policy's true target cost and transfer score every ``--every`` steps.

    python benchmarks/cost_polish.py \
        --run benchmarks/out/transfer-hc-cls2.5-from2/halfcheetah-backward-seed0 \
        --log-stds -2.0 --steps 120000 --every 20000
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.report import shipped_references  # noqa: E402
from trainer.transfer import evaluate, train_policy  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episode", type=int, help="whose learner (default: the last)")
    parser.add_argument("--log-stds", type=float, nargs="+", required=True)
    parser.add_argument("--steps", type=int, default=120_000)
    parser.add_argument("--every", type=int, default=20_000)
    parser.add_argument("--rollouts", type=int, default=20, help="per evaluation")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.steps <= 0 or not 0 < args.every <= args.steps:
        parser.error("--every must be in (0, --steps]")
    worker = open_run(parser, args.run, one_thread=False)
    task, config = worker.task, worker.config
    if config.policy.learn_std:
        parser.error(f"{args.run}: its learner learns its std; this script fixes it")
    index = args.episode or config.budget_settings.max_episodes
    refs = shipped_references(task)
    if refs is None:
        parser.error(
            f"{task.name} has no shipped experts.json (run `winnow demos --task {task.name}`)"
        )
    learner = learner_after(parser, worker, index)
    own = learner.model.policy.log_std.mean().item()
    training = [t for t, _ in worker.sets.training(index + 1)]
    print(f"{args.run}, the learner after episode {index} (its log std {own:.3f})\n")
    print("| log std | steps | deterministic target cost | score |")
    print("|---|---|---|---|")
    import torch

    for log_std in (None, *args.log_stds):
        if log_std is not None:  # the baseline trained the first load; each level starts afresh
            learner = worker.learner_after(index)
            with torch.no_grad():
                learner.model.policy.log_std.fill_(log_std)
        for group in learner.cost_optimizer.param_groups:
            group["lr"] = 0.0  # D's steps leave the cost as it is (AdamW's decay included)
        frozen = {k: v.clone() for k, v in learner.cost.state_dict().items()}
        label = f"{own:.3f} (own)" if log_std is None else f"{log_std:.3f}"
        rng = np.random.default_rng([args.seed, index])
        torch.manual_seed(args.seed)
        cost = evaluate(task, learner, args.rollouts, rng).target_cost
        print(f"| {label} | 0 | {cost:.1f} | {refs.score(cost):.2f} |", flush=True)
        start = learner.model.num_timesteps
        while (done := learner.model.num_timesteps - start) < args.steps:
            chunk = min(args.every, args.steps - done)
            train_policy(learner, training, steps=chunk, irl=config.irl, rng=rng)
            done = learner.model.num_timesteps - start  # whole PPO rollouts
            cost = evaluate(task, learner, args.rollouts, rng).target_cost
            print(f"| {label} | {done} | {cost:.1f} | {refs.score(cost):.2f} |", flush=True)
        state = learner.cost.state_dict()
        assert all(torch.equal(frozen[k], state[k]) for k in frozen), "the cost changed"


if __name__ == "__main__":
    main()
