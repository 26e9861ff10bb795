"""The one route without a token: is the server up and its store reachable."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from server.deps import Reader
from server.schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=Health, summary="Liveness and store check (no token)")
def health(reader: Reader) -> Health:
    with reader.begin() as session:
        session.execute(text("select 1"))
    return Health()
