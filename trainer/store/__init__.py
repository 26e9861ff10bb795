"""The store: SQLAlchemy models, engine setup and repository functions.

The store is the only channel between the worker and the server (DESIGN.md 2). Callers use
:func:`make_engine` and :func:`session_factory`, then the repository functions inside
``with factory.begin() as session:``; they get frozen records back, never ORM rows.
"""

from trainer.store.engine import make_engine, session_factory, sqlite_url
from trainer.store.models import Base
from trainer.store.records import (
    CandidateCreate,
    CandidateRecord,
    EpisodeRecord,
    LabelerRecord,
    RunRecord,
    VerdictCreate,
    VerdictRecord,
)
from trainer.store.repository import (
    IdempotencyConflictError,
    NotFoundError,
    add_candidates,
    add_verdicts,
    count_verdicts,
    create_episode,
    create_run,
    delete_episode_candidates,
    effective_verdicts,
    get_candidate,
    get_episode,
    get_episode_by_id,
    get_labeler,
    get_or_create_labeler,
    get_run,
    last_selected_episode,
    list_candidates,
    list_episodes,
    list_runs,
    record_selection,
    selected_candidates,
    set_candidate_clip,
    set_episode_state,
    set_run_state,
)

__all__ = [
    "Base",
    "CandidateCreate",
    "CandidateRecord",
    "EpisodeRecord",
    "IdempotencyConflictError",
    "LabelerRecord",
    "NotFoundError",
    "RunRecord",
    "VerdictCreate",
    "VerdictRecord",
    "add_candidates",
    "add_verdicts",
    "count_verdicts",
    "create_episode",
    "create_run",
    "delete_episode_candidates",
    "effective_verdicts",
    "get_candidate",
    "get_episode",
    "get_episode_by_id",
    "get_labeler",
    "get_or_create_labeler",
    "get_run",
    "last_selected_episode",
    "list_candidates",
    "list_episodes",
    "list_runs",
    "make_engine",
    "record_selection",
    "selected_candidates",
    "session_factory",
    "set_candidate_clip",
    "set_episode_state",
    "set_run_state",
    "sqlite_url",
]
