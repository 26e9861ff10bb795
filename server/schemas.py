"""Request and response models of the REST API (``...Create`` in, ``...Public`` out)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from trainer.types import CandidateSource, EpisodeState, LabelerKind, RunState, SelectionReason
from trainer.types import Verdict as VerdictValue

MAX_BATCH = 1000
MAX_ID = 2**63 - 1
KEY_PATTERN = r"^[A-Za-z0-9._:\-]{1,100}$"


class Strict(BaseModel):
    """A request body: unknown fields, NaN and Inf are refused (422)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Health(BaseModel):
    status: Literal["ok"] = "ok"


class EmulatorCreate(Strict):
    """The scripted expert gives the verdicts of this run instead of people."""

    temperature: float = Field(gt=0, examples=[1.0])
    mistake_rate: float = Field(default=0.0, ge=0, le=1)
    skip_rate: float = Field(default=0.0, ge=0, le=1)
    myopic_discount: float = Field(default=1.0, gt=0, le=1)


class RunCreate(Strict):
    """A new transfer run; the worker starts on it when no earlier run is active."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"task": "reacher-two-targets", "budget": "default", "labelers_per_candidate": 1},
                {"task": "mountaincar-two-peaks", "budget": "smoke", "render": False, "seed": 3},
            ]
        },
    )

    task: str = Field(description="A registered task (`winnow tasks`).")
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    budget: Literal["smoke", "default", "paper"] = "default"
    beta: float = Field(default=0.2, ge=0, le=1, description="Put-back fraction of rejections.")
    epsilon: float = Field(default=0.1, ge=0, le=1, description="Stop below this rejection rate.")
    render: bool = Field(default=True, description="Render a clip of every candidate.")
    labelers_per_candidate: int = Field(
        default=1, ge=1, le=100, description="Effective verdicts each candidate needs."
    )
    emulator: EmulatorCreate | None = Field(
        default=None, description="Scripted verdicts instead of people (for trials)."
    )


class EpisodeBrief(BaseModel):
    index: int
    state: EpisodeState


class RunPublic(BaseModel):
    id: int
    task: str
    seed: int
    state: RunState
    budget: str
    labelers_per_candidate: int
    config: dict[str, Any]
    created_at: datetime
    updated_at: datetime
    current_episode: EpisodeBrief | None = Field(description="The highest-index episode.")


class LabelingPublic(BaseModel):
    """Where the labeling of an episode's batch stands."""

    candidates: int
    judged: int = Field(description="Candidates with all the verdicts they need.")
    accepted: int
    rejected: int
    max_rejections: int = Field(description="At most half of a batch may be rejected.")
    labelers_per_candidate: int
    closed: bool
    complete: bool


class EpisodePublic(BaseModel):
    id: int
    run_id: int
    index: int
    state: EpisodeState
    started_at: datetime
    finished_at: datetime | None
    labeling: LabelingPublic
    stats: dict[str, Any] | None = Field(
        description="The worker's statistics (true costs included): admins only."
    )


class VerdictCounts(BaseModel):
    accept: int = 0
    reject: int = 0


class CandidatePublic(BaseModel):
    id: int
    episode_id: int
    run_id: int
    index: int
    source: CandidateSource
    length: int
    clip_url: str | None
    poster_url: str | None
    steps_url: str
    my_verdict: VerdictValue | None = Field(description="Your effective verdict, if any.")
    verdicts: VerdictCounts = Field(description="Effective verdicts of all labelers.")
    judged: bool
    selection: SelectionReason | None = Field(description="Why it is in the selected set.")
    # Admins only: true costs are ground truth for evaluation, never shown to labelers.
    true_basic_cost: float | None = None
    true_target_cost: float | None = None
    learned_cost: float | None = None
    trajectory_url: str | None = None


class StepsPublic(BaseModel):
    """Per-step arrays of a candidate (no true costs), row ``t`` is step ``t``."""

    candidate_id: int
    length: int
    dt: float
    obs: list[list[float]]
    actions: list[list[float]]
    qpos: list[list[float]]
    qvel: list[list[float]]
    learned_costs: list[float] | None


class VerdictCreate(Strict):
    """One judgement on one candidate, by whoever holds the token."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "candidate_id": 12,
                    "verdict": "accept",
                    "response_ms": 2350,
                    "idempotency_key": "page-7f3a-12-1",
                }
            ]
        },
    )

    candidate_id: int = Field(ge=1, le=MAX_ID)
    verdict: VerdictValue
    response_ms: float | None = Field(
        default=None, ge=0, le=86_400_000, description="How long the judgement took."
    )
    idempotency_key: str | None = Field(
        default=None,
        pattern=KEY_PATTERN,
        description="Your key for this judgement: sending it again returns the stored one.",
    )


class VerdictBatchCreate(Strict):
    """Several judgements, stored all together or not at all."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "verdicts": [
                        {"candidate_id": 12, "verdict": "accept", "idempotency_key": "b1-12"},
                        {"candidate_id": 13, "verdict": "reject", "idempotency_key": "b1-13"},
                    ]
                }
            ]
        },
    )

    verdicts: list[VerdictCreate] = Field(min_length=1, max_length=MAX_BATCH)


class VerdictPublic(BaseModel):
    id: int
    candidate_id: int
    labeler_id: int
    verdict: VerdictValue
    response_ms: float | None
    idempotency_key: str | None
    created_at: datetime


class VerdictBatchPublic(BaseModel):
    verdicts: list[VerdictPublic]


class LabelerCreate(Strict):
    """A person who labels; the response holds their token, shown this once."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"name": "ada", "role": "labeler", "run_ids": [1]}]},
    )

    name: str = Field(min_length=1, max_length=200, pattern=r"^[^\x00-\x1f]+$")
    role: Literal["admin", "labeler"] = "labeler"
    run_ids: list[Annotated[int, Field(ge=1, le=MAX_ID)]] = Field(
        default_factory=list, max_length=1000, description="Runs this labeler may judge."
    )


class LabelerPublic(BaseModel):
    id: int
    name: str
    kind: LabelerKind
    role: str
    created_at: datetime
    revoked_at: datetime | None
    run_ids: list[int]


class LabelerToken(LabelerPublic):
    token: str = Field(description="Shown once; the store keeps only its hash.")
    login_url: str


class Me(BaseModel):
    id: int
    name: str
    role: str
    run_ids: list[int] | None = Field(description="Granted runs (None for admins: all).")


class ReferencesPublic(BaseModel):
    """True target costs of the fixed policies a transfer is scored against (admins only)."""

    basic_expert: float = Field(description="C_tar of the basic expert that made the demos.")
    oracle: float = Field(description="C_tar of PPO trained directly on the target cost.")


class TaskPublic(BaseModel):
    """A registered task, as the page's run form offers it."""

    name: str
    description: str
    demos: bool = Field(description="Demonstrations are shipped (a run needs them).")
    references: ReferencesPublic | None = Field(
        description="From the task's shipped experts.json; admins only."
    )


class LabelerStatsPublic(BaseModel):
    """One labeler's judgements in a run."""

    labeler_id: int
    name: str
    candidates: int = Field(description="Candidates with this labeler's verdict.")
    accepted: int
    rejected: int
    judgements: int = Field(description="Verdicts given, changes included.")
    median_response_ms: float | None = Field(description="Over judgements with a time.")


class AgreementPublic(BaseModel):
    """How often two labelers gave the same (latest) verdict on the candidates both judged."""

    labeler_a: int
    labeler_b: int
    joint: int = Field(description="Candidates both labelers judged.")
    agreed: int
    fraction: float | None = Field(description="agreed / joint; None when nothing is joint.")


class RunStatsPublic(BaseModel):
    """Per-labeler counts, response times and agreement of a run, for admins."""

    run_id: int
    task: str
    labelers: list[LabelerStatsPublic]
    agreement: list[AgreementPublic] = Field(description="One entry per pair of labelers.")
    overall_agreement: float | None = Field(
        description="Agreeing pairs over all jointly judged (candidate, pair of labelers)."
    )
    references: ReferencesPublic | None = Field(
        description="Basic expert and oracle target costs of the task, if shipped."
    )
