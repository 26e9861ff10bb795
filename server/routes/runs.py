"""Runs: create with a task and config, list, get, pause, resume, stop."""

from __future__ import annotations

import json
import uuid
from pathlib import Path

from fastapi import APIRouter, HTTPException, status

from server.deps import (
    Admin,
    CurrentPrincipal,
    Id,
    Reader,
    SerialWriter,
    SettingsDep,
    Writer,
    not_found,
)
from server.routes.views import run_public
from server.schemas import RunCreate, RunPublic
from trainer.config import TransferConfig
from trainer.emulator import EmulatorSettings
from trainer.store import (
    RunRecord,
    create_run,
    get_run,
    list_runs,
    set_labelers_per_candidate,
    set_run_state,
)
from trainer.types import RunState

router = APIRouter(prefix="/api/runs", tags=["runs"])

# Which states each action may start from.
TRANSITIONS: dict[str, tuple[tuple[RunState, ...], RunState]] = {
    "pause": ((RunState.CREATED, RunState.RUNNING), RunState.PAUSED),
    "resume": ((RunState.PAUSED, RunState.FAILED), RunState.RUNNING),
    "stop": (
        (RunState.CREATED, RunState.RUNNING, RunState.PAUSED, RunState.FAILED),
        RunState.STOPPED,
    ),
}


def new_run(
    writer: SerialWriter,
    config: TransferConfig,
    *,
    data_dir: Path,
    labelers_per_candidate: int = 1,
) -> RunRecord:
    """Add a run in state ``created`` with its artifacts folder and its ``config.json``."""
    wanted = json.loads(json.dumps(config.to_dict()))
    artifacts = f"runs/{config.task}-{uuid.uuid4().hex[:8]}"
    (data_dir / artifacts).mkdir(parents=True, exist_ok=True)
    (data_dir / artifacts / "config.json").write_text(json.dumps(wanted, indent=1))
    with writer.begin() as session:
        run = create_run(
            session, task=config.task, seed=config.seed, config=wanted, artifacts_dir=artifacts
        )
        set_labelers_per_candidate(session, run.id, labelers_per_candidate)
    return run


def transfer_config(body: RunCreate) -> TransferConfig:
    """The worker's config for a run request; 422 naming the field at fault."""
    from trainer.tasks import get_task, require_transfer

    try:
        task = require_transfer(get_task(body.task))
    except KeyError as exc:
        raise _invalid("task", exc.args[0]) from None
    except ValueError as exc:
        raise _invalid("task", str(exc)) from None
    emulator = None if body.emulator is None else EmulatorSettings(**body.emulator.model_dump())
    try:
        return TransferConfig.for_task(
            task.name,
            seed=body.seed,
            budget=body.budget,
            beta=body.beta,
            epsilon=body.epsilon,
            render=body.render,
            emulator=emulator,
        )
    except ValueError as exc:
        raise _invalid("config", str(exc)) from None


def _invalid(field: str, message: str) -> HTTPException:
    return HTTPException(
        status.HTTP_422_UNPROCESSABLE_CONTENT,
        detail=[{"loc": ["body", field], "msg": message, "type": "value_error"}],
    )


@router.get("", response_model=list[RunPublic], summary="List the runs you may see")
def list_all(reader: Reader, who: CurrentPrincipal) -> list[RunPublic]:
    with reader.begin() as session:
        return [run_public(session, r) for r in list_runs(session) if who.may_see(r.id)]


@router.post(
    "", response_model=RunPublic, status_code=status.HTTP_201_CREATED, summary="Create a run"
)
def create(
    body: RunCreate, writer: Writer, reader: Reader, settings: SettingsDep, admin: Admin
) -> RunPublic:
    config = transfer_config(body)
    run = new_run(
        writer,
        config,
        data_dir=settings.data_dir,
        labelers_per_candidate=body.labelers_per_candidate,
    )
    with reader.begin() as session:  # the answer only reads: no need to queue for the writer
        return run_public(session, run)


@router.get("/{run_id}", response_model=RunPublic, summary="Get a run")
def get(run_id: Id, reader: Reader, who: CurrentPrincipal) -> RunPublic:
    with reader.begin() as session:
        run = get_run(session, run_id)
        if run is None or not who.may_see(run_id):
            raise not_found("run", run_id)
        return run_public(session, run)


STATE_CONFLICT = {409: {"description": "The run's state does not allow this"}}


def _transition(run_id: int, action: str, writer: SerialWriter) -> RunPublic:
    sources, target = TRANSITIONS[action]
    with writer.begin() as session:
        run = get_run(session, run_id)
        if run is None:
            raise not_found("run", run_id)
        if run.state not in sources:
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                detail=f"cannot {action} run {run_id}: it is {run.state.value}",
            )
        return run_public(session, set_run_state(session, run_id, target))


@router.post(
    "/{run_id}/pause", response_model=RunPublic, responses=STATE_CONFLICT, summary="Pause a run"
)
def pause(run_id: Id, writer: Writer, admin: Admin) -> RunPublic:
    """The worker stops; a batch out for verdicts stays open until it is selected."""
    return _transition(run_id, "pause", writer)


@router.post(
    "/{run_id}/resume",
    response_model=RunPublic,
    responses=STATE_CONFLICT,
    summary="Resume a paused run",
)
def resume(run_id: Id, writer: Writer, admin: Admin) -> RunPublic:
    """The worker starts again after the last selected episode (also for a failed run)."""
    return _transition(run_id, "resume", writer)


@router.post(
    "/{run_id}/stop",
    response_model=RunPublic,
    responses=STATE_CONFLICT,
    summary="Stop a run for good",
)
def stop(run_id: Id, writer: Writer, admin: Admin) -> RunPublic:
    return _transition(run_id, "stop", writer)
