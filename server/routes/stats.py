"""Tasks (for the run form) and a run's labeling statistics: per-labeler counts, response
times and agreement between labelers (admins), with the task's reference target costs."""

from __future__ import annotations

import itertools
import statistics
from collections import defaultdict

from fastapi import APIRouter

from server.deps import Admin, CurrentPrincipal, Id, Reader, not_found
from server.schemas import (
    AgreementPublic,
    LabelerStatsPublic,
    ReferencesPublic,
    RunStatsPublic,
    TaskPublic,
)
from trainer.store import VerdictEntry, get_run, run_verdicts
from trainer.types import Verdict

router = APIRouter(prefix="/api", tags=["stats"])


def references_public(task_name: str) -> ReferencesPublic | None:
    """The basic expert's and the oracle's target costs from the shipped ``experts.json``."""
    from trainer.report import shipped_references
    from trainer.tasks import get_task

    try:
        refs = shipped_references(get_task(task_name))
    except KeyError:  # a run of a task that is no longer registered
        return None
    return (
        None
        if refs is None
        else ReferencesPublic(basic_expert=refs.basic_expert, oracle=refs.oracle)
    )


def labeler_stats(
    entries: list[VerdictEntry],
) -> tuple[list[LabelerStatsPublic], list[AgreementPublic], float | None]:
    """Counts, median response time and pairwise agreement from every judgement of a run.

    A labeler's verdict on a candidate is their latest (``entries`` are oldest first). Two
    labelers agree on a candidate both judged when their verdicts are equal; the overall
    figure pools every such (candidate, pair) unit.
    """
    latest: dict[int, dict[int, Verdict]] = defaultdict(dict)  # labeler -> candidate -> verdict
    times: dict[int, list[float]] = defaultdict(list)
    given: dict[int, int] = defaultdict(int)
    names: dict[int, str] = {}
    for entry in entries:
        v = entry.verdict
        names[v.labeler_id] = entry.labeler_name
        latest[v.labeler_id][v.candidate_id] = Verdict(v.verdict)
        given[v.labeler_id] += 1
        if v.response_ms is not None:
            times[v.labeler_id].append(v.response_ms)
    labelers = [
        LabelerStatsPublic(
            labeler_id=lab,
            name=names[lab],
            candidates=len(latest[lab]),
            accepted=sum(v is Verdict.ACCEPT for v in latest[lab].values()),
            rejected=sum(v is Verdict.REJECT for v in latest[lab].values()),
            judgements=given[lab],
            median_response_ms=statistics.median(times[lab]) if times[lab] else None,
        )
        for lab in sorted(latest)
    ]
    pairs = []
    for a, b in itertools.combinations(sorted(latest), 2):
        joint = latest[a].keys() & latest[b].keys()
        agreed = sum(latest[a][c] is latest[b][c] for c in joint)
        pairs.append(
            AgreementPublic(
                labeler_a=a,
                labeler_b=b,
                joint=len(joint),
                agreed=agreed,
                fraction=agreed / len(joint) if joint else None,
            )
        )
    joint_total = sum(p.joint for p in pairs)
    overall = sum(p.agreed for p in pairs) / joint_total if joint_total else None
    return labelers, pairs, overall


@router.get("/tasks", response_model=list[TaskPublic], summary="List the registered tasks")
def tasks(who: CurrentPrincipal) -> list[TaskPublic]:
    """What ``POST /api/runs`` takes as ``task``; reference target costs for admins only."""
    from trainer.experts import shipped_dir
    from trainer.tasks import all_tasks

    return [
        TaskPublic(
            name=task.name,
            description=task.description,
            demos=(shipped_dir(task) / "demos.npz").is_file(),
            references=references_public(task.name) if who.is_admin else None,
        )
        for task in all_tasks(transfer_only=True)
    ]


@router.get(
    "/runs/{run_id}/stats",
    response_model=RunStatsPublic,
    summary="Per-labeler counts, response times and agreement of a run (admins)",
)
def run_stats(run_id: Id, reader: Reader, admin: Admin) -> RunStatsPublic:
    with reader.begin() as session:
        run = get_run(session, run_id)
        if run is None:
            raise not_found("run", run_id)
        entries = run_verdicts(session, run_id)
    labelers, pairs, overall = labeler_stats(entries)
    return RunStatsPublic(
        run_id=run_id,
        task=run.task,
        labelers=labelers,
        agreement=pairs,
        overall_agreement=overall,
        references=references_public(run.task),
    )
