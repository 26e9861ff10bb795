"""FastAPI dependencies: the settings, the store's session factories, and who is asking."""

from __future__ import annotations

import asyncio
import contextlib
import functools
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any, TypeVar

import anyio.to_thread
from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session, sessionmaker

from server.auth import COOKIE_NAME, Principal, authenticate
from server.settings import Settings

T = TypeVar("T")

bearer = HTTPBearer(auto_error=False, description="A token from `winnow serve` or an admin.")
cookie = APIKeyCookie(
    name=COOKIE_NAME, auto_error=False, description="Set by opening the `/?token=...` link."
)


class SerialWriter:
    """Write transactions of this process, one at a time, in arrival order.

    SQLite has one writer at a time anyway; a waiting writer polls with sleeps of up to 100 ms
    (its busy handler), so under load the tail latency is set by those sleeps. Queueing on a
    lock in the process first keeps the wait to the transactions ahead. On other backends,
    which lock rows instead, ``lock`` is None and transactions run concurrently.
    """

    def __init__(self, factory: sessionmaker[Session], *, serialize: bool) -> None:
        self.factory = factory
        self.lock = threading.Lock() if serialize else None
        # Hot write paths run on one thread of their own: threads queueing on the lock while
        # the holder waits for the GIL made a convoy under load.
        self.executor = ThreadPoolExecutor(1, "winnow-writer") if serialize else None

    async def run(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)`` off the event loop, on the writer thread where there is one."""
        call = functools.partial(fn, *args, **kwargs)
        if self.executor is None:
            return await anyio.to_thread.run_sync(call)
        return await asyncio.get_running_loop().run_in_executor(self.executor, call)

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True)

    @contextlib.contextmanager
    def begin(self) -> Iterator[Session]:
        with self.lock or contextlib.nullcontext(), self.factory.begin() as session:
            yield session


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_writer(request: Request) -> SerialWriter:
    """Sessions that may write (on SQLite, ``BEGIN IMMEDIATE``)."""
    return request.app.state.writer


async def get_reader(request: Request) -> sessionmaker[Session]:
    """Sessions that only read (on SQLite, a deferred ``BEGIN`` that never queues)."""
    return request.app.state.reader


MAX_ID = 2**63 - 1  # the largest integer key the backends store
Id = Annotated[int, Path(ge=1, le=MAX_ID, description="An id from a listing.")]
"""A path id: out-of-range ones get 422 instead of overflowing the database driver."""

# The small dependencies are coroutines: FastAPI runs a plain function dependency on the
# thread pool, a round trip per dependency per request.
SettingsDep = Annotated[Settings, Depends(get_settings)]
Writer = Annotated[SerialWriter, Depends(get_writer)]
Reader = Annotated[sessionmaker[Session], Depends(get_reader)]


class TokenCache:
    """Principals of recently seen tokens, for ``ttl_s`` seconds, so that a labeler's stream
    of verdicts does not look the same token up in the store every time.

    This process forgets them all when it changes a token or a grant (``forget_tokens``); a
    change made elsewhere (another server process, ``winnow token``) applies within ``ttl_s``.
    """

    def __init__(self, ttl_s: float = 2.0, max_entries: int = 10_000) -> None:
        self.ttl_s, self.max_entries = ttl_s, max_entries
        self._entries: dict[str, tuple[Principal, float]] = {}

    def get(self, token: str) -> Principal | None:
        found = self._entries.get(token)
        if found is None or found[1] < time.monotonic():
            return None
        return found[0]

    def put(self, token: str, principal: Principal) -> None:
        if len(self._entries) >= self.max_entries:
            self._entries.clear()
        self._entries[token] = (principal, time.monotonic() + self.ttl_s)

    def clear(self) -> None:
        self._entries.clear()


def forget_tokens(request: Request) -> None:
    """After a change of tokens or grants: look every token up afresh."""
    request.app.state.token_cache.clear()


def lookup(reader: sessionmaker[Session], token: str | None) -> Principal | None:
    """The principal of a token, or None (no token, unknown or revoked)."""
    if not token:
        return None
    with reader.begin() as session:
        return authenticate(session, token)


async def get_principal(
    request: Request,
    header: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
    cookie_token: Annotated[str | None, Depends(cookie)],
) -> Principal:
    """Who is asking, from the Bearer header or else the cookie; 401 without a live token."""
    token = header.credentials if header is not None else cookie_token
    cache: TokenCache = request.app.state.token_cache
    principal = cache.get(token) if token else None
    if principal is not None:
        return principal
    # A few threads of their own: lookups queue there instead of crowding the shared pool.
    principal = await anyio.to_thread.run_sync(
        lookup, request.app.state.reader, token, limiter=request.app.state.auth_limiter
    )
    if principal is not None:
        cache.put(token, principal)
        return principal
    raise HTTPException(
        status.HTTP_401_UNAUTHORIZED,
        detail="a valid token is needed: Authorization: Bearer <token>, or open the token link",
        headers={"WWW-Authenticate": "Bearer"},
    )


async def get_admin(principal: Annotated[Principal, Depends(get_principal)]) -> Principal:
    """The principal, if an admin; 403 otherwise."""
    if not principal.is_admin:
        raise HTTPException(status.HTTP_403_FORBIDDEN, detail="this needs an admin token")
    return principal


CurrentPrincipal = Annotated[Principal, Depends(get_principal)]
Admin = Annotated[Principal, Depends(get_admin)]


def not_found(kind: str, item_id: int) -> HTTPException:
    """404 for an unknown id, or one the principal may not see (the same answer for both)."""
    return HTTPException(status.HTTP_404_NOT_FOUND, detail=f"no {kind} with id {item_id}")
