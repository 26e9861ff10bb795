"""Transfer score of the policy as it explores, against the references at the same noise.

The transfer score rates the deterministic policy against the deterministic basic expert
and oracle. A learner with a fixed action noise is trained, and judged by the verdicts, as a
noisy policy; this script scores that noisy policy (each episode's stochastic evaluation,
stored by the worker) against the basic expert and the oracle run with the same noise:

    (C_tar(basic + noise) - C_tar(pi)) / (C_tar(basic + noise) - C_tar(oracle + noise))

next to the deterministic score, per episode, mean and spread over the seeds of each
benchmark folder (a `benchmarks/transfer.py --out`). The two references are rolled out here
(``--rollouts`` each, seeded). It applies only to learners whose noise is the demos' own,
plain Gaussian and fixed (as `gaussian_exploration` sets it up: HalfCheetah); other runs are
refused with the reason.

    python benchmarks/noisy_score.py --task halfcheetah-backward \
        --png benchmarks/figures/noisy-score-halfcheetah.png \
        "task default=benchmarks/out/transfer-hc-base" \
        "candidates at log std -2.5=benchmarks/out/transfer-hc-cls2.5"
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.compare import save_score_figure  # noqa: E402
from benchmarks.transfer import episodes, finished  # noqa: E402
from trainer.experts import basic_expert, load_experts, load_oracle, noisy  # noqa: E402
from trainer.policy import PolicySettings  # noqa: E402
from trainer.report import References, shipped_references  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.run import finished_run  # noqa: E402
from trainer.tasks import Task, get_task  # noqa: E402


def learner_noise_problem(task: Task, policy: PolicySettings) -> str | None:
    """Why a run's learner does not explore with the demos' fixed Gaussian noise, or None."""
    if policy.use_sde:
        return "it explores with gSDE"
    if policy.learn_std or policy.log_std_decay:
        return "its noise changes during the run"
    std = math.exp(policy.log_std_init)
    if not math.isclose(std, task.demo_noise_std, rel_tol=1e-3):
        return f"its noise std is {std:.3f}, the demos' {task.demo_noise_std}"
    return None


def noisy_references(task: Task, n: int, seed: int) -> tuple[References, tuple[float, float], str]:
    """The basic expert and the oracle with the demos' noise: their mean true target costs,
    the standard errors of those, and the oracle's own std per action (what PPO left it)."""
    rng = np.random.default_rng(seed)
    noise = task.demo_noise_std
    acts = basic_expert(task, load_experts(task), n, noise_std=noise, rng=rng)
    basic = np.array([t.target_cost for t in rollout(task, acts, n, rng)])
    oracle_policy = load_oracle(task).policy
    oracle_mean = sb3_actor(oracle_policy, deterministic=True)
    oracle = np.array(
        [t.target_cost for t in rollout(task, noisy(oracle_mean, noise, rng), n, rng)]
    )
    own_std = oracle_policy.log_std.detach().exp().numpy()
    return (
        References(basic_expert=float(basic.mean()), oracle=float(oracle.mean())),
        (float(basic.std() / np.sqrt(n)), float(oracle.std() / np.sqrt(n))),
        f"{own_std.min():.2f}-{own_std.max():.2f}",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--png", type=Path, required=True, help="where the figure goes")
    parser.add_argument("--rollouts", type=int, default=400, help="per noisy reference")
    parser.add_argument("--seed", type=int, default=0, help="of the references' rollouts")
    parser.add_argument("runs", nargs="+", metavar="LABEL=DIR", help="a transfer.py --out")
    args = parser.parse_args()
    try:
        task = get_task(args.task)
    except KeyError as exc:
        parser.error(str(exc))
    folders = []
    for item in args.runs:
        label, sep, folder = item.rpartition("=")
        found = sorted(Path(folder).glob(f"{args.task}-seed*"))
        seeds = [d for d in found if finished(d)]
        if not sep or not seeds:
            parser.error(f"{item!r}: expected LABEL=DIR with finished {args.task}-seed* runs")
        if len(seeds) < len(found):
            left = ", ".join(d.name for d in found if d not in seeds)
            print(f"{label}: left out, not finished: {left}")
        for seed_dir in seeds:
            try:
                problem = learner_noise_problem(task, finished_run(seed_dir).config.policy)
            except LookupError as exc:
                parser.error(str(exc))
            if problem:
                parser.error(f"{seed_dir}: the noisy score does not apply, {problem}")
        folders.append((label, seeds))

    det_refs = shipped_references(task)
    if det_refs is None:
        parser.error(
            f"{task.name} has no shipped experts.json (run `winnow demos --task {task.name}`)"
        )
    noisy_refs, (basic_se, oracle_se), oracle_std = noisy_references(task, args.rollouts, args.seed)
    print(
        f"references (true target cost; noisy: {args.rollouts} rollouts each here, noise std "
        f"{task.demo_noise_std}, +- one standard error): basic expert {det_refs.basic_expert:.1f} "
        f"deterministic, {noisy_refs.basic_expert:.1f} +- {basic_se:.1f} noisy; oracle "
        f"{det_refs.oracle:.1f} deterministic, {noisy_refs.oracle:.1f} +- {oracle_se:.1f} noisy "
        f"(the oracle's own std: {oracle_std})\n"
    )

    results = []
    for label, seeds in folders:
        runs = [episodes(d) for d in seeds]
        n_ep = min(len(r) for r in runs)
        det = np.array([[e["evaluation"]["target_cost"] for e in r[:n_ep]] for r in runs])
        sto = np.array(
            [[e["evaluation"]["target_cost_stochastic"] for e in r[:n_ep]] for r in runs]
        )
        det_score, sto_score = det_refs.score(det), noisy_refs.score(sto)
        results.append((label, len(seeds), det_score, sto_score))
        print(f"{label} ({len(seeds)} seeds)\n")
        print("| episode | deterministic score | noisy score | noisy target cost |")
        print("|---|---|---|---|")
        for i in range(n_ep):
            print(
                f"| {i + 1} | {det_score[:, i].mean():.2f} +- {det_score[:, i].std():.2f} "
                f"| {sto_score[:, i].mean():.2f} +- {sto_score[:, i].std():.2f} "
                f"| {sto[:, i].mean():.1f} |"
            )
        per_seed = ", ".join(
            f"{d.name.rsplit('-', 1)[1]} {a:.2f} / {b:.2f}"
            for d, a, b in zip(seeds, det_score[:, -1], sto_score[:, -1], strict=True)
        )
        print(f"\nper seed at episode {n_ep} (deterministic / noisy): {per_seed}\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for i, (label, n, det_score, sto_score) in enumerate(results):
        ep = np.arange(1, det_score.shape[1] + 1)
        for score, style, kind in ((det_score, "o-", "deterministic"), (sto_score, "s--", "noisy")):
            mean, std = score.mean(axis=0), score.std(axis=0)
            ax.plot(ep, mean, style, color=f"C{i}", ms=3, label=f"{label}, {kind} ({n} seeds)")
            ax.fill_between(ep, mean - std, mean + std, color=f"C{i}", alpha=0.1)
    save_score_figure(
        fig,
        ax,
        args.png,
        title=f"{args.task}: the policy with and without its noise (mean +- std over seeds)",
        ylabel="transfer score",
        legend="lower right",
    )
    print(f"figure: {args.png}")


if __name__ == "__main__":
    main()
