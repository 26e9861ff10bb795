"""The worker's configuration: one frozen dataclass, defaults defined once, budget presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from trainer.emulator import EmulatorSettings
from trainer.irl import IRLSettings
from trainer.policy import PolicySettings


@dataclass(frozen=True)
class Budget:
    """How much work an episode gets."""

    first_episode_steps: int
    """Environment steps of episode 1 (imitating B_0 from the behaviour-cloning warm start)."""
    episode_steps: int
    """Environment steps of every later episode."""
    candidates: int
    """K: candidates sampled and judged per episode."""
    max_episodes: int
    """M: the last episode."""
    eval_episodes: int
    """Evaluation rollouts per episode, deterministic and stochastic each."""
    bc_epochs: int
    """Behaviour-cloning epochs before episode 1."""


BUDGETS: dict[str, Budget] = {
    "smoke": Budget(
        first_episode_steps=4096,
        episode_steps=2048,
        candidates=8,
        max_episodes=2,
        eval_episodes=4,
        bc_epochs=20,
    ),
    "default": Budget(
        first_episode_steps=100_000,
        episode_steps=40_960,
        candidates=50,
        max_episodes=10,
        eval_episodes=20,
        bc_epochs=300,
    ),
    "paper": Budget(
        first_episode_steps=400_000,
        episode_steps=100_000,
        candidates=100,
        max_episodes=10,
        eval_episodes=50,
        bc_epochs=300,
    ),
}


@dataclass(frozen=True)
class TransferConfig:
    """Everything one transfer run depends on; written next to its results."""

    task: str
    """Registered task name (see `winnow tasks`)."""
    seed: int = 0
    """Seeds everything, once, at the entry point."""
    budget: str = "default"
    """Budget preset: smoke, default or paper."""
    beta: float = 0.0
    """Fraction of the rejected candidates put back into the selected set at random (0 by
    default: once the policy stops visiting them, put-back trajectories are the states D
    finds most 'selected', and it pulls the policy back to them)."""
    epsilon: float = 0.1
    """Stop once the rejection rate of an episode falls below this."""
    candidates: int | None = None
    """K, candidates (and queries) per episode, instead of the budget's."""
    episode_steps: int | None = None
    """Environment steps of every episode after the first, instead of the budget's."""
    render: bool = True
    """Render a clip of every candidate (the emulator does not need them)."""
    policy: PolicySettings = field(default_factory=PolicySettings)
    irl: IRLSettings = field(default_factory=IRLSettings)
    emulator: EmulatorSettings | None = None
    """Scripted expert settings, or None when people give the verdicts."""

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise ValueError(f"unknown budget {self.budget!r}; choose one of {', '.join(BUDGETS)}")
        if self.candidates is not None and self.candidates < 2:
            raise ValueError("candidates must be at least 2")
        if self.episode_steps is not None and self.episode_steps < 1:
            raise ValueError("episode steps must be at least 1")
        if not 0.0 <= self.beta <= 1.0:
            raise ValueError("beta must be in [0, 1]")
        k, noiseless = self.budget_settings.candidates, self.policy.noiseless_candidates
        if noiseless >= k:
            raise ValueError(
                f"policy.noiseless_candidates ({noiseless}) must be fewer than the {k} "
                "candidates per episode"
            )

    @property
    def budget_settings(self) -> Budget:
        budget = BUDGETS[self.budget]
        if self.candidates is not None:
            budget = dataclasses.replace(budget, candidates=self.candidates)
        if self.episode_steps is not None:
            budget = dataclasses.replace(budget, episode_steps=self.episode_steps)
        return budget

    @classmethod
    def for_task(cls, task: str, **fields: Any) -> TransferConfig:
        """The config of a new run of ``task``, with the task's own learner settings
        (``Task.learner_overrides``) applied; raises ``KeyError`` for an unknown task."""
        from trainer.tasks import get_task

        overrides = list(get_task(task).learner_overrides)
        return cls(task=task, **fields).with_overrides(overrides)

    def with_overrides(self, items: list[str]) -> TransferConfig:
        """Apply ``section.field=value`` overrides (sections: policy, irl)."""
        config = self
        for item in items:
            key, sep, raw = item.partition("=")
            section, dot, name = key.partition(".")
            if not sep or not dot or section not in ("policy", "irl"):
                raise ValueError(f"--set {item!r}: expected policy.FIELD=VALUE or irl.FIELD=VALUE")
            current = getattr(config, section)
            fields = {f.name: f for f in dataclasses.fields(current)}
            if name not in fields:
                raise ValueError(f"--set {item!r}: {section} has no field {name!r}")
            old = getattr(current, name)
            # An optional field (``float | None``) takes its type from its annotation.
            annotation = str(fields[name].type)
            optional = annotation.endswith("| None")
            kind = annotation.removesuffix("| None").strip() if optional else type(old).__name__
            try:
                if optional and raw.lower() == "none":
                    value: Any = None
                elif isinstance(old, bool):
                    value = {"true": True, "false": False}[raw.lower()]
                elif isinstance(old, tuple):
                    value = tuple(int(v) for v in raw.split(","))
                else:
                    value = {"float": float, "int": int, "str": str}.get(kind, type(old))(raw)
            except (KeyError, ValueError):
                raise ValueError(f"--set {item!r}: {raw!r} is not a valid {kind}") from None
            updated = dataclasses.replace(current, **{name: value})
            config = dataclasses.replace(config, **{section: updated})
        return config

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TransferConfig:
        data = dict(data)
        data["policy"] = PolicySettings(**_tuples(data.get("policy", {})))
        data["irl"] = IRLSettings(**_tuples(data.get("irl", {})))
        if data.get("emulator") is not None:
            data["emulator"] = EmulatorSettings(**data["emulator"])
        return cls(**data)


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
