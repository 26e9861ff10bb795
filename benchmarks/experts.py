"""Learning curves of the shipped PPO experts and oracles (from `winnow demos`).

    python benchmarks/experts.py   # writes benchmarks/figures/experts-<task>.png, prints tables
    python benchmarks/experts.py --tasks halfcheetah-backward   # those tasks only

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
    import argparse

    import matplotlib

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", help="task names (default: every shipped task)")
    args = parser.parse_args()

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = ROOT / "benchmarks" / "figures"
    out.mkdir(parents=True, exist_ok=True)
    mixes = []
    shipped_demos = {}
    print("| task | demos (modes) | basic expert C_tar | oracle C_tar | oracle steps |")
    print("|---|---|---|---|---|")
    for task in all_tasks():
        path = shipped_dir(task) / "experts.json"
        if not path.exists() or (args.tasks and task.name not in args.tasks):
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
        demos = shipped_demos[task.name] = load_demos(shipped_dir(task) / "demos.npz")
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
    if "humanoid" in shipped_demos:
        humanoid_upright_steps(shipped_demos["humanoid"])
    single = {k: v for k, v in shipped_demos.items() if k in ("hopper", "walker2d", "humanoid")}
    if single:
        learner_noise(single)
        input_scaling(single)
    with_d = {k: v for k, v in shipped_demos.items() if k in ("reacher-two-targets", *single)}
    if with_d:
        discriminator_at_start(with_d)


def humanoid_upright_steps(demos: list, rollouts: int = 10) -> None:
    """How long the humanoid's demonstrations stay upright, against zero and random actions
    (its expert is weak: this says how much it does)."""
    import numpy as np

    from trainer.rollout import rollout
    from trainer.tasks import get_task
    from trainer.tasks.locomotion import humanoid_upright

    task = get_task("humanoid")
    env = task.make_env()
    low, high = env.action_space.low, env.action_space.high
    env.close()
    rng = np.random.default_rng(0)
    policies = {
        "zero actions": lambda obs: np.zeros((len(obs), len(low))),
        "random actions": lambda obs: rng.uniform(low, high, (len(obs), len(low))),
    }
    rows = [("demonstrations", demos)]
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


def _fresh_learner(task, demos: list, config, *, bc_epochs: int = 0):
    """A learner of ``config``'s settings on ``demos``, seed 0 (the tables' one learner)."""
    import numpy as np

    from trainer.transfer import Learner

    return Learner.fresh(
        task,
        demos,
        policy=config.policy,
        irl=config.irl,
        bc_epochs=bc_epochs,
        seed=0,
        rng=np.random.default_rng(0),
    )


def learner_noise(shipped_demos: dict) -> None:
    """The fresh learner's action std at the demonstrated states, with the task's settings
    and with gSDE (the transfer tasks' default), against the demos' own noise."""
    import torch

    from trainer.config import TransferConfig
    from trainer.tasks import get_task
    from trainer.transfer import pairs

    print()
    print("Learner's action std at the demos' states, before training (mean, min-max):")
    print()
    print("| task | demos' noise | task's learner | gSDE, log std -2.5 |")
    print("|---|---|---|---|")
    for name, demos in shipped_demos.items():
        task = get_task(name)
        config = TransferConfig.for_task(name, budget="smoke", render=False, seed=0)
        obs = torch.as_tensor(pairs(demos).obs)
        cells = []
        for overrides in ((), ("policy.use_sde=true", "policy.log_std_init=-2.5")):
            learner = _fresh_learner(task, demos, config.with_overrides(list(overrides)))
            with torch.no_grad():
                std = learner.model.policy.get_distribution(obs).distribution.stddev.numpy()
            cells.append(f"{std.mean():.2f} ({std.min():.2f}-{std.max():.2f})")
        print(f"| {name} | {task.demo_noise_std} | {cells[0]} | {cells[1]} |")


def input_scaling(shipped_demos: dict, rollouts: int = 5) -> None:
    """How far zero-action rollouts land from ``B_0`` in the cost net's own input scaling
    (``CostNet.for_data``: the demos' mean and std, the std floored)."""
    import numpy as np

    from trainer.irl import CostNet
    from trainer.rollout import rollout
    from trainer.tasks import get_task
    from trainer.transfer import pairs

    print()
    print("Cost-net inputs of zero-action rollouts, in demo stds:")
    print()
    print("| task | inputs | inputs beyond 10 stds | largest | 99th pct |")
    print("|---|---|---|---|---|")
    for name, demos in shipped_demos.items():
        task = get_task(name)
        demo = pairs(demos)
        net = CostNet.for_data(demo.obs, demo.actions, (1,))
        width = demo.actions.shape[1]
        zero = pairs(
            rollout(
                task,
                lambda obs, w=width: np.zeros((len(obs), w)),
                rollouts,
                np.random.default_rng(0),
            )
        )
        x = np.concatenate([zero.obs, zero.actions], axis=1)
        z = np.abs((x - net.mean.numpy()) / net.std.numpy())
        print(
            f"| {name} | {x.shape[1]} | {int((z.max(0) > 10).sum())} | {z.max():.1f} | "
            f"{np.percentile(z, 99):.1f} |"
        )


def discriminator_at_start(shipped_demos: dict, rollouts: int = 8, bc_epochs: int = 300) -> None:
    """Winnow's D before its cost has learned anything (``c = 0``): its logit is then
    ``-log pi(a | s)`` alone, on the demos' pairs and on the learner's own samples, for a
    fresh learner and for one warm-started by behaviour cloning (the default budget's
    epochs). Where this already separates the two, BCE gives the cost net almost no
    gradient: the weights ``sigmoid(-logit)`` on demos and ``sigmoid(logit)`` on samples."""
    import numpy as np
    import torch

    from trainer.config import TransferConfig
    from trainer.policy import log_prob_fn
    from trainer.rollout import rollout, sb3_actor
    from trainer.tasks import get_task
    from trainer.transfer import pairs

    print()
    print(
        "Winnow's D with c = 0 (logit -log pi): mean log pi of the demos' pairs and of the "
        f"learner's own samples ({rollouts} rollouts), D's accuracy and mean BCE gradient weight:"
    )
    print()
    print("| task | learner | log pi, demos | log pi, own samples | accuracy | gradient weight |")
    print("|---|---|---|---|---|---|")
    for name, demos in shipped_demos.items():
        task = get_task(name)
        config = TransferConfig.for_task(name, budget="default", render=False, seed=0)
        demo = pairs(demos)
        for epochs in (0, bc_epochs):
            learner = _fresh_learner(task, demos, config, bc_epochs=epochs)
            actor = sb3_actor(learner.model.policy, deterministic=False, batch=rollouts)
            own = pairs(rollout(task, actor, rollouts, np.random.default_rng(1)))
            log_prob = log_prob_fn(learner.model)
            with torch.no_grad():
                logit_e = -log_prob(torch.as_tensor(demo.obs), torch.as_tensor(demo.actions))
                logit_p = -log_prob(torch.as_tensor(own.obs), torch.as_tensor(own.actions))
            accuracy = ((logit_e > 0).float().mean() + (logit_p < 0).float().mean()) / 2
            weight = (torch.sigmoid(-logit_e).mean() + torch.sigmoid(logit_p).mean()) / 2
            start = f"BC, {epochs} epochs" if epochs else "fresh"
            print(
                f"| {name} | {start} | {-logit_e.mean():.1f} | {-logit_p.mean():.1f} | "
                f"{accuracy:.2f} | {weight:.2g} |"
            )


if __name__ == "__main__":
    main()
