"""Learning curves of the shipped PPO experts and oracles (from `winnow demos`).

    python benchmarks/experts.py   # writes benchmarks/figures/experts-<task>.png, prints tables

The oracle is PPO on c_tar, from random initialization unless the task names a mode expert to
start from (``Task.oracle_init_mode``): its curve shows whether it converged (a weak oracle
makes any transferred policy look good) and, from random init, doubles as that baseline.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trainer.emulator import hidden_cost  # noqa: E402
from trainer.experts import load_demos, oracle_start, shipped_dir  # noqa: E402
from trainer.tasks import all_tasks  # noqa: E402


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = ROOT / "benchmarks" / "figures"
    out.mkdir(parents=True, exist_ok=True)
    mixes = []
    print("| task | demos (modes) | basic expert C_tar | oracle C_tar | oracle steps |")
    print("|---|---|---|---|---|")
    for task in all_tasks():
        path = shipped_dir(task) / "experts.json"
        if not path.exists():
            continue
        rep = json.loads(path.read_text())
        fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
        for mode, curve in enumerate(rep["mode_curves"]):
            ax.plot(
                [p["steps"] for p in curve],
                [p["cost"] for p in curve],
                label=f"mode {mode} expert (its mode cost)",
            )
        oc = rep["oracle_curve"]
        ax.plot(
            [p["steps"] for p in oc],
            [p["cost"] for p in oc],
            color="green",
            label=f"oracle (c_tar), from {oracle_start(task)}",
        )
        ax.set_xlabel("environment steps")
        ax.set_ylabel("episode cost (deterministic policy)")
        ax.set_title(f"{task.name}: PPO learning curves")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"experts-{task.name}.png")
        plt.close(fig)
        modes = sorted(set(rep["demo_modes"]))
        mix = ", ".join(str(rep["demo_modes"].count(m)) for m in modes)
        basic = f"{rep['basic_target_cost']:.2f} +- {rep['basic_target_cost_std']:.2f}"
        oracle = f"{rep['oracle_target_cost']:.2f} +- {rep['oracle_target_cost_std']:.2f}"
        print(
            f"| {task.name} | {rep['n_demos']} ({mix}) | {basic} | {oracle} | {oc[-1]['steps']} |"
        )
        demos = load_demos(shipped_dir(task) / "demos.npz")
        for m in modes:
            of_mode = [d for d, dm in zip(demos, rep["demo_modes"], strict=True) if dm == m]
            c_h = [hidden_cost(d) for d in of_mode]
            c_b = [d.basic_cost for d in of_mode]
            mixes.append((task.name, m, len(of_mode), min(c_h), max(c_h), min(c_b), max(c_b)))
    print()
    print("Shipped demonstrations per mode (C_h = C_tar - C_b, what the emulator judges by):")
    print()
    print("| task | mode | demos | C_h range | C_b range |")
    print("|---|---|---|---|---|")
    for name, m, n, h0, h1, b0, b1 in mixes:
        print(f"| {name} | {m} | {n} | {h0:.2f} to {h1:.2f} | {b0:.2f} to {b1:.2f} |")
    humanoid_upright_steps()
    input_scaling(("hopper", "walker2d", "humanoid"))


def humanoid_upright_steps(rollouts: int = 10) -> None:
    """How long the humanoid's demonstrations stay upright, against zero and random actions
    (its expert is weak: this says how much it does)."""
    import numpy as np

    from trainer.rollout import rollout
    from trainer.tasks import get_task
    from trainer.tasks.locomotion import humanoid_upright

    task = get_task("humanoid")
    path = shipped_dir(task) / "demos.npz"
    if not path.exists():
        return
    rng = np.random.default_rng(0)
    act_dim = task.make_env().action_space.shape[0]
    policies = {
        "zero actions": lambda obs: np.zeros((len(obs), act_dim)),
        "random actions": lambda obs: rng.uniform(-0.4, 0.4, (len(obs), act_dim)),
    }
    rows = [("demonstrations", load_demos(path))]
    rows += [(name, rollout(task, act, rollouts, rng)) for name, act in policies.items()]
    print()
    print("Humanoid: steps upright (torso height in (1, 2)) of 500, and basic cost:")
    print()
    print("| policy | rollouts | steps upright | basic cost |")
    print("|---|---|---|---|")
    for name, trajs in rows:
        up = [int(humanoid_upright(t.obs[:-1]).sum()) for t in trajs]
        cost = np.array([t.basic_cost for t in trajs])
        spread = f"{cost.mean():.1f} +- {cost.std():.1f}"
        print(f"| {name} | {len(trajs)} | {min(up)}-{max(up)} | {spread} |")


def input_scaling(names: tuple[str, ...], rollouts: int = 5) -> None:
    """How far zero-action rollouts land from ``B_0`` in the cost net's input scaling (its
    inputs are standardized by the demos' mean and std, the std floored at 1e-3)."""
    import numpy as np

    from trainer.rollout import rollout
    from trainer.tasks import get_task

    print()
    print("Cost-net inputs of zero-action rollouts, in demo stds:")
    print()
    print("| task | inputs | inputs beyond 10 stds | largest | 99th pct |")
    print("|---|---|---|---|---|")
    for name in names:
        task = get_task(name)
        path = shipped_dir(task) / "demos.npz"
        if not path.exists():
            continue
        demos = load_demos(path)
        x = np.concatenate([np.concatenate([d.obs[:-1], d.actions], 1) for d in demos])
        mean, std = x.mean(0), np.maximum(x.std(0), 1e-3)
        width = demos[0].actions.shape[1]
        trajs = rollout(
            task, lambda obs, w=width: np.zeros((len(obs), w)), rollouts, np.random.default_rng(0)
        )
        y = np.concatenate([np.concatenate([t.obs[:-1], t.actions], 1) for t in trajs])
        z = np.abs((y - mean) / std)
        print(
            f"| {name} | {x.shape[1]} | {int((z.max(0) > 10).sum())} | {z.max():.1f} | "
            f"{np.percentile(z, 99):.1f} |"
        )


if __name__ == "__main__":
    main()
