"""The server's settings: one pydantic settings object, from flags and ``WINNOW_*`` variables."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

MIB = 1 << 20


class Settings(BaseSettings):
    """Everything the server process depends on; defaults defined once, here."""

    model_config = SettingsConfigDict(env_prefix="WINNOW_", frozen=True)

    data_dir: Path = Path("winnow-data")
    """Folder of the SQLite store and the runs' artifacts."""
    database_url: str | None = None
    """SQLAlchemy URL of the store (default: SQLite file in the data folder)."""
    host: str = "127.0.0.1"
    """Address to listen on (loopback by default)."""
    port: int = Field(default=8000, ge=0, le=65535)
    """Port to listen on."""
    task: str = "reacher-two-targets"
    """Task of the run started when the store has no run of it."""
    budget: str = "default"
    """Budget preset of that run: smoke, default or paper."""
    render: bool = True
    """Render candidate clips in that run."""
    default_run: bool = True
    """Create a run of the task on start when the store has none of it."""
    worker: bool = True
    """Start and supervise the worker process (off when it runs elsewhere)."""
    worker_poll_s: float = Field(default=0.5, gt=0)
    """Seconds between the supervisor's and the worker's looks at the store."""
    replay: bool = True
    """Serve the viser 3D replay of candidates."""
    replay_host: str = "127.0.0.1"
    """Address of the 3D replay (loopback by default)."""
    replay_port: int = Field(default=8081, ge=0, le=65535)
    """Port of the 3D replay (viser moves to the next free one if it is taken)."""
    max_body_bytes: int = Field(default=MIB, gt=0)
    """Largest request body accepted; bigger ones get 413."""
    cors_origins: list[str] = []
    """Origins allowed by CORS (none: closed)."""
    secure_cookie: bool = False
    """Mark the token cookie Secure (set behind HTTPS)."""

    @property
    def store_url(self) -> str:
        from trainer.store import sqlite_url

        return self.database_url or sqlite_url(self.data_dir)

    @property
    def base_url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::") else self.host
        return f"http://{host}:{self.port}"
