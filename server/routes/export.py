"""Export (admins): a run's candidates and verdicts as JSON lines or CSV, trajectories as npz.

Exports carry the true costs, which are for evaluation only: labelers never see them.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from typing import Any, Literal

from fastapi import APIRouter
from fastapi.responses import FileResponse, StreamingResponse

from server.deps import Admin, Id, Reader, SettingsDep, not_found
from server.routes.candidates import artifact, visible_candidate
from trainer.store import (
    effective_verdicts,
    get_run,
    list_episodes,
    majority,
    run_candidates,
    run_verdicts,
    selection_reasons,
)

router = APIRouter(prefix="/api", tags=["export"])

Format = Literal["jsonl", "csv"]
MEDIA = {"jsonl": "application/x-ndjson", "csv": "text/csv"}
CANDIDATE_FIELDS = [
    "run_id", "episode", "candidate_id", "index", "source", "length", "true_basic_cost",
    "true_target_cost", "learned_cost", "accepts", "rejects", "verdict", "selection",
    "traj_path", "clip_path",
]  # fmt: skip
VERDICT_FIELDS = [
    "verdict_id", "run_id", "episode", "candidate_id", "candidate_index", "labeler_id",
    "labeler", "verdict", "response_ms", "created_at",
]  # fmt: skip


def _lines(rows: list[dict[str, Any]], fields: list[str], fmt: Format) -> Iterator[str]:
    if fmt == "jsonl":
        for row in rows:
            yield json.dumps(row) + "\n"
        return
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(row)
        yield buffer.getvalue()
        buffer.seek(0)
        buffer.truncate()
    yield buffer.getvalue()


def _respond(rows: list[dict[str, Any]], fields: list[str], fmt: Format, name: str):
    return StreamingResponse(
        _lines(rows, fields, fmt),
        media_type=MEDIA[fmt],
        headers={"Content-Disposition": f'attachment; filename="{name}.{fmt}"'},
    )


@router.get(
    "/runs/{run_id}/export/candidates.{fmt}",
    response_class=StreamingResponse,
    summary="A run's candidates, with true costs, verdicts and selection",
)
def candidates(run_id: Id, fmt: Format, reader: Reader, admin: Admin):
    with reader.begin() as session:
        if get_run(session, run_id) is None:
            raise not_found("run", run_id)
        given: dict[int, dict] = {}
        reasons: dict[int, Any] = {}
        for episode in list_episodes(session, run_id):
            given.update(effective_verdicts(session, episode.id))
            reasons.update(selection_reasons(session, episode.id))
        rows = []
        for episode_index, c in run_candidates(session, run_id):
            verdicts = given.get(c.id, {})
            verdict = majority(verdicts)
            rows.append(
                {
                    "run_id": run_id,
                    "episode": episode_index,
                    "candidate_id": c.id,
                    "index": c.index,
                    "source": c.source.value,
                    "length": c.length,
                    "true_basic_cost": c.true_basic_cost,
                    "true_target_cost": c.true_target_cost,
                    "learned_cost": c.learned_cost,
                    "accepts": sum(v.value == "accept" for v in verdicts.values()),
                    "rejects": sum(v.value == "reject" for v in verdicts.values()),
                    "verdict": None if verdict is None else verdict.value,
                    "selection": None if c.id not in reasons else reasons[c.id].value,
                    "traj_path": c.traj_path,
                    "clip_path": c.clip_path,
                }
            )
    return _respond(rows, CANDIDATE_FIELDS, fmt, f"run-{run_id}-candidates")


@router.get(
    "/runs/{run_id}/export/verdicts.{fmt}",
    response_class=StreamingResponse,
    summary="Every judgement of a run, changes included",
)
def verdicts(run_id: Id, fmt: Format, reader: Reader, admin: Admin):
    with reader.begin() as session:
        if get_run(session, run_id) is None:
            raise not_found("run", run_id)
        rows = [
            {
                "verdict_id": e.verdict.id,
                "run_id": run_id,
                "episode": e.episode_index,
                "candidate_id": e.verdict.candidate_id,
                "candidate_index": e.candidate_index,
                "labeler_id": e.verdict.labeler_id,
                "labeler": e.labeler_name,
                "verdict": e.verdict.verdict.value,
                "response_ms": e.verdict.response_ms,
                "created_at": e.verdict.created_at.isoformat(),
            }
            for e in run_verdicts(session, run_id)
        ]
    return _respond(rows, VERDICT_FIELDS, fmt, f"run-{run_id}-verdicts")


@router.get(
    "/candidates/{candidate_id}/trajectory.npz",
    response_class=FileResponse,
    responses={200: {"content": {"application/octet-stream": {}}}},
    summary="A candidate's trajectory arrays (obs, actions, qpos, qvel, true costs)",
)
def trajectory(candidate_id: Id, reader: Reader, admin: Admin, settings: SettingsDep):
    with reader.begin() as session:
        candidate, run = visible_candidate(session, candidate_id, admin)
    path = artifact(settings.data_dir, run, candidate.traj_path, "trajectory")
    return FileResponse(
        path, media_type="application/octet-stream", filename=f"candidate-{candidate_id}.npz"
    )
