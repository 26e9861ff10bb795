"""How good the candidates a checkpoint would show are, at other exploration noise levels.

Algorithm 1 improves the policy through the half of a batch the teacher accepts. Whether
that half can pull the deterministic policy (what the transfer score measures) forward
depends on the candidates' noise: too wide, and even the best of them is worse than the
policy's own mean; too narrow, and they all look alike. This script reloads the checkpoints
of a finished run after the given episodes, sets the policy's log std to each given value,
samples K candidates (as ``sample_candidates`` does: with gSDE the log std is that of the
exploration weights, drawn once per trajectory; otherwise of the actions, drawn per step),
lets the task's emulator judge them (with its rejection cap), and prints the true target cost
of the deterministic policy, of all candidates, of the accepted ones and of the best tenth
(by the emulator's hidden cost). Nothing is trained.

With ``--weight-stds`` it draws the candidates another way instead: each is the noiseless
policy with its action layer's weights moved by its own matrix of N(0, sigma^2) entries, kept
for the whole trajectory (the form of a gSDE candidate, ``latent(s) @ E`` on the mean, for a
learner that explores per step). Whether such candidates can beat the noiseless policy says
whether its gait is a local peak in parameter space: if every spread makes the accepted half
worse, the verdicts have nothing nearby to point at.

    python benchmarks/candidate_noise.py \
        --run benchmarks/out/transfer-g95-rn-k100/reacher-two-targets-seed1 \
        --episodes 2 5 8 --log-stds -2.5 -3.0 -3.5 -4.0 -4.5 \
        --png benchmarks/figures/candidate-noise-reacher.png
    python benchmarks/candidate_noise.py --run ... --weight-stds 0 0.003 0.006 0.012 --png ...
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.stored_run import learner_after, open_run  # noqa: E402
from trainer.emulator import Emulator, EmulatorSettings, hidden_cost  # noqa: E402
from trainer.rollout import rollout, sb3_actor  # noqa: E402
from trainer.types import Verdict  # noqa: E402


def judge_batch(trajs, emulator: Emulator) -> dict[str, float]:
    """Mean true target cost of a batch, of what the emulator accepts and of its best tenth."""
    target = np.array([t.target_cost for t in trajs])
    hidden = np.array([hidden_cost(t) for t in trajs])
    accepted = np.array([v is Verdict.ACCEPT for v in emulator.judge(trajs)])
    best = np.argsort(hidden, kind="stable")[: max(1, len(trajs) // 10)]
    return {
        "all": float(target.mean()),
        "accepted": float(target[accepted].mean()),
        "best_tenth": float(target[best].mean()),
        "hidden_std": float(hidden.std()),
    }


def weight_noise_actor(policy, sigma: float, k: int, generator: torch.Generator):
    """Action function of ``k`` noiseless copies of an SB3 policy, each with its action
    layer's weights moved by its own N(0, sigma^2) matrix (raw actions; ``rollout`` clips)."""
    net = policy.action_net
    moves = torch.randn(k, net.in_features, net.out_features, generator=generator) * sigma

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            tensor = torch.as_tensor(obs, dtype=torch.float32)
            features = policy.extract_features(tensor, policy.pi_features_extractor)
            latent = policy.mlp_extractor.forward_actor(features)
            return (net(latent) + torch.einsum("bi,bij->bj", latent, moves)).numpy()

    return act


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="data folder of a finished run")
    parser.add_argument("--episodes", type=int, nargs="+", default=[2, 5, 8])
    parser.add_argument("--log-stds", type=float, nargs="+", default=[-2.5, -3.0, -3.5, -4.0])
    parser.add_argument(
        "--weight-stds",
        type=float,
        nargs="+",
        help="draw the candidates by moving the action layer's weights instead (see above)",
    )
    parser.add_argument("--candidates", type=int, default=100, help="K per log std")
    parser.add_argument("--rollouts", type=int, default=50, help="of the deterministic policy")
    parser.add_argument("--png", type=Path, required=True)
    args = parser.parse_args()
    worker = open_run(parser, args.run)
    task = worker.task
    rng = np.random.default_rng(0)
    generator = torch.Generator().manual_seed(0)
    spreads = args.weight_stds if args.weight_stds else args.log_stds
    spread_name = "weight std" if args.weight_stds else "log std"
    emulator = Emulator(EmulatorSettings(temperature=task.emulator_temperature), rng)
    results: dict[int, tuple[float, list[dict[str, float]]]] = {}
    print(
        f"run {args.run}: K = {args.candidates} candidates per log std, emulator T = "
        f"{task.emulator_temperature}; true target cost (the oracle's is the floor)"
        + ("; candidates move the action layer's weights" if args.weight_stds else "")
    )
    print(
        f"| episode | {spread_name} | deterministic | all candidates | accepted | best tenth "
        "| std of C_h |"
    )
    print("|---|---|---|---|---|---|---|")
    for k in args.episodes:
        policy = learner_after(parser, worker, k).model.policy
        det = rollout(task, sb3_actor(policy, deterministic=True), args.rollouts, rng)
        det_cost = float(np.mean([t.target_cost for t in det]))
        rows = []
        for spread in spreads:
            if args.weight_stds:
                actor = weight_noise_actor(policy, spread, args.candidates, generator)
            else:
                with torch.no_grad():
                    policy.log_std.fill_(spread)
                actor = sb3_actor(policy, deterministic=False, batch=args.candidates)
            row = judge_batch(rollout(task, actor, args.candidates, rng), emulator)
            rows.append(row)
            print(
                f"| {k} | {spread:.3g} | {det_cost:.2f} | {row['all']:.2f} | "
                f"{row['accepted']:.2f} | {row['best_tenth']:.2f} | {row['hidden_std']:.2f} |"
            )
        results[k] = (det_cost, rows)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(results), figsize=(4.2 * len(results), 3.8), dpi=100, sharey=True, squeeze=False
    )
    for ax, (k, (det_cost, rows)) in zip(axes[0], results.items(), strict=True):
        for key, label, style in (
            ("all", "all candidates", "C0-"),
            ("accepted", "accepted", "C1-"),
            ("best_tenth", "best tenth", "C2-"),
        ):
            ax.plot(spreads, [r[key] for r in rows], style, marker="o", label=label)
        ax.axhline(det_cost, color="black", ls="--", label="deterministic policy")
        ax.set_title(f"after episode {k}")
        ax.set_xlabel(f"{spread_name} of the candidates")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("true target cost (lower is better)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{task.name}: candidates at other noise levels")
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png)
    plt.close(fig)
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
