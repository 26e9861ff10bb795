"""What the shipped ant-direction experts and demonstrations really do (from `winnow demos`).

    python benchmarks/ant_mix.py   # prints the tables of benchmarks/RESULTS.md, "Ant task"

Per mode expert (deterministic, and with the demos' action noise): mean planar velocity over
an episode, its heading, how much of it lies along the mode's direction ``u_k``, the share
of rollouts still upright at the end, ``C_b`` and ``C_tar``. Per demonstration: its mode
(``demo_mode`` of the first observation), mean velocity and heading, and ``C_h``. The mix
check: how many demonstrations per direction, and whether each one's mean velocity points
within 45 degrees of its mode's direction.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trainer.emulator import acceptance_probabilities, hidden_cost  # noqa: E402
from trainer.experts import (  # noqa: E402
    basic_expert,
    load_demos,
    load_experts,
    load_oracle,
    noisy,
    shipped_dir,
)
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.tasks import get_task  # noqa: E402
from trainer.tasks.ant import DIRECTIONS, HEALTHY_Z, VX, VY, Z  # noqa: E402

NAMES = ("+x", "+y", "-x", "-y")
EPISODES = 20


def _motion(traj) -> tuple[np.ndarray, float, float]:
    """Mean planar velocity over the episode, its heading (degrees) and speed."""
    v = traj.obs[:-1][:, [VX, VY]].mean(axis=0)
    return v, float(np.degrees(np.arctan2(v[1], v[0]))), float(np.linalg.norm(v))


def experts_table(task, rng: np.random.Generator) -> None:
    print(f"Mode experts, {EPISODES} rollouts each from the task's reset distribution:")
    print(
        "| expert | noise | mean v (m/s) | heading (deg) | v . u_k (m/s) | upright | C_b | C_tar "
        "| C_h mean (min-max) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for k, model in enumerate(load_experts(task)):
        mean = sb3_actor(model.policy, deterministic=True)
        std = task.demo_noise_std
        for noise, act in ((0.0, mean), (std, noisy(mean, std, rng))):
            trajs = rollout(task, act, EPISODES, rng)
            vs = np.array([_motion(t)[0] for t in trajs])
            v = vs.mean(axis=0)
            along = vs @ DIRECTIONS[k]
            upright = np.mean([HEALTHY_Z[0] < t.obs[-1, Z] < HEALTHY_Z[1] for t in trajs])
            heading = np.degrees(np.arctan2(v[1], v[0]))
            hidden = [hidden_cost(t) for t in trajs]
            print(
                f"| {NAMES[k]} (mode {k}) | {noise} | ({v[0]:+.2f}, {v[1]:+.2f}) | {heading:+.0f} "
                f"| {along.mean():+.2f} +- {along.std():.2f} | {upright:.2f} "
                f"| {np.mean([t.basic_cost for t in trajs]):.1f} "
                f"| {np.mean([t.target_cost for t in trajs]):.1f} "
                f"| {np.mean(hidden):.0f} ({min(hidden):.0f}-{max(hidden):.0f}) |"
            )


def demos_table(task) -> None:
    folder = shipped_dir(task)
    demos = load_demos(folder / "demos.npz")
    report = json.loads((folder / "experts.json").read_text())
    modes = [task.demo_mode(d.obs[0]) for d in demos]
    assert modes == report["demo_modes"], "experts.json and demos.npz disagree"
    print(f"\nDemonstrations ({len(demos)}, action noise {report['noise_std']}):")
    print("| mode | demos | mean speed (m/s) | headings (deg) | within 45 deg of u_k | C_h |")
    print("|---|---|---|---|---|---|")
    agree_all = 0
    for k in range(len(DIRECTIONS)):
        mine = [d for d, m in zip(demos, modes, strict=True) if m == k]
        motions = [_motion(d) for d in mine]
        target = np.degrees(np.arctan2(*DIRECTIONS[k][::-1]))
        off = [abs((h - target + 180) % 360 - 180) for _, h, _ in motions]
        agree = sum(o <= 45 for o in off)
        agree_all += agree
        speeds = [s for *_, s in motions]
        headings = ", ".join(f"{h:+.0f}" for _, h, _ in motions)
        h = [hidden_cost(d) for d in mine]
        print(
            f"| {NAMES[k]} | {len(mine)} "
            f"| {min(speeds, default=0):.2f}-{max(speeds, default=0):.2f} "
            f"| {headings} | {agree}/{len(mine)} "
            f"| {min(h, default=0):.0f}-{max(h, default=0):.0f} |"
        )
    print(f"\n{agree_all}/{len(demos)} demonstrations move within 45 degrees of their mode.")
    print(
        f"demo C_b {report['demo_basic_cost']:.1f}, demo C_tar {report['demo_target_cost']:.1f}; "
        f"basic expert C_tar {report['basic_target_cost']:.1f} +- "
        f"{report['basic_target_cost_std']:.1f}, oracle C_tar {report['oracle_target_cost']:.1f}"
        f" +- {report['oracle_target_cost_std']:.1f} "
        f"(noisy {report['oracle_target_cost_noisy']:.1f})"
    )


def curves_table(task) -> None:
    """Best evaluated cost of each PPO run by a quarter, half, ... of its steps."""
    report = json.loads((shipped_dir(task) / "experts.json").read_text())
    runs = [(f"{NAMES[k]} expert", c) for k, c in enumerate(report["mode_curves"])]
    runs.append(("oracle (PPO on c_tar)", report["oracle_curve"]))
    print("\nBest evaluated cost (deterministic) by a fraction of each run's steps:")
    print("| run | steps | 25 % | 50 % | 75 % | 100 % |")
    print("|---|---|---|---|---|---|")
    for name, curve in runs:
        steps = curve[-1]["steps"]
        best = [
            min(p["cost"] for p in curve if p["steps"] <= f * steps) for f in (0.25, 0.5, 0.75, 1)
        ]
        print(f"| {name} | {steps} | " + " | ".join(f"{b:.0f}" for b in best) + " |")


def acceptance_table(task, rng: np.random.Generator, batch: int = 50) -> None:
    """The emulator's mean acceptance ``exp(-(C_h - min_batch C_h) / T)`` on two batches of
    noisy rollouts: the oracle's own (a finished transfer), and the basic expert's (episode 1,
    per direction)."""
    experts = load_experts(task)
    std = task.demo_noise_std
    oracle = noisy(sb3_actor(load_oracle(task).policy, deterministic=True), std, rng)
    target = np.array([hidden_cost(t) for t in rollout(task, oracle, batch, rng)])
    acts = basic_expert(task, experts, batch, noise_std=std, rng=rng)
    basic = rollout(task, acts, batch, rng)
    hidden = np.array([hidden_cost(t) for t in basic])
    modes = np.array([task.demo_mode(t.obs[0]) for t in basic])
    print(f"\nEmulator acceptance, batches of {batch} noisy rollouts:")
    print("| T | oracle batch | basic batch: " + " | ".join(NAMES) + " |")
    print("|---|---|" + "---|" * len(NAMES))
    for temp in (50.0, 100.0, 200.0):
        p_target = acceptance_probabilities(target, temp).mean()
        p = acceptance_probabilities(hidden, temp)
        per_mode = " | ".join(f"{p[modes == k].mean():.2f}" for k in range(len(NAMES)))
        print(f"| {temp:.0f} | {p_target:.2f} | {per_mode} |")


def main() -> None:
    import torch

    torch.set_num_threads(1)
    task = get_task("ant-direction")
    experts_table(task, np.random.default_rng(0))
    demos_table(task)
    curves_table(task)
    acceptance_table(task, np.random.default_rng(1))


if __name__ == "__main__":
    main()
