"""Verdicts: one or a batch, idempotent with a client key, changeable until selection.

Each labeler has one effective verdict per candidate, their latest; a change adds a row, so
every judgement is kept. A request that would leave more than half of an episode's batch
rejected is refused with 422 (Algorithm 1: at most ``K // 2`` rejections), as is one for an
episode that no longer awaits verdicts (409).
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Response, status
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.auth import Principal
from server.deps import CurrentPrincipal, SerialWriter, Writer, not_found
from server.routes.views import verdict_public
from server.schemas import VerdictBatchCreate, VerdictBatchPublic, VerdictCreate, VerdictPublic
from trainer.emulator import max_rejections
from trainer.store import (
    IdempotencyConflictError,
    IdempotencyRaceError,
    VerdictRecord,
    VerdictTarget,
    add_verdicts,
    lock_episodes,
    rejections_after,
    verdict_target,
    verdicts_by_keys,
)
from trainer.store import VerdictCreate as StoreVerdict
from trainer.types import CandidateSource, EpisodeState, Verdict

router = APIRouter(prefix="/api/verdicts", tags=["verdicts"])

LIMIT_RESPONSES = {
    404: {"description": "An unknown candidate, or one of a run not granted to you"},
    409: {"description": "The episode no longer awaits verdicts, or a key was reused"},
    422: {"description": "A bad field, or more than half of the batch would be rejected"},
}


def _stored_key(who: Principal, key: str | None) -> str | None:
    return None if key is None else f"{who.labeler_id}:{key}"


def _unprocessable(loc: list[str | int], msg: str) -> HTTPException:
    return HTTPException(
        status.HTTP_422_UNPROCESSABLE_CONTENT,
        detail=[{"loc": loc, "msg": msg, "type": "value_error"}],
    )


def store_verdicts(
    writer: SerialWriter, who: Principal, items: list[VerdictCreate], *, loc: list
) -> tuple[list[VerdictRecord], bool]:
    """Check and store judgements in one transaction; returns them and whether any is new.

    Where writers run concurrently (PostgreSQL), two requests with the same idempotency key
    for candidates of different episodes can both find it unused; the second then fails on
    the key's UNIQUE constraint, and is tried again, when it finds the first one's row.
    """
    for attempt in range(1, 4):
        try:
            return _store_verdicts(writer, who, items, loc=loc)
        except (IdempotencyRaceError, IntegrityError):
            if attempt == 3 or not any(i.idempotency_key for i in items):
                raise
    raise AssertionError("unreachable")


def _store_verdicts(
    writer: SerialWriter, who: Principal, items: list[VerdictCreate], *, loc: list
) -> tuple[list[VerdictRecord], bool]:
    with writer.begin() as session:
        # Lock the episodes first, then look the keys up: a concurrent twin of this request
        # (same key) has then either committed, and is replayed, or not started.
        found = {i.candidate_id: verdict_target(session, i.candidate_id) for i in items}
        lock_episodes(session, {t.episode_id for t in found.values() if t is not None})
        stored = verdicts_by_keys(
            session, {k for i in items if (k := _stored_key(who, i.idempotency_key))}
        )
        fresh: list[tuple[int, VerdictCreate, int]] = []  # (position, item, episode id)
        for position, item in enumerate(items):
            replay = stored.get(_stored_key(who, item.idempotency_key) or "")
            if replay is not None:
                if (replay.candidate_id, replay.verdict) != (item.candidate_id, item.verdict):
                    raise HTTPException(
                        status.HTTP_409_CONFLICT,
                        detail=f"idempotency key {item.idempotency_key!r} is stored for "
                        "another verdict",
                    )
                continue
            target = _open_target(item.candidate_id, found[item.candidate_id], who)
            fresh.append((position, item, target.episode_id))
        for episode_id in sorted({e for _, _, e in fresh}):
            _check_rejections(session, episode_id, who, fresh, loc=loc)
        try:
            added = add_verdicts(
                session,
                [
                    StoreVerdict(
                        candidate_id=item.candidate_id,
                        labeler_id=who.labeler_id,
                        verdict=item.verdict,
                        response_ms=item.response_ms,
                        idempotency_key=_stored_key(who, item.idempotency_key),
                    )
                    for _, item, _ in fresh
                ],
                keys_looked_up=True,
            )
        except IdempotencyConflictError as exc:  # a key used twice within this batch
            raise HTTPException(status.HTTP_409_CONFLICT, detail=str(exc)) from None
    records = [stored.get(_stored_key(who, i.idempotency_key) or "") for i in items]
    for (position, _, _), record in zip(fresh, added, strict=True):
        records[position] = record
    return records, bool(fresh)


def _open_target(candidate_id: int, target: VerdictTarget | None, who: Principal) -> VerdictTarget:
    """The candidate, if its episode takes verdicts now; else 404 or 409."""
    if target is None or not who.may_see(target.run_id):
        raise not_found("candidate", candidate_id)
    if target.source is not CandidateSource.GENERATED:
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            detail=f"candidate {candidate_id} is a demonstration: it takes no verdicts",
        )
    if target.episode_state is not EpisodeState.AWAITING_VERDICTS or target.closed:
        state = "closed" if target.closed else target.episode_state
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            detail=f"episode {target.episode_id} of candidate {candidate_id} is {state}: "
            "verdicts can no longer change",
        )
    return target


def _check_rejections(
    session: Session,
    episode_id: int,
    who: Principal,
    fresh: list[tuple[int, VerdictCreate, int]],
    *,
    loc: list,
) -> None:
    mine = [(p, i) for p, i, e in fresh if e == episode_id]
    if all(i.verdict is Verdict.ACCEPT for _, i in mine):
        # An acceptance never adds a rejection: it leaves a candidate's reject votes as they
        # are and adds to (or keeps) its voters, so the majority can only move to accept.
        return
    changes = {(i.candidate_id, who.labeler_id): Verdict(i.verdict) for _, i in mine}
    candidates, rejected = rejections_after(session, episode_id, changes)
    if rejected > max_rejections(candidates):
        rejects = [p for p, i in mine if i.verdict is Verdict.REJECT]
        # In a batch, point at the last rejection of this episode; else at the one field.
        at = [*loc, rejects[-1], "verdict"] if len(loc) > 1 and rejects else ["body", "verdict"]
        raise _unprocessable(
            at,
            f"this would reject {rejected} of the {candidates} candidates of "
            f"episode {episode_id}; at most {max_rejections(candidates)} (half the batch) may be "
            "rejected",
        )


@router.post(
    "",
    response_model=VerdictPublic,
    status_code=status.HTTP_201_CREATED,
    responses={200: {"description": "A replay of a stored key"}, **LIMIT_RESPONSES},
    summary="Give (or change) one verdict",
)
async def give(body: VerdictCreate, writer: Writer, who: CurrentPrincipal, response: Response):
    """Your verdict on one candidate. Sending the same ``idempotency_key`` again returns the
    stored verdict (200) instead of adding one; a new verdict replaces your earlier one."""
    records, new = await writer.run(store_verdicts, writer, who, [body], loc=["body"])
    if not new:
        response.status_code = status.HTTP_200_OK
    return verdict_public(records[0])


@router.post(
    "/batch",
    response_model=VerdictBatchPublic,
    responses=LIMIT_RESPONSES,
    summary="Give a batch of verdicts, all or none",
)
async def give_batch(body: VerdictBatchCreate, writer: Writer, who: CurrentPrincipal):
    """Stored in one transaction: if one is refused, none is stored. Later items for the
    same candidate replace earlier ones."""
    records, _ = await writer.run(
        store_verdicts, writer, who, body.verdicts, loc=["body", "verdicts"]
    )
    return VerdictBatchPublic(verdicts=[verdict_public(r) for r in records])
