"""The `winnow` command line: tasks | demos | train | serve | token."""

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
    """The first paragraphs of the docstrings under a dataclass's fields (they become
    `--help`), each joined onto one line."""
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
            paragraph = nxt.value.value.strip().split("\n\n")[0]
            docs[node.target.id] = " ".join(paragraph.split())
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


def _task(name: str, *, transfer: bool = False):
    """The named task; with ``transfer``, one that a run can be made of."""
    from trainer.tasks import get_task, require_transfer

    try:
        task = get_task(name)
        return require_transfer(task) if transfer else task
    except KeyError as exc:
        raise CliError(exc.args[0] + " (see `winnow tasks`)") from None
    except ValueError as exc:
        raise CliError(str(exc)) from None


def cmd_tasks(args: argparse.Namespace) -> None:
    from trainer.experts import shipped_dir
    from trainer.tasks import all_tasks

    for task in all_tasks():
        shipped = "demos shipped" if (shipped_dir(task) / "demos.npz").exists() else "no demos"
        print(f"{task.name:<24} {task.description}  [{shipped}]")
    print("(tasks without a target task are for `benchmarks/paper.py imitation` only)")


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
        reuse_oracle=args.reuse_oracle,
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

    task = _task(args.task, transfer=True)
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
        config = TransferConfig.for_task(
            task.name,
            seed=args.seed,
            budget=args.budget,
            beta=args.beta,
            epsilon=args.epsilon,
            candidates=args.candidates,
            episode_steps=args.episode_steps,
            render=not args.no_render,
            emulator=emulator,
        )
        config = config.with_overrides(args.set or [])
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if config.irl.cost_obs:
        width = task.make_env().observation_space.shape[0]
        if max(config.irl.cost_obs) >= width:
            raise CliError(
                f"irl.cost_obs {','.join(map(str, config.irl.cost_obs))}: {task.name}'s "
                f"observation has {width} coordinates (0 to {width - 1})"
            )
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


def _serve_settings(args: argparse.Namespace):
    from pydantic import ValidationError

    from server.settings import Settings

    given = {
        "data_dir": args.data_dir,
        "host": args.host,
        "port": args.port,
        "task": args.task,
        "budget": args.budget,
        "render": False if args.no_render else None,
        "worker": False if args.no_worker else None,
    }
    try:  # flags win over WINNOW_* variables, which win over the defaults
        return Settings(**{k: v for k, v in given.items() if v is not None})
    except ValidationError as exc:
        raise CliError(str(exc).splitlines()[-1]) from None


def cmd_render(args: argparse.Namespace) -> None:
    from trainer.clips import rerender_episode
    from trainer.render import RenderSettings
    from trainer.run import open_store

    data_dir = Path(args.data_dir)
    if not (data_dir / "winnow.db").exists():
        raise CliError(f"no store in {data_dir}: pass the --data-dir of the run")
    try:
        settings = RenderSettings(width=args.width, height=args.height, fps=args.fps)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    try:
        count = rerender_episode(
            open_store(data_dir), data_dir, args.run, args.episode, settings=settings
        )
    except LookupError as exc:
        raise CliError(f"{exc.args[0]} in {data_dir}") from None
    print(f"rendered {count} clips of run {args.run}, episode {args.episode}")


def cmd_serve(args: argparse.Namespace) -> None:
    import uvicorn

    from server.app import create_app
    from server.auth import ensure_admin, login_url
    from trainer.run import open_store

    settings = _serve_settings(args)
    task = _task(settings.task, transfer=True)
    if settings.budget not in _budgets():
        raise CliError(f"unknown budget {settings.budget!r}; choose one of {', '.join(_budgets())}")
    _writable_dir(settings.data_dir)
    factory = open_store(settings.data_dir, settings.database_url)
    token = ensure_admin(factory)
    factory.kw["bind"].dispose()
    print(f"Winnow on {settings.base_url} (data in {settings.data_dir}, task {task.name})")
    if token is not None:
        link = login_url(settings.base_url, token)
        print(f"Open this link to sign in as admin (shown once):\n    {link}")
    else:
        print(
            "For a new admin link (the old one stops working): "
            f"winnow token --admin --data-dir {settings.data_dir}"
        )
    sys.stdout.flush()
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info" if args.verbose else "warning",
        timeout_graceful_shutdown=10,
    )


def cmd_token(args: argparse.Namespace) -> None:
    from server.auth import login_url, mint_admin_token
    from server.settings import Settings
    from trainer.run import open_store

    if not args.admin:
        raise CliError("labeler tokens are made by an admin: POST /api/labelers (see README)")
    settings = Settings(data_dir=Path(args.data_dir), port=args.port)
    factory = open_store(_writable_dir(settings.data_dir), settings.database_url)
    token = mint_admin_token(factory)
    print(login_url(settings.base_url, token))


def cmd_worker(args: argparse.Namespace) -> None:
    import signal
    import time

    from server.supervisor import WorkerSupervisor
    from trainer.store import make_engine, session_factory, sqlite_url

    data_dir = _writable_dir(Path(args.data_dir))
    engine = make_engine(args.database_url or sqlite_url(data_dir))

    def on_sigterm(signum, frame):  # `docker stop`: stop the worker like Ctrl-C does
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_sigterm)
    supervisor = WorkerSupervisor(
        session_factory(engine, read_only=True),
        data_dir=data_dir,
        database_url=args.database_url,
        poll_s=args.poll,
    )
    print(f"winnow worker: working on the runs in {data_dir}", flush=True)
    with supervisor:
        while True:
            supervisor.poll()
            time.sleep(args.poll)


def _budgets() -> list[str]:
    from trainer.config import BUDGETS

    return sorted(BUDGETS)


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
        "--reuse-experts",
        action="store_true",
        help="keep the mode experts; retrain the oracle, re-record demos",
    )
    demos.add_argument(
        "--reuse-oracle",
        action="store_true",
        help="keep the oracle (with --reuse-experts: only re-record the demos)",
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
    train.add_argument("--beta", type=float, default=0.0, help=cfg["beta"])
    train.add_argument("--epsilon", type=float, default=0.1, help=cfg["epsilon"])
    train.add_argument("--candidates", type=int, help=cfg["candidates"])
    train.add_argument("--episode-steps", type=int, help=cfg["episode_steps"])
    train.add_argument("--no-render", action="store_true", help="skip clips (emulator only)")
    train.add_argument("--temperature", type=float, help=emu["temperature"] + " (task default)")
    train.add_argument("--mistake-rate", type=float, default=0.0, help=emu["mistake_rate"])
    train.add_argument("--skip-rate", type=float, default=0.0, help=emu["skip_rate"])
    train.add_argument("--myopic-discount", type=float, default=1.0, help=emu["myopic_discount"])
    train.add_argument(
        "--set",
        action="append",
        metavar="SECTION.FIELD=VALUE",
        help="override a learner setting, e.g. policy.log_std_init=-2 or irl.grad_penalty=1",
    )
    train.set_defaults(func=cmd_train)

    render = sub.add_parser("render", help="render an episode's clips again from stored qpos")
    render.add_argument("--run", type=int, required=True, help="run id")
    render.add_argument("--episode", type=int, required=True, help="episode index")
    render.add_argument("--data-dir", default="winnow-data", help="folder of the store")
    render.add_argument("--width", type=int, default=240, help="frame width in pixels (even)")
    render.add_argument("--height", type=int, default=240, help="frame height in pixels (even)")
    render.add_argument("--fps", type=int, default=30, help="clip frame rate")
    render.set_defaults(func=cmd_render)

    serve = sub.add_parser("serve", help="the labeling server, its REST API and the worker")
    serve.add_argument("--task", help="task of the run started if the store has none of it")
    serve.add_argument("--budget", choices=sorted(BUDGETS), help=cfg["budget"])
    serve.add_argument("--data-dir", help="folder of the store and artifacts (winnow-data)")
    serve.add_argument("--host", help="address to listen on (127.0.0.1)")
    serve.add_argument("--port", type=int, help="port to listen on (8000)")
    serve.add_argument("--no-render", action="store_true", help="no clips for the new run")
    serve.add_argument("--no-worker", action="store_true", help="the worker runs elsewhere")
    serve.set_defaults(func=cmd_serve)

    worker = sub.add_parser("worker", help="run the worker for the store's runs (no server)")
    worker.add_argument("--data-dir", default="winnow-data", help="folder of the store")
    worker.add_argument("--database-url", help="SQLAlchemy URL (default: SQLite in --data-dir)")
    worker.add_argument("--poll", type=float, default=0.5, help="seconds between looks")
    worker.set_defaults(func=cmd_worker)

    token = sub.add_parser("token", help="print a new admin sign-in link")
    token.add_argument("--admin", action="store_true", help="a new token for the admin")
    token.add_argument("--data-dir", default="winnow-data", help="folder of the store")
    token.add_argument("--port", type=int, default=8000, help="port in the printed link")
    token.set_defaults(func=cmd_token)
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
