"""Labelers and tokens: an admin creates labelers, grants them runs, rotates and revokes tokens."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status
from sqlalchemy.orm import Session

from server.auth import login_url, new_token, token_hash
from server.deps import Admin, CurrentPrincipal, Id, Reader, Writer, forget_tokens, not_found
from server.schemas import LabelerCreate, LabelerPublic, LabelerToken, Me
from trainer.store import (
    LabelerRecord,
    NameTakenError,
    NotFoundError,
    create_labeler,
    get_labeler,
    get_run,
    grant_run,
    granted_run_ids,
    list_labelers,
    revoke_grant,
    revoke_labeler,
    set_token_hash,
)

router = APIRouter(prefix="/api", tags=["labelers"])


def _public(session: Session, labeler: LabelerRecord) -> LabelerPublic:
    return LabelerPublic(
        id=labeler.id,
        name=labeler.name,
        kind=labeler.kind,
        role=labeler.role,
        created_at=labeler.created_at,
        revoked_at=labeler.revoked_at,
        run_ids=sorted(granted_run_ids(session, labeler.id)),
    )


def _base_url(request: Request) -> str:
    return str(request.base_url).rstrip("/")


@router.get("/me", response_model=Me, summary="Who this token belongs to")
def me(who: CurrentPrincipal) -> Me:
    runs = None if who.is_admin else sorted(who.run_ids)
    return Me(id=who.labeler_id, name=who.name, role=who.role, run_ids=runs)


@router.get("/labelers", response_model=list[LabelerPublic], summary="List labelers")
def list_all(reader: Reader, admin: Admin) -> list[LabelerPublic]:
    with reader.begin() as session:
        return [_public(session, lab) for lab in list_labelers(session)]


@router.post(
    "/labelers",
    response_model=LabelerToken,
    status_code=status.HTTP_201_CREATED,
    responses={
        404: {"description": "A run in `run_ids` is unknown"},
        409: {"description": "The name is taken"},
    },
    summary="Create a labeler and its token",
)
def create(body: LabelerCreate, writer: Writer, admin: Admin, request: Request) -> LabelerToken:
    """The token is in this response only: hand the ``login_url`` to the person."""
    token = new_token()
    with writer.begin() as session:
        for run_id in body.run_ids:
            if get_run(session, run_id) is None:
                raise not_found("run", run_id)
        try:
            labeler = create_labeler(
                session, body.name, role=body.role, token_hash=token_hash(token)
            )
        except NameTakenError as exc:
            raise HTTPException(status.HTTP_409_CONFLICT, detail=str(exc)) from None
        for run_id in body.run_ids:
            grant_run(session, labeler.id, run_id)
        public = _public(session, labeler)
    forget_tokens(request)
    return LabelerToken(
        **public.model_dump(), token=token, login_url=login_url(_base_url(request), token)
    )


@router.get("/labelers/{labeler_id}", response_model=LabelerPublic, summary="Get a labeler")
def get(labeler_id: Id, reader: Reader, admin: Admin) -> LabelerPublic:
    with reader.begin() as session:
        labeler = get_labeler(session, labeler_id)
        if labeler is None:
            raise not_found("labeler", labeler_id)
        return _public(session, labeler)


@router.post(
    "/labelers/{labeler_id}/token",
    response_model=LabelerToken,
    summary="Issue a new token (the old one stops working)",
)
def rotate(labeler_id: Id, writer: Writer, admin: Admin, request: Request) -> LabelerToken:
    token = new_token()
    with writer.begin() as session:
        try:
            labeler = set_token_hash(session, labeler_id, token_hash(token))
        except NotFoundError:
            raise not_found("labeler", labeler_id) from None
        public = _public(session, labeler)
    forget_tokens(request)
    return LabelerToken(
        **public.model_dump(), token=token, login_url=login_url(_base_url(request), token)
    )


@router.delete(
    "/labelers/{labeler_id}/token",
    response_model=LabelerPublic,
    responses={409: {"description": "It is your own token"}},
    summary="Revoke a labeler's token (their verdicts stay)",
)
def revoke(labeler_id: Id, writer: Writer, admin: Admin, request: Request) -> LabelerPublic:
    if labeler_id == admin.labeler_id:
        raise HTTPException(status.HTTP_409_CONFLICT, detail="you cannot revoke your own token")
    with writer.begin() as session:
        try:
            labeler = revoke_labeler(session, labeler_id)
        except NotFoundError:
            raise not_found("labeler", labeler_id) from None
        public = _public(session, labeler)
    forget_tokens(request)
    return public


@router.put(
    "/labelers/{labeler_id}/runs/{run_id}",
    response_model=LabelerPublic,
    summary="Grant a run to a labeler",
)
def grant(
    labeler_id: Id, run_id: Id, writer: Writer, admin: Admin, request: Request
) -> LabelerPublic:
    with writer.begin() as session:
        try:
            grant_run(session, labeler_id, run_id)
        except NotFoundError as exc:
            raise HTTPException(status.HTTP_404_NOT_FOUND, detail=str(exc)) from None
        labeler = get_labeler(session, labeler_id)
        assert labeler is not None
        public = _public(session, labeler)
    forget_tokens(request)
    return public


@router.delete(
    "/labelers/{labeler_id}/runs/{run_id}",
    response_model=LabelerPublic,
    summary="Take a run away from a labeler",
)
def ungrant(
    labeler_id: Id, run_id: Id, writer: Writer, admin: Admin, request: Request
) -> LabelerPublic:
    with writer.begin() as session:
        labeler = get_labeler(session, labeler_id)
        if labeler is None:
            raise not_found("labeler", labeler_id)
        if not revoke_grant(session, labeler_id, run_id):
            raise HTTPException(
                status.HTTP_404_NOT_FOUND, detail=f"run {run_id} is not granted to {labeler_id}"
            )
        public = _public(session, labeler)
    forget_tokens(request)
    return public
