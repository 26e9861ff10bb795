"""Tokens and who is asking: admin or labeler, from a Bearer header or the token cookie.

A token is ``secrets.token_urlsafe(32)`` (256 random bits); the store keeps only its SHA-256,
which is enough for a secret with that much entropy (no salt or slow hash needed).
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass

from sqlalchemy.orm import Session, sessionmaker

from trainer.store import (
    LabelerRecord,
    NameTakenError,
    count_admins,
    create_labeler,
    granted_run_ids,
    labeler_by_token_hash,
    list_labelers,
    set_token_hash,
)

COOKIE_NAME = "winnow_token"
ADMIN_NAME = "admin"


def new_token() -> str:
    """A fresh random token."""
    return secrets.token_urlsafe(32)


def token_hash(token: str) -> str:
    """What the store keeps of a token."""
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass(frozen=True)
class Principal:
    """Who is asking. ``run_ids`` are the runs granted to a labeler (admins see all)."""

    labeler_id: int
    name: str
    role: str
    run_ids: frozenset[int]

    @property
    def is_admin(self) -> bool:
        return self.role == "admin"

    def may_see(self, run_id: int) -> bool:
        return self.is_admin or run_id in self.run_ids


def authenticate(session: Session, token: str) -> Principal | None:
    """The principal a token belongs to, or None for an unknown or revoked token."""
    labeler = labeler_by_token_hash(session, token_hash(token))
    return None if labeler is None else principal_of(session, labeler)


def principal_of(session: Session, labeler: LabelerRecord) -> Principal:
    """The principal of a labeler as the store has them now (their granted runs)."""
    runs = (
        frozenset() if labeler.role == "admin" else frozenset(granted_run_ids(session, labeler.id))
    )
    return Principal(labeler.id, labeler.name, labeler.role, runs)


def ensure_admin(factory: sessionmaker[Session]) -> str | None:
    """Create the first admin on a fresh store; returns its token, or None if one exists.

    Several servers starting together on a fresh (PostgreSQL) store: one creates the admin,
    the others find the name taken and print no link (``winnow token --admin`` makes one).
    """
    try:
        with factory.begin() as session:
            if count_admins(session):
                return None
            return _new_admin_token(session)
    except NameTakenError:
        return None


def mint_admin_token(factory: sessionmaker[Session]) -> str:
    """A new token for the admin called ``admin`` (the old link stops working)."""
    with factory.begin() as session:
        return _new_admin_token(session)


def _new_admin_token(session: Session) -> str:
    """Give the admin called ``admin`` (made if missing) a new token; returns it."""
    token = new_token()
    admin = next((lab for lab in list_labelers(session) if lab.name == ADMIN_NAME), None)
    if admin is None:
        create_labeler(session, ADMIN_NAME, role="admin", token_hash=token_hash(token))
    else:
        set_token_hash(session, admin.id, token_hash(token))
    return token


def login_url(base_url: str, token: str) -> str:
    """The link that signs a browser in (it sets the cookie), as Jupyter prints one."""
    return f"{base_url}/?token={token}"
