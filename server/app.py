"""The web side: ``create_app(settings)``; the lifespan owns the engine and the worker supervisor.

Run it with ``winnow serve``, or ``uvicorn --factory server.app:create_app`` (settings from
``WINNOW_*`` variables). Nothing is made at import time (STYLE.md 6).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import anyio
from fastapi import FastAPI, status
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.deps import SerialWriter, TokenCache
from server.errors import document_errors, validation_error
from server.pages import add_pages
from server.routes import (
    candidates,
    episodes,
    export,
    health,
    labelers,
    replay,
    runs,
    stats,
    verdicts,
)
from server.routes.replay import replay_loader
from server.settings import Settings
from server.supervisor import WorkerSupervisor
from trainer.store import list_runs, make_engine, session_factory

log = logging.getLogger(__name__)

DESCRIPTION = """\
Winnow's REST API: runs, episodes, candidates and verdicts of preference-based task transfer.

Every route but `/api/health` needs a token: `Authorization: Bearer <token>`, or the cookie
that the `/?token=...` link printed by `winnow serve` sets. Admins see every run; a labeler
sees the runs granted to them. At most half of an episode's batch may be rejected.
"""


class BodyLimit:
    """413 for request bodies over ``limit`` bytes, without reading them into memory first.

    A declared ``Content-Length`` over the limit is refused at once; a chunked body is counted
    as it arrives: past the limit the client gets 413 and the app sees a disconnect (whatever
    it answers then is dropped).
    """

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._refuse(send)
            return
        seen, started, refused = 0, False, False

        async def counting_receive() -> Message:
            nonlocal seen, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit and not started:
                    refused = True
                    await self._refuse(send)
                    return {"type": "http.disconnect"}
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if refused:
                return
            started = started or message["type"] == "http.response.start"
            await send(message)

        await self.app(scope, counting_receive, tracking_send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps({"detail": f"request body over {self.limit} bytes"}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status.HTTP_413_CONTENT_TOO_LARGE,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def ensure_default_run(app: FastAPI, settings: Settings) -> None:
    """A run of the settings' task, unless the store has one (then it resumes)."""
    from server.routes.runs import new_run
    from trainer.config import TransferConfig

    with app.state.reader.begin() as session:
        if any(r.task == settings.task for r in list_runs(session)):
            return
    config = TransferConfig.for_task(settings.task, budget=settings.budget, render=settings.render)
    run = new_run(app.state.writer, config, data_dir=settings.data_dir)
    log.info("created run %d of %s (budget %s)", run.id, settings.task, settings.budget)


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    settings: Settings = app.state.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    engine = make_engine(settings.store_url, pool_size=20, max_overflow=20)
    app.state.writer = SerialWriter(
        session_factory(engine), serialize=engine.dialect.name == "sqlite"
    )
    app.state.reader = session_factory(engine, read_only=True)
    app.state.auth_limiter = anyio.CapacityLimiter(4)
    app.state.token_cache = TokenCache()
    if settings.default_run:
        await asyncio.to_thread(ensure_default_run, app, settings)
    supervisor = WorkerSupervisor(
        app.state.reader,
        data_dir=settings.data_dir,
        database_url=settings.database_url,
        poll_s=settings.worker_poll_s,
    )
    task = asyncio.create_task(supervisor.serve()) if settings.worker else None
    app.state.supervisor = supervisor
    app.state.replay = None
    if settings.replay:
        from server.replay import ReplayServer

        viewer = ReplayServer(
            host=settings.replay_host,
            port=settings.replay_port,
            load_candidate=replay_loader(app.state.reader, settings.data_dir),
        )
        await asyncio.to_thread(viewer.__enter__)
        app.state.replay = viewer
    try:
        yield
    finally:
        if app.state.replay is not None:
            await asyncio.to_thread(app.state.replay.close)
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await asyncio.to_thread(supervisor.terminate)
        app.state.writer.close()
        engine.dispose()


def create_app(settings: Settings | None = None) -> FastAPI:
    """The ASGI app; with no settings, they come from ``WINNOW_*`` environment variables."""
    settings = settings or Settings()
    app = FastAPI(
        title="Winnow",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.settings = settings
    for router in (health, runs, episodes, candidates, verdicts, labelers, export, replay, stats):
        app.include_router(router.router)
    document_errors(app)
    app.add_exception_handler(RequestValidationError, validation_error)
    add_pages(app)
    if settings.cors_origins:  # closed unless origins are named
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    return app
