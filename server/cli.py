"""The `winnow` command line: tasks | demos | train."""

from __future__ import annotations

import argparse
import ast
import inspect
import itertools
import logging
import os
import sys
from pathlib import Path

log = logging.getLogger("winnow")


class CliError(Exception):
    """A user mistake: printed as one line, exit status 2."""


def field_docs(cls: type) -> dict[str, str]:
    """The one-line docstrings under a dataclass's fields (they become `--help`)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    docs = {}
    for node, nxt in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            docs[node.target.id] = nxt.value.value.strip().splitlines()[0]
    return docs


def _writable_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".winnow-write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise CliError(
            f"data folder {path} is not writable ({exc.strerror}); pass --data-dir with a "
            "folder you can write to"
        ) from None
    return path


def _task(name: str):
    from trainer.tasks import get_task

    try:
        return get_task(name)
    except KeyError as exc:
        raise CliError(exc.args[0] + " (see `winnow tasks`)") from None


def cmd_tasks(args: argparse.Namespace) -> None:
    from trainer.experts import shipped_dir
    from trainer.tasks import all_tasks

    for task in all_tasks():
        shipped = "demos shipped" if (shipped_dir(task) / "demos.npz").exists() else "no demos"
        print(f"{task.name:<24} {task.description}  [{shipped}]")


def cmd_demos(args: argparse.Namespace) -> None:
    from trainer.experts import make_shipped

    task = _task(args.task)
    if args.n_demos < len(task.mode_costs):
        raise CliError(f"--n-demos must be at least {len(task.mode_costs)} (one per mode)")
    out = Path(args.out) if args.out else None
    if out is not None:
        _writable_dir(out)
    report = make_shipped(
        task,
        seed=args.seed,
        n_demos=args.n_demos,
        out=out,
        progress=True,
        reuse_experts=args.reuse_experts,
    )
    print(
        f"{task.name}: {report.n_demos} demos (modes {sorted(set(report.demo_modes))}), "
        f"demo basic cost {report.demo_basic_cost:.2f}; target cost: basic expert "
        f"{report.basic_target_cost:.2f} +- {report.basic_target_cost_std:.2f}, oracle "
        f"{report.oracle_target_cost:.2f} +- {report.oracle_target_cost_std:.2f}"
    )


def cmd_train(args: argparse.Namespace) -> None:
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.experts import shipped_dir

    task = _task(args.task)
    if not args.emulator:
        raise CliError(
            "without --emulator the verdicts come from people: start `winnow serve` instead"
        )
    if not (shipped_dir(task) / "demos.npz").exists():
        raise CliError(
            f"task {task.name} has no demonstrations: run `winnow demos --task {task.name}`"
        )
    data_dir = _writable_dir(Path(args.data_dir))
    try:
        emulator = EmulatorSettings(
            temperature=args.temperature or task.emulator_temperature,
            mistake_rate=args.mistake_rate,
            skip_rate=args.skip_rate,
            myopic_discount=args.myopic_discount,
        )
        config = TransferConfig(
            task=task.name,
            seed=args.seed,
            budget=args.budget,
            beta=args.beta,
            epsilon=args.epsilon,
            render=not args.no_render,
            emulator=emulator,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    import numpy as np

    from trainer.labelers import EmulatorLabeler
    from trainer.run import open_store, resume_or_create, run_report, run_with_progress

    factory = open_store(data_dir)
    run = resume_or_create(factory, config, data_dir)
    labeler = EmulatorLabeler(Emulator(emulator, np.random.default_rng([config.seed, 7])), factory)
    run_with_progress(factory, run, labeler, data_dir=data_dir)
    table, plot = run_report(factory, run.id, data_dir)
    print(table)
    print(f"plot: {plot}")


def build_parser() -> argparse.ArgumentParser:
    from trainer.config import BUDGETS, TransferConfig
    from trainer.emulator import EmulatorSettings

    cfg = field_docs(TransferConfig)
    emu = field_docs(EmulatorSettings)
    parser = argparse.ArgumentParser(
        prog="winnow", description="Task transfer from accept/reject verdicts."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", required=True)

    sub.add_parser("tasks", help="list the registered tasks").set_defaults(func=cmd_tasks)

    demos = sub.add_parser("demos", help="train PPO experts on c_b and record demonstrations")
    demos.add_argument("--task", required=True, help=cfg["task"])
    demos.add_argument("--seed", type=int, default=0, help=cfg["seed"])
    demos.add_argument("--n-demos", type=int, default=50, help="demonstrations to record")
    demos.add_argument("--out", help="output folder (default: the task's shipped folder)")
    demos.add_argument(
        "--reuse-experts", action="store_true", help="keep the mode experts; retrain the oracle, re-record demos"
    )
    demos.set_defaults(func=cmd_demos)

    train = sub.add_parser("train", help="run transfer headless, verdicts from the emulator")
    train.add_argument("--task", default="reacher-two-targets", help=cfg["task"])
    train.add_argument("--emulator", action="store_true", help="verdicts from the scripted expert")
    train.add_argument("--budget", choices=sorted(BUDGETS), default="default", help=cfg["budget"])
    train.add_argument(
        "--data-dir", default="winnow-data", help="folder of the store and artifacts"
    )
    train.add_argument("--seed", type=int, default=0, help=cfg["seed"])
    train.add_argument("--beta", type=float, default=0.2, help=cfg["beta"])
    train.add_argument("--epsilon", type=float, default=0.1, help=cfg["epsilon"])
    train.add_argument("--no-render", action="store_true", help="skip clips (emulator only)")
    train.add_argument("--temperature", type=float, help=emu["temperature"] + " (task default)")
    train.add_argument("--mistake-rate", type=float, default=0.0, help=emu["mistake_rate"])
    train.add_argument("--skip-rate", type=float, default=0.0, help=emu["skip_rate"])
    train.add_argument("--myopic-discount", type=float, default=1.0, help=emu["myopic_discount"])
    train.set_defaults(func=cmd_train)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    import torch

    torch.set_num_threads(1)  # small MLPs on 2 cores: more threads only contend
    try:
        args.func(args)
    except CliError as exc:
        print(f"winnow: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("winnow: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
