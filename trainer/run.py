"""Creating, resuming and reporting runs: the glue between the CLI and the worker."""

from __future__ import annotations

import json
import logging
import uuid
from pathlib import Path

from sqlalchemy.orm import Session, sessionmaker
from tqdm import tqdm

from trainer.config import TransferConfig
from trainer.labelers import Labeler
from trainer.report import episode_table, plot_target_return, shipped_references
from trainer.store import (
    RunRecord,
    create_run,
    get_run,
    list_episodes,
    list_runs,
    make_engine,
    session_factory,
    sqlite_url,
)
from trainer.store.engine import DB_FILENAME
from trainer.tasks import get_task
from trainer.types import EpisodeState, RunState
from trainer.worker import TransferWorker

log = logging.getLogger(__name__)


def open_store(data_dir: Path, url: str | None = None) -> sessionmaker[Session]:
    """The store of a data folder (SQLite file by default, any SQLAlchemy URL otherwise)."""
    return session_factory(make_engine(url or sqlite_url(data_dir)))


def finished_run(data_dir: Path) -> TransferWorker:
    """A worker without a labeler over the one run of a data folder, for analyses of it (its
    checkpoints, selected sets, batches); ``LookupError`` unless there is exactly one."""
    if not (data_dir / DB_FILENAME).exists():
        raise LookupError(f"{data_dir} has no store ({DB_FILENAME})")
    factory = open_store(data_dir)
    with factory.begin() as session:
        runs = list_runs(session)
    if len(runs) != 1:
        raise LookupError(f"{data_dir} holds {len(runs)} runs; these analyses read one")
    return TransferWorker(factory, runs[0].id, labeler=None, data_dir=data_dir)


def resume_or_create(
    factory: sessionmaker[Session], config: TransferConfig, data_dir: Path
) -> RunRecord:
    """The unfinished run with exactly this config, or a new one. A stored config is read
    with today's defaults for the settings it predates, so a run started before an upgrade
    that only added options resumes."""
    wanted = _as_json(config)
    with factory.begin() as session:
        for run in list_runs(session):
            if _as_today(run.config) == wanted and run.state not in (
                RunState.DONE,
                RunState.STOPPED,
            ):
                log.warning("resuming run %d", run.id)
                return run
        artifacts = f"runs/{config.task}-{uuid.uuid4().hex[:8]}"
        (data_dir / artifacts).mkdir(parents=True, exist_ok=True)
        run = create_run(
            session, task=config.task, seed=config.seed, config=wanted, artifacts_dir=artifacts
        )
    (data_dir / artifacts / "config.json").write_text(json.dumps(wanted, indent=1))
    return run


def _as_today(stored: dict) -> dict | None:
    """A stored config with the settings it lacks at their defaults; None if this version
    cannot read it (a setting it does not know, or a value it refuses)."""
    try:
        return _as_json(TransferConfig.from_dict(stored))
    except (TypeError, ValueError):
        return None


def _as_json(config: TransferConfig) -> dict:
    """A config as the store holds it (tuples as lists)."""
    return json.loads(json.dumps(config.to_dict()))


def run_with_progress(
    factory: sessionmaker[Session], run: RunRecord, labeler: Labeler, *, data_dir: Path
) -> None:
    """Run the worker in this process with a progress bar on stderr."""
    bar = tqdm(total=1, unit="step", dynamic_ncols=True, leave=False)

    def progress(phase: str, done: int, total: int) -> None:
        if bar.total != total:
            bar.reset(total=total)
        bar.set_description(phase, refresh=False)
        bar.update(done - bar.n)

    try:
        TransferWorker(factory, run.id, labeler, data_dir=data_dir, progress=progress).run_all()
    finally:
        bar.close()


def run_report(factory: sessionmaker[Session], run_id: int, data_dir: Path) -> tuple[str, Path]:
    """Write ``report.md`` and ``target_return.png`` next to the run's artifacts."""
    with factory.begin() as session:
        episodes = [
            e
            for e in list_episodes(session, run_id)
            if e.index > 0 and e.state is EpisodeState.SELECTED
        ]
        run = get_run(session, run_id)
    task = get_task(run.task)
    refs = shipped_references(task)
    stats = [e.stats for e in episodes]
    table = episode_table(stats, refs)
    out = data_dir / run.artifacts_dir
    (out / "report.md").write_text(f"# Run {run_id}: {task.name}\n\n{table}\n")
    plot = out / "target_return.png"
    plot_target_return(
        plot,
        {
            "Winnow (deterministic)": [
                (s["episode"], s["evaluation"]["target_cost"]) for s in stats
            ],
            "Winnow (stochastic)": [
                (s["episode"], s["evaluation"]["target_cost_stochastic"]) for s in stats
            ],
        },
        refs,
        title=f"{task.name}, run {run_id}",
    )
    return table, plot
