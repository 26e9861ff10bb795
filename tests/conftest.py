"""Shared fixtures: a fresh store per test, torch on one thread.

The store is a SQLite file in a temporary folder, or, when ``WINNOW_TEST_DATABASE_URL`` is
set (e.g. ``postgresql+psycopg://winnow:winnow@127.0.0.1:5432/winnow_test``, see
``make postgres``), that database with every table dropped and made again for each test.
Tests marked ``sqlite_only`` are skipped on another database.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import pytest
import torch

torch.set_num_threads(1)

TEST_DATABASE_URL = os.environ.get("WINNOW_TEST_DATABASE_URL") or None


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "sqlite_only: checks SQLite itself; skipped when WINNOW_TEST_DATABASE_URL is set"
    )


def pytest_report_header(config: pytest.Config) -> str:
    if TEST_DATABASE_URL is None:
        return "store: a SQLite file per test"
    from sqlalchemy import make_url

    return f"store: {make_url(TEST_DATABASE_URL).render_as_string(hide_password=True)}"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if TEST_DATABASE_URL is None:
        return
    skip = pytest.mark.skip(reason="checks SQLite itself; WINNOW_TEST_DATABASE_URL is set")
    for item in items:
        if "sqlite_only" in item.keywords:
            item.add_marker(skip)


def reset_database(url: str) -> None:
    """Drop every table of the store in the database at ``url`` and make them again.

    Connections left behind by an earlier test (a leaked session, an app not shut down) would
    hold locks that the drop waits for, so they are ended first: the database is the tests' own.
    """
    from sqlalchemy import create_engine, text
    from sqlalchemy.pool import NullPool

    from trainer.store.models import Base

    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.begin() as conn:
            if conn.dialect.name == "postgresql":
                conn.execute(
                    text(
                        "SELECT pg_terminate_backend(pid) FROM pg_stat_activity"
                        " WHERE datname = current_database() AND pid <> pg_backend_pid()"
                        " AND usename = current_user"
                    )
                )
                conn.execute(text("SET LOCAL lock_timeout = '10s'"))
                # Test tables need no flush to disk at commit: half the time of the reset.
                conn.execute(text("SET LOCAL synchronous_commit = off"))
            Base.metadata.drop_all(conn)
            Base.metadata.create_all(conn)
    finally:
        engine.dispose()


@pytest.fixture
def data_dir(tmp_path):
    path = tmp_path / "data"
    path.mkdir()
    return path


@pytest.fixture
def store_url(data_dir) -> str | None:
    """The URL of this test's empty store: None for the SQLite file in ``data_dir``."""
    if TEST_DATABASE_URL is None:
        return None
    reset_database(TEST_DATABASE_URL)
    return TEST_DATABASE_URL


@pytest.fixture
def factory(data_dir, store_url):
    from trainer.run import open_store

    factory = open_store(data_dir, store_url)
    yield factory
    factory.kw["bind"].dispose()
