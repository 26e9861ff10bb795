"""Engine and session setup for the store: SQLite (WAL) by default, any SQLAlchemy URL.

SQLite (one machine, the default), set on every connection:

- ``journal_mode=WAL``: readers never block the writer and the writer never blocks readers.
- ``busy_timeout=10000``: a writer waits up to 10 s for another connection's write lock
  instead of failing with "database is locked".
- ``BEGIN IMMEDIATE`` for writers (:func:`session_factory`): the write lock is taken at the
  start, so two read-then-write transactions queue instead of deadlocking on the lock upgrade;
  readers (``read_only=True``) use a deferred ``BEGIN`` and never wait for a writer.
- ``synchronous=NORMAL``: a committed transaction survives a crash of the application
  (``kill -9`` included); on power loss or an OS crash the last few committed transactions may
  roll back; the database is never corrupted (``FULL`` would sync at every commit instead).
- ``foreign_keys=ON``.

PostgreSQL (``postgresql+psycopg://user:password@host:5432/db``) is the choice for several
server processes or a worker on another machine: writers run concurrently at PostgreSQL's
default READ COMMITTED and lock the rows they must (``FOR UPDATE``, see ``lock_episodes``)
instead of the whole file; a "look, then add" write that loses a race to another transaction
is handled where it happens (see ``add_in_savepoint`` and ``IdempotencyRaceError``). The
tables are made under an advisory lock, so processes may start together; pooled connections
are pinged before use, so a restarted database costs no failed request; JSON columns store NaN
and infinities as null (PostgreSQL's ``json`` refuses them; SQLite keeps them).

Nothing here runs at import time: the caller makes the engine (in the server's lifespan, or at
the worker's entry point) and disposes of it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, func, make_url, select
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.pool import ConnectionPoolEntry

from trainer.store.models import Base

logger = logging.getLogger(__name__)

DB_FILENAME = "winnow.db"
BUSY_TIMEOUT_MS = 10_000

# Execution option read by the "begin" hook: how an SQLite transaction starts.
SQLITE_BEGIN_OPTION = "winnow_sqlite_begin"
# PostgreSQL advisory lock held while the tables are made ("winnow" in ASCII).
SCHEMA_LOCK_KEY = 0x77696E6E6F77


def sqlite_url(data_dir: Path) -> str:
    """The URL of the SQLite store file inside ``data_dir``."""
    return f"sqlite:///{Path(data_dir) / DB_FILENAME}"


def make_engine(url: str, **kwargs: Any) -> Engine:
    """Make an engine for ``url`` and create the tables that are missing.

    For SQLite, every connection gets WAL journaling, foreign keys, a busy timeout and
    ``synchronous=NORMAL``, and transactions start with ``BEGIN IMMEDIATE``; for PostgreSQL,
    see the module docstring.

    Args:
        url: Any SQLAlchemy URL, e.g. from :func:`sqlite_url` or ``postgresql+psycopg://...``.
        **kwargs: Passed on to :func:`sqlalchemy.create_engine`.

    Returns:
        The engine; the caller disposes of it.
    """
    parsed = make_url(url)
    backend = parsed.get_backend_name()
    is_sqlite = backend == "sqlite"
    database = parsed.database or ""
    is_sqlite_file = (
        is_sqlite and bool(database) and database != ":memory:" and not database.startswith("file:")
    )
    if is_sqlite_file:
        # SQLite creates the file but not its folder.
        Path(database).parent.mkdir(parents=True, exist_ok=True)
    if backend == "postgresql":
        kwargs.setdefault("pool_pre_ping", True)
        kwargs.setdefault("json_serializer", finite_json_dumps)
    engine = create_engine(url, **kwargs)
    if is_sqlite:
        _configure_sqlite(engine)
        # The first connection switches the file to WAL and create_all makes the tables;
        # processes opening a fresh file together still failed now and then with "database is
        # locked" at some step SQLite does not wait at (once in a CI run, after the WAL retry),
        # so they take turns.
        lock = _setup_lock(Path(database)) if is_sqlite_file else contextlib.nullcontext()
        with lock:
            Base.metadata.create_all(engine)
    elif backend == "postgresql":
        # Server processes started together would race to make the tables, and all but one
        # fail ("duplicate key ... pg_type"); PostgreSQL's DDL is transactional, so making
        # them under a lock held to commit lets the others find them made.
        with engine.begin() as conn:
            conn.execute(select(func.pg_advisory_xact_lock(SCHEMA_LOCK_KEY)))
            Base.metadata.create_all(conn)
    else:
        Base.metadata.create_all(engine)
    logger.info("store engine ready: %s", engine.url.render_as_string(hide_password=True))
    return engine


@contextlib.contextmanager
def _setup_lock(database: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``<database>.setup-lock`` (a file next to the database).

    ``flock`` locks conflict between open files, so threads of one process take turns too; the
    lock goes with the file descriptor, so a killed process never leaves it held. Where the
    lock file cannot be made (a read-only folder), there is no turn to take: nothing can
    create the database there either.
    """
    with contextlib.ExitStack() as stack:
        try:
            handle = stack.enter_context(
                open(database.with_name(database.name + ".setup-lock"), "a")
            )
        except OSError:
            handle = None
        if handle is not None:
            fcntl.flock(handle, fcntl.LOCK_EX)  # released when the file closes
        yield


def finite_json_dumps(value: Any) -> str:
    """JSON text of ``value`` with every NaN or infinite float written as null (a worker's
    stats may hold a NaN loss; PostgreSQL would refuse the whole row)."""
    return json.dumps(_finite(value), allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(item) for item in value]
    return value


def session_factory(engine: Engine, *, read_only: bool = False) -> sessionmaker[Session]:
    """A session factory whose objects stay readable after commit.

    Use it as ``with factory.begin() as session:`` so that each unit of work is one
    transaction.

    Args:
        engine: From :func:`make_engine`.
        read_only: On SQLite, start transactions with a plain (deferred) ``BEGIN`` instead of
            ``BEGIN IMMEDIATE``, so that readers do not queue behind writers. A session made
            this way must not write: a write that needs to upgrade a stale read snapshot fails
            with "database is locked" instead of waiting.
    """
    bind = engine.execution_options(**{SQLITE_BEGIN_OPTION: "DEFERRED"}) if read_only else engine
    return sessionmaker(bind=bind, expire_on_commit=False)


def _switch_to_wal(cursor: Any) -> None:
    """Put the database file in WAL mode, waiting while another connection does the same.

    The switch needs the file's exclusive lock. Connections opening a fresh file together
    failed at once with "database is locked", busy timeout or not (it is set before this;
    presumably SQLite skips the busy handler where waiting could deadlock): in 24 and 32 of
    200 trials of four threads before this retry, none of 300 after.
    WAL mode is kept in the file, so only the first opening of a new file waits here; it
    retries for up to ``BUSY_TIMEOUT_MS``.
    """
    deadline = time.monotonic() + BUSY_TIMEOUT_MS / 1000
    while True:
        try:
            cursor.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as error:
            if "locked" not in str(error) or time.monotonic() > deadline:
                raise
            time.sleep(0.01)


def _configure_sqlite(engine: Engine) -> None:
    """Install the connection and transaction hooks for a pysqlite engine.

    This is SQLAlchemy's documented recipe for taking transaction control away from the
    ``sqlite3`` module ("Using SQLAlchemy to emit BEGIN in lieu of SQLite's transaction
    control"), with ``BEGIN IMMEDIATE`` instead of ``BEGIN``.
    """

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, connection_record: ConnectionPoolEntry) -> None:
        # Stop sqlite3 from emitting BEGIN itself (and from committing before DDL); the
        # "begin" hook below emits it instead.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            # Wait up to this long for another connection's write lock instead of failing.
            cursor.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
            # WAL: readers never block the writer and the writer never blocks readers.
            _switch_to_wal(cursor)
            cursor.execute("PRAGMA foreign_keys=ON")
            # In WAL mode, NORMAL syncs at checkpoints, not at every commit: a committed
            # transaction survives an application crash, but the last few transactions may
            # roll back on power loss or an OS crash. The database is never corrupted.
            cursor.execute("PRAGMA synchronous=NORMAL")
        finally:
            cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        # BEGIN IMMEDIATE takes the write lock at the start, waiting (busy_timeout) while
        # another writer holds it. A deferred BEGIN takes it at the first write instead, and
        # two transactions that both read and then write can then deadlock on the lock
        # upgrade: SQLite fails one at once with "database is locked", busy_timeout or not.
        mode = conn.get_execution_options().get(SQLITE_BEGIN_OPTION, "IMMEDIATE")
        if mode not in ("IMMEDIATE", "DEFERRED", "EXCLUSIVE"):
            raise ValueError(f"unknown SQLite BEGIN mode {mode!r}")
        conn.exec_driver_sql(f"BEGIN {mode}")
