"""The worker process: runs (or resumes) a transfer run, episode by episode, via the store.

State lives in the store. Each episode goes training -> rendering -> awaiting_verdicts ->
selected; a run resumes after its last *selected* episode from that episode's checkpoint.
A batch of candidates is added in one transaction with the move to awaiting_verdicts, so it
appears whole or not at all; an episode interrupted before ``selected`` is redone.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from sqlalchemy.orm import Session, sessionmaker
from stable_baselines3.common.callbacks import BaseCallback

from trainer.config import TransferConfig
from trainer.episode_sets import JUDGED_DEMOS_FILE, REJUDGED_FILE, EpisodeSets
from trainer.experts import load_demos, shipped_dir
from trainer.irl import CostNet, JudgedBatch
from trainer.labelers import Labeler
from trainer.policy import (
    candidate_log_std,
    candidate_noise_steps,
    exploration_matrices,
    set_episode_learning_rate,
    set_episode_std,
    verdict_step,
)
from trainer.store import (
    CandidateCreate,
    EpisodeRecord,
    RunRecord,
    add_candidates,
    create_episode,
    delete_episode_candidates,
    effective_verdicts,
    get_episode,
    get_run,
    last_selected_episode,
    list_candidates,
    majority,
    record_selection,
    set_episode_state,
    set_run_state,
)
from trainer.tasks import Task, get_task
from trainer.transfer import (
    EvalStats,
    Learner,
    Selection,
    TrainStats,
    cost_correlation,
    evaluate,
    judged_batch,
    load_cost,
    sample_candidates,
    select,
    train_policy,
    with_judged_beside,
)
from trainer.types import (
    CandidateSource,
    EpisodeState,
    RunState,
    SelectionReason,
    Trajectory,
    Verdict,
)

log = logging.getLogger(__name__)

EXPLORATION_FILE = "exploration.npy"
"""An episode's gSDE exploration matrices, one per candidate in candidate order (not saved
with ``policy.noiseless_candidates``, or for a batch that holds ``policy.judged_demos``
(every batch, with ``policy.rejudged_demos``) or ``policy.rejudged_selected``, whose rows
would not line up with the candidates)."""

Progress = Callable[[str, int, int], None]
"""``progress(phase, done, total)``: ``phase`` like ``"episode 3: training"``."""


@dataclass(frozen=True)
class EpisodeStats:
    """Everything measured in one episode (stored as the episode's ``stats``)."""

    episode: int
    train: TrainStats
    evaluation: EvalStats
    candidates: int
    accepted: int
    rejected: int
    skipped: int
    put_back: int
    rejection_rate: float
    candidate_target_cost: float
    cost_correlation: float
    seconds_train: float
    seconds_sample: float
    seconds_render: float
    seconds_label: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class _StepProgress(BaseCallback):
    def __init__(self, progress: Progress, phase: str, total: int) -> None:
        super().__init__()
        self.progress, self.phase, self.total, self.start = progress, phase, total, 0

    def _on_training_start(self) -> None:
        self.start = self.num_timesteps

    def _on_step(self) -> bool:
        if self.n_calls % 16 == 0:
            self.progress(self.phase, self.num_timesteps - self.start, self.total)
        return True


def _seed_episode(seed: int, episode: int) -> np.random.Generator:
    # Same seed, same run, also across a resume: every episode draws from its own stream.
    torch.manual_seed(seed * 1009 + episode)
    return np.random.default_rng([seed, episode])


class TransferWorker:
    """Runs one transfer run against the store."""

    def __init__(
        self,
        factory: sessionmaker[Session],
        run_id: int,
        labeler: Labeler,
        *,
        data_dir: Path,
        progress: Progress | None = None,
    ) -> None:
        self.factory = factory
        self.run_id = run_id
        self.labeler = labeler
        self.data_dir = data_dir
        self.progress = progress or (lambda phase, done, total: None)
        with factory.begin() as session:
            run = get_run(session, run_id)
        if run is None:
            raise LookupError(f"no run {run_id}")
        self.run: RunRecord = run
        self.config = TransferConfig.from_dict(run.config)
        self.task: Task = get_task(self.config.task)
        self.artifacts = data_dir / run.artifacts_dir
        self.sets = EpisodeSets(
            factory,
            run_id,
            self.artifacts,
            self.config.irl,
            judged_demos=self.config.policy.judged_demos,
            rejudged_demos=self.config.policy.rejudged_demos,
            demo_weight=self.config.policy.judged_demo_weight,
        )

    def run_all(self) -> list[EpisodeStats]:
        """Run from the last selected episode to the stop rule; returns the new episodes' stats.

        Returns early, leaving the run's state alone, when the run is paused or stopped in the
        store between episodes.
        """
        budget = self.config.budget_settings
        with self.factory.begin() as session:
            set_run_state(session, self.run_id, RunState.RUNNING)
        last = self._ensure_demos()
        done: list[EpisodeStats] = []
        finished = last.index > 0 and last.stats["rejection_rate"] < self.config.epsilon
        index = last.index + 1
        pending = self._published_episode(index)
        if pending is not None:  # its batch is out: keep the verdicts given so far
            log.info("run %d: resuming episode %d at its verdicts", self.run_id, index)
            learner = self._load(pending.checkpoint_path, index)
            done.append(self._finish_episode(pending, learner))
            finished = done[-1].rejection_rate < self.config.epsilon
            index += 1
        elif last.index == 0:
            learner = Learner.fresh(
                self.task,
                [t for t, _ in self.sets.selected_of(last.index)],
                policy=self.config.policy,
                irl=self.config.irl,
                bc_epochs=budget.bc_epochs,
                seed=self.config.seed,
                rng=_seed_episode(self.config.seed, 0),
            )
        else:
            log.info("run %d: resuming after episode %d", self.run_id, last.index)
            learner = self._load(last.checkpoint_path, last.index)
        while not finished and index <= budget.max_episodes:
            if self._interrupted():
                return done
            stats = self.run_episode(index, learner)
            done.append(stats)
            finished = stats.rejection_rate < self.config.epsilon
            index += 1
        with self.factory.begin() as session:
            set_run_state(session, self.run_id, RunState.DONE)
        return done

    def run_episode(self, index: int, learner: Learner) -> EpisodeStats:
        """One episode of Algorithm 1, every step recorded in the store."""
        return self._finish_episode(self._publish_batch(index, learner), learner)

    def train_episode(
        self,
        index: int,
        learner: Learner,
        rng: np.random.Generator,
        *,
        steps: int,
        progress: BaseCallback | None = None,
    ) -> TrainStats:
        """Step 1 of episode ``index``: the move of the last episode's verdicts (with
        ``policy.verdict_step``), the episode's exploration noise, then N rounds of IRL and PPO
        against its training set (``B_{i-1}``, pooled as the config says)."""
        policy = self.config.policy
        moved = self._verdict_step(index, learner) if policy.verdict_step and index > 1 else 0.0
        set_episode_std(learner.model, policy, index)
        set_episode_learning_rate(learner.model, policy, index)
        stats = train_policy(
            learner,
            [t for t, _ in self.sets.training(index)],
            steps=steps,
            irl=self.config.irl,
            rng=rng,
            bc_epochs=0 if index == 1 else policy.bc_epochs_per_episode,
            bc_epochs_per_round=0 if index == 1 else policy.bc_epochs_per_round,
            value_warmup_rounds=policy.value_warmup_rounds,
            rejected=self.sets.rejected(index) if self.config.irl.rejected_negatives else None,
            basic_cost=self._basic_cost(index, learner),
            judged=self._judged(index),
            progress=progress,
        )
        return dataclasses.replace(stats, verdict_step=moved)

    def _judged(self, index: int) -> list[JudgedBatch] | None:
        """The pooled episodes' judged batches, for ``irl.ranking_weight``."""
        if not self.config.irl.ranking_weight:
            return None
        return [judged_batch(t, accepted) for t, accepted in self.sets.judged(index)]

    def _basic_cost(self, index: int, learner: Learner) -> CostNet | None:
        """Episode 1's cost net, frozen, from its checkpoint (``irl.basic_cost_weight``)."""
        if index == 1 or not self.config.irl.basic_cost_weight:
            return None
        act_dim = int(np.prod(learner.model.action_space.shape))
        return load_cost(self.artifacts / "checkpoints" / "1", act_dim, self.config.irl)

    def _verdict_step(self, index: int, learner: Learner) -> float:
        """``policy.verdict_step``: the move that episode ``index - 1``'s verdicts point, from
        its stored exploration matrices and its recorded selection (so a resumed worker
        moves exactly as an uninterrupted one, and by the verdicts ``B_{index-1}`` took)."""
        path = self.artifacts / "episodes" / str(index - 1) / EXPLORATION_FILE
        if not path.exists():
            raise LookupError(f"episode {index - 1} has no {EXPLORATION_FILE} for verdict_step")
        verdicts = self.sets.verdicts_of(index - 1)
        return verdict_step(
            learner.model,
            np.load(path),
            accepted=np.array([v is Verdict.ACCEPT for v in verdicts]),
            judged=np.array([v is not None for v in verdicts]),
            size=self.config.policy.verdict_step,
        )

    def _demos_to_judge(self, index: int) -> list[Trajectory] | None:
        """The demonstrations episode ``index``'s batch holds (None: none are judged there):
        ``B_0`` in episode 1 with ``policy.judged_demos``; with ``policy.rejudged_demos``,
        in each later one those the previous episode's verdicts accepted (maybe none)."""
        policy = self.config.policy
        if index == 1 and policy.judged_demos:
            return [t for t, _ in self.sets.selected_of(0)]
        if index > 1 and policy.rejudged_demos:
            return [t for t, _ in self.sets.accepted_demos(index - 1)]
        return None

    def _selected_to_rejudge(self, index: int) -> list[Trajectory]:
        """With ``policy.rejudged_selected``, the previous episode's accepted trajectories
        that episode ``index``'s batch holds again (at most that many, drawn at random)."""
        n = self.config.policy.rejudged_selected
        if not n or index < 2:
            return []
        accepted = [t for t, r in self.sets.selected_of(index - 1) if r is SelectionReason.ACCEPTED]
        if len(accepted) > n:
            pick = np.random.default_rng([self.config.seed, index, 3])
            accepted = [accepted[i] for i in sorted(pick.choice(len(accepted), n, replace=False))]
        return accepted

    def _publish_batch(self, index: int, learner: Learner) -> EpisodeRecord:
        """Steps 1-2: train, sample K candidates (with ``policy.judged_demos``, episode 1's
        batch holds ``B_0`` too), render them, offer the batch for verdicts.

        The trained learner is checkpointed before the batch is offered, so that a restart
        while verdicts come in resumes at the verdicts instead of throwing them away.
        """
        budget = self.config.budget_settings
        rng = _seed_episode(self.config.seed, index)
        episode = self._begin_episode(index)
        steps = budget.first_episode_steps if index == 1 else budget.episode_steps

        t0 = time.perf_counter()
        phase = f"episode {index}: training"
        train = self.train_episode(
            index, learner, rng, steps=steps, progress=_StepProgress(self.progress, phase, steps)
        )
        t1 = time.perf_counter()
        self.progress(f"episode {index}: sampling", 0, budget.candidates)
        candidates = sample_candidates(
            self.task,
            learner,
            budget.candidates,
            rng,
            mirrored=self.config.policy.mirrored_candidates,
            log_std=candidate_log_std(self.config.policy, index),
            noiseless=self.config.policy.noiseless_candidates,
            noisy_steps=candidate_noise_steps(self.config.policy, index),
        )
        exploration = exploration_matrices(learner.model)  # before anything redraws them
        episode_dir = self.artifacts / "episodes" / str(index)
        demo_places = rejudged_places = None
        demos = self._demos_to_judge(index)
        if demos is not None:
            mix = np.random.default_rng([self.config.seed, index, 2])
            candidates, demo_places = with_judged_beside(candidates, demos, learner, mix)
        again = self._selected_to_rejudge(index)
        if again:
            mix = np.random.default_rng([self.config.seed, index, 4])
            candidates, rejudged_places = with_judged_beside(candidates, again, learner, mix)
        creates = self._save_candidates(episode_dir, candidates)
        if demo_places is not None:
            (episode_dir / JUDGED_DEMOS_FILE).write_text(json.dumps(demo_places))
        if rejudged_places is not None:
            (episode_dir / REJUDGED_FILE).write_text(json.dumps(rejudged_places))
        mixed = demo_places is not None or rejudged_places is not None
        if exploration is not None and not mixed and not self.config.policy.noiseless_candidates:
            np.save(episode_dir / EXPLORATION_FILE, exploration)
        checkpoint = self.artifacts / "checkpoints" / str(index)
        learner.save(checkpoint)
        t2 = time.perf_counter()
        with self.factory.begin() as session:
            set_episode_state(session, episode.id, EpisodeState.RENDERING)
        if self.config.render:
            self.progress(f"episode {index}: rendering", 0, len(candidates))
            creates = self._render(episode_dir, candidates, creates)
        t3 = time.perf_counter()
        partial = {
            "train": dataclasses.asdict(train),
            "seconds_train": t1 - t0,
            "seconds_sample": t2 - t1,
            "seconds_render": t3 - t2,
        }
        with self.factory.begin() as session:  # the batch appears whole or not at all
            add_candidates(session, episode.id, creates)
            return set_episode_state(
                session,
                episode.id,
                EpisodeState.AWAITING_VERDICTS,
                stats=partial,
                checkpoint_path=str(checkpoint.relative_to(self.data_dir)),
            )

    def _finish_episode(self, episode: EpisodeRecord, learner: Learner) -> EpisodeStats:
        """Steps 3-4: wait for the verdicts, select ``B_i``, evaluate, close the episode."""
        budget = self.config.budget_settings
        index = episode.index
        rng = np.random.default_rng([self.config.seed, index, 1])
        with self.factory.begin() as session:
            records = list_candidates(session, episode.id)
        candidates = [Trajectory.load(str(self.artifacts / r.traj_path)) for r in records]
        self.progress(f"episode {index}: awaiting verdicts", 0, len(records))
        t3 = time.perf_counter()
        self.labeler.label(episode.id, list(zip(records, candidates, strict=True)))
        t4 = time.perf_counter()
        with self.factory.begin() as session:
            given = effective_verdicts(session, episode.id)
        selection = select(
            [majority(given.get(r.id, {})) for r in records], beta=self.config.beta, rng=rng
        )
        evaluation = evaluate(self.task, learner, budget.eval_episodes, rng)
        partial = episode.stats or {}
        stats = EpisodeStats(
            episode=index,
            train=TrainStats(**partial["train"]),
            evaluation=evaluation,
            candidates=len(records),
            accepted=len(selection.accepted),
            rejected=len(selection.rejected),
            skipped=len(selection.skipped),
            put_back=len(selection.put_back),
            rejection_rate=selection.rejection_rate(len(records)),
            candidate_target_cost=float(np.mean([c.target_cost for c in candidates])),
            cost_correlation=cost_correlation(candidates),
            seconds_train=partial["seconds_train"],
            seconds_sample=partial["seconds_sample"],
            seconds_render=partial["seconds_render"],
            seconds_label=t4 - t3,
        )
        with self.factory.begin() as session:
            record_selection(session, episode.id, _members(records, selection))
            set_episode_state(session, episode.id, EpisodeState.SELECTED, stats=stats.to_dict())
        log.info(
            "episode %d: target cost %.3f, rejected %d/%d, D acc %.2f",
            index,
            evaluation.target_cost,
            stats.rejected,
            stats.candidates,
            stats.train.discriminator_accuracy,
        )
        return stats

    def _published_episode(self, index: int) -> EpisodeRecord | None:
        """Episode ``index`` if its batch is out for verdicts (with its trained checkpoint)."""
        with self.factory.begin() as session:
            episode = get_episode(session, self.run_id, index)
        if episode is None or episode.state is not EpisodeState.AWAITING_VERDICTS:
            return None
        if not episode.checkpoint_path or not (self.data_dir / episode.checkpoint_path).exists():
            return None
        return episode

    def learner_after(self, index: int) -> Learner:
        """The learner as checkpointed at the end of episode ``index``'s training (for
        analyses of a finished run); ``LookupError`` if that episode has no checkpoint."""
        with self.factory.begin() as session:
            episode = get_episode(session, self.run_id, index)
        if episode is None or not episode.checkpoint_path:
            raise LookupError(f"episode {index} of run {self.run_id} has no checkpoint")
        return self._load(episode.checkpoint_path, index)

    def _load(self, checkpoint_path: str, index: int) -> Learner:
        return Learner.load(
            self.data_dir / checkpoint_path,
            self.task,
            policy=self.config.policy,
            irl=self.config.irl,
            seed=self.config.seed + index,
        )

    def _interrupted(self) -> bool:
        with self.factory.begin() as session:
            run = get_run(session, self.run_id)
        return run is not None and run.state in (RunState.PAUSED, RunState.STOPPED)

    def _ensure_demos(self) -> EpisodeRecord:
        """Episode 0 holds ``B_0``, the shipped demonstrations, all selected."""
        with self.factory.begin() as session:
            last = last_selected_episode(session, self.run_id)
            if last is not None:
                return last
            zero = get_episode(session, self.run_id, 0)
            if zero is not None:  # interrupted while writing B_0: start it again
                delete_episode_candidates(session, zero.id)
            else:
                zero = create_episode(session, self.run_id, 0, state=EpisodeState.TRAINING)
        demos = load_demos(shipped_dir(self.task) / "demos.npz")
        creates = self._save_candidates(
            self.artifacts / "episodes" / "0", demos, source=CandidateSource.DEMO
        )
        with self.factory.begin() as session:
            records = add_candidates(session, zero.id, creates)
            record_selection(session, zero.id, [(r.id, SelectionReason.DEMO) for r in records])
            return set_episode_state(
                session,
                zero.id,
                EpisodeState.SELECTED,
                stats={
                    "demo_target_cost": float(np.mean([d.target_cost for d in demos])),
                    "demo_basic_cost": float(np.mean([d.basic_cost for d in demos])),
                },
            )

    def _begin_episode(self, index: int) -> EpisodeRecord:
        with self.factory.begin() as session:
            episode = get_episode(session, self.run_id, index)
            if episode is None:
                return create_episode(session, self.run_id, index, state=EpisodeState.TRAINING)
            # Interrupted before its selection: throw its batch away and do it again.
            delete_episode_candidates(session, episode.id)
            return set_episode_state(session, episode.id, EpisodeState.TRAINING)

    def _save_candidates(
        self,
        episode_dir: Path,
        trajectories: list[Trajectory],
        *,
        source: CandidateSource = CandidateSource.GENERATED,
    ) -> list[CandidateCreate]:
        (episode_dir / "trajectories").mkdir(parents=True, exist_ok=True)
        creates = []
        for i, traj in enumerate(trajectories):
            path = episode_dir / "trajectories" / f"{i:04d}.npz"
            traj.save(str(path))
            creates.append(
                CandidateCreate(
                    index=i,
                    source=source,
                    traj_path=str(path.relative_to(self.artifacts)),
                    length=traj.length,
                    true_basic_cost=traj.basic_cost,
                    true_target_cost=traj.target_cost,
                    learned_cost=(
                        None if traj.learned_costs is None else float(traj.learned_costs.sum())
                    ),
                )
            )
        return creates

    def _render(
        self, episode_dir: Path, candidates: list[Trajectory], creates: list[CandidateCreate]
    ) -> list[CandidateCreate]:
        from trainer.clips import render_episode_clips

        clips = render_episode_clips(self.task, episode_dir, creates, self.artifacts)
        return [
            dataclasses.replace(c, clip_path=clip, poster_path=poster)
            for c, (clip, poster) in zip(creates, clips, strict=True)
        ]


def _members(records, selection: Selection) -> list[tuple[int, SelectionReason]]:
    accepted = set(selection.accepted)
    return [
        (records[i].id, SelectionReason.ACCEPTED if i in accepted else SelectionReason.PUT_BACK)
        for i in selection.members
    ]
