"""The learned-reward PPO: value warm-up leaves the actor alone; fixed noise stays fixed
unless it is set to decay per episode."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from trainer.experts import load_demos, shipped_dir
from trainer.irl import IRLSettings
from trainer.policy import PolicySettings, set_episode_std
from trainer.tasks import get_task
from trainer.transfer import Learner, train_policy

TASK = get_task("mountaincar-two-peaks")
SMALL = PolicySettings(n_envs=2, n_steps=128, batch_size=128, n_epochs=2)


def _learner() -> tuple[Learner, list]:
    demos = load_demos(shipped_dir(TASK) / "demos.npz")
    rng = np.random.default_rng(0)
    return Learner.fresh(
        TASK, demos, policy=SMALL, irl=IRLSettings(), bc_epochs=1, seed=0, rng=rng
    ), demos


def _params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_value_warmup_trains_only_the_critic():
    learner, demos = _learner()
    policy = learner.model.policy
    actor, critic = _params(policy.action_net), _params(policy.value_net)
    stats = train_policy(
        learner,
        demos,
        steps=512,
        irl=IRLSettings(updates_first_round=5),
        rng=np.random.default_rng(1),
        value_warmup_rounds=10,
    )
    assert stats.rounds == 2
    assert all(torch.equal(a, b) for a, b in zip(actor, _params(policy.action_net), strict=True))
    assert not all(
        torch.equal(a, b) for a, b in zip(critic, _params(policy.value_net), strict=True)
    )
    # and the actor trains again afterwards
    assert all(p.requires_grad for p in policy.action_net.parameters())


def test_actor_trains_and_noise_stays_fixed_without_warmup():
    learner, demos = _learner()
    policy = learner.model.policy
    actor, log_std = _params(policy.action_net), policy.log_std.detach().clone()
    train_policy(
        learner,
        demos,
        steps=512,
        irl=IRLSettings(updates_first_round=5),
        rng=np.random.default_rng(1),
    )
    assert not all(
        torch.equal(a, b) for a, b in zip(actor, _params(policy.action_net), strict=True)
    )
    assert torch.equal(log_std, policy.log_std.detach())


def _pushing(demos: list, value: float) -> list:
    """The demos with every action replaced by ``value``: a selected set whose mean is known."""
    return [dataclasses.replace(t, actions=np.full_like(t.actions, value)) for t in demos[:4]]


def _mean_gap(learner: Learner, selected: list, value: float) -> float:
    obs = torch.as_tensor(np.concatenate([t.obs[:-1] for t in selected]), dtype=torch.float32)
    with torch.no_grad():
        mean = learner.model.policy.get_distribution(obs).distribution.mean
    return float((mean - value).abs().mean())


def test_behaviour_anchor_pulls_the_mean_to_the_training_set_each_round():
    gaps = []
    for epochs in (0, 30):
        learner, demos = _learner()
        selected = _pushing(demos, 0.9)
        stats = train_policy(
            learner,
            selected,
            steps=1024,
            irl=IRLSettings(updates_first_round=5),
            rng=np.random.default_rng(1),
            bc_epochs_per_round=epochs,
        )
        assert stats.rounds == 4
        gaps.append(_mean_gap(learner, selected, 0.9))
    assert gaps[1] < 0.5 * gaps[0]


def test_behaviour_anchor_leaves_a_frozen_actor_alone():
    learner, demos = _learner()
    actor = _params(learner.model.policy.action_net)
    train_policy(
        learner,
        _pushing(demos, 0.9),
        steps=512,
        irl=IRLSettings(updates_first_round=5),
        rng=np.random.default_rng(1),
        bc_epochs_per_round=5,
        value_warmup_rounds=10,
    )
    after = _params(learner.model.policy.action_net)
    assert all(torch.equal(a, b) for a, b in zip(actor, after, strict=True))


def test_behaviour_anchor_epochs_must_not_be_negative():
    with pytest.raises(ValueError, match="bc_epochs_per_round"):
        PolicySettings(bc_epochs_per_round=-1)


def test_log_std_decays_per_episode_and_training_keeps_it(factory, data_dir):
    """``policy.log_std_decay``: each episode's candidates are drawn with a smaller std,
    the same in a worker run as set by hand, and PPO leaves it where it was put."""
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.labelers import EmulatorLabeler
    from trainer.run import resume_or_create
    from trainer.worker import TransferWorker

    decaying = PolicySettings(log_std_init=-1.0, log_std_decay=0.5)
    learner, demos = _learner()
    set_episode_std(learner.model, decaying, 3)
    assert torch.allclose(learner.model.policy.log_std, torch.tensor(-2.0))
    train_policy(learner, demos, steps=256, irl=IRLSettings(), rng=np.random.default_rng(2))
    assert torch.allclose(learner.model.policy.log_std, torch.tensor(-2.0))
    set_episode_std(learner.model, SMALL, 3)  # no decay: left alone
    assert torch.allclose(learner.model.policy.log_std, torch.tensor(-2.0))

    config = TransferConfig.for_task(
        TASK.name, budget="smoke", render=False, emulator=EmulatorSettings(temperature=1.0)
    ).with_overrides(["policy.log_std_init=-1.0", "policy.log_std_decay=0.5"])
    run = resume_or_create(factory, config, data_dir)
    labeler = EmulatorLabeler(Emulator(config.emulator, np.random.default_rng(0)), factory)
    stats = TransferWorker(factory, run.id, labeler, data_dir=data_dir).run_all()
    assert [s.train.policy_std for s in stats[:2]] == pytest.approx(
        [np.exp(-1.0), np.exp(-1.5)], rel=1e-5
    )


def test_mirrored_candidates_pair_starts_and_negate_the_noise():
    """``policy.mirrored_candidates``: candidate ``j + K // 2`` starts where ``j`` starts, and
    its first action lies as far on the other side of the deterministic action."""
    from trainer.transfer import sample_candidates

    learner, _ = _learner()
    k, half = 7, 3
    batch = sample_candidates(TASK, learner, k, np.random.default_rng(3), mirrored=True)
    starts = np.stack([t.obs[0] for t in batch])
    with torch.no_grad():
        mean = learner.model.policy._predict(torch.as_tensor(starts), deterministic=True).numpy()
    first = np.stack([t.actions[0] for t in batch])
    unclipped = 0
    for j in range(half):
        np.testing.assert_array_equal(starts[j], starts[j + half])
        if np.all(np.abs(first[[j, j + half]]) < 1):  # neither clipped
            np.testing.assert_allclose(first[j] - mean[j], mean[j] - first[j + half], atol=1e-5)
            unclipped += 1
    assert unclipped
    assert not np.allclose(first[0], first[half])  # the noise is there, mirrored
    assert len({tuple(s) for s in starts}) == k - half  # the odd one out starts alone

    plain = sample_candidates(TASK, learner, k, np.random.default_rng(3))
    assert len({tuple(t.obs[0]) for t in plain}) == k


def test_mirrored_candidates_need_gsde():
    with pytest.raises(ValueError, match="use_sde"):
        PolicySettings(use_sde=False, mirrored_candidates=True)


def test_action_cost_charges_the_squared_actions_in_the_reward():
    """``irl.action_cost``: the same first rollout, its reward lower by lambda mean |a|^2."""

    def first_round_reward(action_cost: float) -> float:
        learner, demos = _learner()  # the same seed: the same policy, rollout and D
        stats = train_policy(
            learner,
            demos,
            steps=SMALL.n_envs * SMALL.n_steps,  # one round: its rollout precedes any update
            irl=IRLSettings(updates_first_round=5, action_cost=action_cost),
            rng=np.random.default_rng(1),
        )
        assert stats.rounds == 1
        return stats.learned_reward_mean

    # lambda large enough for the difference to stand above float32 rounding of the reward
    base = first_round_reward(0.0)
    once, twice = first_round_reward(1000.0) - base, first_round_reward(2000.0) - base
    assert -1000.0 <= once < 0.0  # mean |a|^2 <= 1 for actions clipped to [-1, 1]
    assert twice == pytest.approx(2.0 * once, rel=1e-3)


def test_action_cost_must_not_be_negative():
    with pytest.raises(ValueError, match="action_cost"):
        IRLSettings(action_cost=-0.1)


def _one_round_reward(learner: Learner, demos: list, irl: IRLSettings, **kwargs) -> float:
    """The mean learned reward of one PPO round (one rollout) against ``demos``."""
    stats = train_policy(
        learner,
        demos,
        steps=SMALL.n_envs * SMALL.n_steps,
        irl=irl,
        rng=np.random.default_rng(1),
        **kwargs,
    )
    return stats.learned_reward_mean


def test_action_bound_cost_charges_only_what_lies_beyond_the_box():
    """``irl.action_bound_cost``: a policy held at one action (zero weights, almost no noise)
    pays ``lambda |a - clip(a)|^2`` per step in its reward: nothing inside the box, and
    ``(3 - 1)^2`` per coordinate where it asks for 3 of a box of [-1, 1]."""

    def first_round_reward(mean: float, bound_cost: float) -> float:
        learner, demos = _learner()
        policy = learner.model.policy
        with torch.no_grad():
            policy.action_net.weight.zero_()
            policy.action_net.bias.fill_(mean)
            policy.log_std.fill_(-8.0)
        irl = IRLSettings(updates_first_round=5, action_bound_cost=bound_cost)
        return _one_round_reward(learner, demos, irl)

    dims = _learner()[0].model.action_space.shape[0]
    assert first_round_reward(0.5, 1000.0) == pytest.approx(first_round_reward(0.5, 0.0))
    outside = first_round_reward(3.0, 1000.0) - first_round_reward(3.0, 0.0)
    assert outside == pytest.approx(-1000.0 * 4.0 * dims, rel=1e-2)


def test_action_bound_cost_must_not_be_negative():
    with pytest.raises(ValueError, match="action_bound_cost"):
        IRLSettings(action_bound_cost=-1.0)


def test_basic_cost_weight_charges_the_frozen_episode_1_cost(tmp_path):
    """``irl.basic_cost_weight``: the policy's reward loses ``w c_1(s, a)``, with ``c_1`` read
    back frozen from a checkpoint. A ``c_1`` made to cost 5 everywhere takes ``5 w`` off the
    reward per step; the frozen net is not trained by the discriminator's round."""
    from trainer.transfer import load_cost

    saved, _ = _learner()
    with torch.no_grad():
        for param in saved.cost.mlp.parameters():
            param.zero_()
        saved.cost.mlp[-1].bias.fill_(5.0)
    saved.save(tmp_path / "1")
    dims = saved.model.action_space.shape[0]

    def first_round_reward(weight: float) -> float:
        learner, demos = _learner()
        basic = load_cost(tmp_path / "1", dims, IRLSettings())
        irl = IRLSettings(updates_first_round=5, basic_cost_weight=weight)
        reward = _one_round_reward(learner, demos, irl, basic_cost=basic)
        assert all(not p.requires_grad for p in basic.parameters())
        assert float(basic.mlp[-1].bias) == 5.0
        return reward

    assert first_round_reward(0.5) - first_round_reward(0.0) == pytest.approx(-2.5, rel=1e-3)


def test_basic_cost_weight_must_not_be_negative():
    with pytest.raises(ValueError, match="basic_cost_weight"):
        IRLSettings(basic_cost_weight=-1.0)


def test_worker_charges_episode_1_cost_from_episode_2(factory, data_dir, monkeypatch):
    """With ``irl.basic_cost_weight`` the worker hands ``train_policy`` no basic cost in
    episode 1 and, from episode 2, the cost net of episode 1's checkpoint (three episodes,
    so that episode 3 gets episode 1's net and not the last checkpoint's)."""
    import dataclasses

    import trainer.config
    import trainer.worker
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.labelers import EmulatorLabeler
    from trainer.run import resume_or_create
    from trainer.worker import TransferWorker

    seen = []
    real = trainer.worker.train_policy

    def spy(learner, *args, **kwargs):
        basic = kwargs["basic_cost"]
        seen.append(None if basic is None else basic.state_dict())
        return real(learner, *args, **kwargs)

    monkeypatch.setattr(trainer.worker, "train_policy", spy)
    smoke = trainer.config.BUDGETS["smoke"]
    monkeypatch.setitem(trainer.config.BUDGETS, "smoke", dataclasses.replace(smoke, max_episodes=3))
    config = TransferConfig(task=TASK.name, budget="smoke", render=False).with_overrides(
        ["irl.basic_cost_weight=1"]
    )
    run = resume_or_create(factory, config, data_dir)
    emulator = Emulator(EmulatorSettings(temperature=1.0), np.random.default_rng(0))
    worker = TransferWorker(factory, run.id, EmulatorLabeler(emulator, factory), data_dir=data_dir)
    worker.run_all()
    assert seen[0] is None and len(seen) == 3

    def checkpoint_cost(index: int) -> dict:
        path = worker.artifacts / "checkpoints" / str(index) / "irl.pt"
        return torch.load(path, weights_only=False)["cost"]

    def same(a: dict, b: dict) -> bool:
        return all(torch.equal(a[k], b[k]) for k in b)

    assert same(seen[1], checkpoint_cost(1)) and same(seen[2], checkpoint_cost(1))
    assert not same(seen[2], checkpoint_cost(2))


def test_candidates_can_be_drawn_at_their_own_noise():
    """``policy.candidate_log_std``: the batch's first actions lie within that noise of the
    deterministic action, and the policy keeps its own log std for PPO."""
    from trainer.transfer import sample_candidates

    learner, _ = _learner()
    policy = learner.model.policy
    own = policy.log_std.detach().clone()

    def first_deviation(log_std: float | None) -> float:
        batch = sample_candidates(TASK, learner, 16, np.random.default_rng(3), log_std=log_std)
        starts = torch.as_tensor(np.stack([t.obs[0] for t in batch]))
        with torch.no_grad():
            mean = policy._predict(starts, deterministic=True).numpy()
        return float(np.abs(np.stack([t.actions[0] for t in batch]) - mean).mean())

    wide, narrow = first_deviation(None), first_deviation(own.mean().item() - 3.0)
    assert 0 < narrow < wide / 10  # e^-3 of the noise: about a twentieth
    assert torch.equal(policy.log_std.detach(), own)


def test_worker_draws_candidates_at_the_set_noise_and_noise_steps_from_their_episode(
    factory, data_dir, monkeypatch
):
    import trainer.worker
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.labelers import EmulatorLabeler
    from trainer.run import resume_or_create
    from trainer.worker import TransferWorker

    seen = []
    real = trainer.worker.sample_candidates

    def spy(*args, **kwargs):
        seen.append((kwargs["log_std"], kwargs["noisy_steps"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(trainer.worker, "sample_candidates", spy)
    config = TransferConfig(task=TASK.name, budget="smoke", render=False).with_overrides(
        [
            "policy.candidate_log_std=-4.5",
            "policy.candidate_log_std_from=2",
            "policy.candidate_noise_steps=7",
            "policy.candidate_noise_steps_from=2",
        ]
    )
    run = resume_or_create(factory, config, data_dir)
    emulator = Emulator(EmulatorSettings(temperature=1.0), np.random.default_rng(0))
    TransferWorker(factory, run.id, EmulatorLabeler(emulator, factory), data_dir=data_dir).run_all()
    assert seen == [(None, 0)] + [(-4.5, 7)] * (config.budget_settings.max_episodes - 1)


def test_noiseless_candidates_are_the_deterministic_policy_at_random_places():
    from trainer.rollout import follows_mean
    from trainer.transfer import sample_candidates

    learner, _ = _learner()
    batch = sample_candidates(TASK, learner, 6, np.random.default_rng(3), noiseless=2)
    space = TASK.make_env().action_space

    def is_mean(t) -> bool:
        return follows_mean(learner.model.policy, t, space.low, space.high)

    places = [i for i, t in enumerate(batch) if is_mean(t)]
    assert len(places) == 2
    again = sample_candidates(TASK, learner, 6, np.random.default_rng(4), noiseless=2)
    assert len([t for t in again if is_mean(t)]) == 2
    with pytest.raises(ValueError, match="noiseless"):
        sample_candidates(TASK, learner, 6, np.random.default_rng(3), noiseless=6)


def test_candidates_explore_only_their_first_steps_when_asked():
    """``policy.candidate_noise_steps``: each candidate's first 5 actions are off the
    deterministic policy's and every later one is the deterministic action, so the batch
    starts where the fully noisy batch of the same draw starts and parts from it only
    after the noise; noiseless candidates among them follow the mean throughout. The
    setting applies from ``candidate_noise_steps_from`` on."""
    from trainer.policy import candidate_noise_steps
    from trainer.transfer import sample_candidates

    learner, _ = _learner()
    space = TASK.make_env().action_space

    def on_mean(t) -> np.ndarray:
        with torch.no_grad():
            obs = torch.as_tensor(t.obs[:-1], dtype=torch.float32)
            mean = learner.model.policy._predict(obs, deterministic=True).numpy()
        close = np.isclose(np.clip(mean, space.low, space.high), t.actions, atol=1e-5)
        return np.all(close, axis=1)

    early = sample_candidates(TASK, learner, 6, np.random.default_rng(3), noisy_steps=5)
    noisy = sample_candidates(TASK, learner, 6, np.random.default_rng(3))
    for e, n in zip(early, noisy, strict=True):
        follows = on_mean(e)
        assert not follows[:5].any() and follows[5:].all()
        np.testing.assert_array_equal(e.obs[0], n.obs[0])  # same starts
        assert not np.allclose(e.obs[-1], n.obs[-1])  # the noise of steps 5-49 is gone
    assert len({round(float(t.obs[5][0]), 6) for t in early}) == 6
    mixed = sample_candidates(
        TASK, learner, 6, np.random.default_rng(3), noisy_steps=5, noiseless=2
    )
    assert sorted(int(on_mean(t)[:5].sum()) for t in mixed) == [0, 0, 0, 0, 5, 5]
    assert all(on_mean(t)[5:].all() for t in mixed)

    late = PolicySettings(candidate_noise_steps=25, candidate_noise_steps_from=7)
    assert [candidate_noise_steps(late, i) for i in (1, 6, 7, 10)] == [0, 0, 25, 25]
    with pytest.raises(ValueError, match="candidate_noise_steps must not be negative"):
        PolicySettings(candidate_noise_steps=-1)
    with pytest.raises(ValueError, match="candidate_noise_steps_from is an episode"):
        PolicySettings(candidate_noise_steps_from=0)
    with pytest.raises(ValueError, match=r"works without policy\.verdict_step"):
        PolicySettings(candidate_noise_steps=5, verdict_step=1.0)


def test_noiseless_candidates_must_be_fewer_than_k_and_not_mirrored():
    from trainer.config import TransferConfig

    with pytest.raises(ValueError, match="fewer than the 8 candidates"):
        TransferConfig(
            task=TASK.name, budget="smoke", policy=PolicySettings(noiseless_candidates=8)
        )
    with pytest.raises(ValueError, match="noiseless_candidates must not be negative"):
        PolicySettings(noiseless_candidates=-1)
    with pytest.raises(ValueError, match=r"without policy\.mirrored_candidates"):
        PolicySettings(noiseless_candidates=1, mirrored_candidates=True)


def test_candidate_noise_can_start_at_a_later_episode():
    from trainer.policy import PolicySettings, candidate_log_std

    settings = PolicySettings(candidate_log_std=-3.0, candidate_log_std_from=3)
    assert [candidate_log_std(settings, i) for i in (1, 2, 3, 4)] == [None, None, -3.0, -3.0]
    assert candidate_log_std(PolicySettings(), 5) is None
    with pytest.raises(ValueError, match="candidate_log_std_from"):
        PolicySettings(candidate_log_std_from=0)


def _first_actions(policy, obs: np.ndarray, *, deterministic: bool) -> np.ndarray:
    with torch.no_grad():
        return policy._predict(torch.as_tensor(obs), deterministic=deterministic).numpy()


def test_verdict_step_moves_the_deterministic_policy_onto_the_accepted_candidate():
    """``policy.verdict_step`` of size 1 with one of two mirrored candidates accepted: the
    deterministic policy then acts as the accepted candidate did (a gSDE candidate is the
    policy with its action layer moved by its exploration matrix)."""
    from trainer.policy import exploration_matrices, verdict_step

    learner, demos = _learner()
    policy = learner.model.policy
    policy.reset_noise(2)
    matrices = exploration_matrices(learner.model)
    matrices[1] = -matrices[0]  # the judged candidates' mean move is then 0
    policy.action_dist.exploration_matrices = torch.as_tensor(matrices)
    obs = np.repeat(demos[0].obs[:1].astype(np.float32), 2, axis=0)
    accepted_action = _first_actions(policy, obs, deterministic=False)[0]
    before = _first_actions(policy, obs, deterministic=True)[0]
    assert not np.allclose(accepted_action, before)

    moved = verdict_step(
        learner.model, matrices, accepted=[True, False], judged=[True, True], size=1.0
    )
    assert moved == pytest.approx(float(np.linalg.norm(matrices[0])), rel=1e-5)
    after = _first_actions(policy, obs, deterministic=True)[0]
    np.testing.assert_allclose(after, accepted_action, atol=1e-5)


def test_verdict_step_leaves_the_policy_alone_without_a_contrast():
    """All accepted, none accepted: the verdicts point nowhere; skipped ones do not count."""
    from trainer.policy import exploration_matrices, verdict_step

    learner, _ = _learner()
    policy = learner.model.policy
    policy.reset_noise(3)
    matrices = exploration_matrices(learner.model)
    weight = policy.action_net.weight.detach().clone()
    for accepted, judged in (
        ([True, True, True], [True, True, True]),
        ([False, False, False], [True, True, True]),
        ([True, True, False], [True, True, False]),  # the third skipped
    ):
        assert verdict_step(learner.model, matrices, accepted, judged, size=4.0) == 0.0
    assert torch.equal(policy.action_net.weight, weight)
    with pytest.raises(ValueError, match="one exploration matrix"):
        verdict_step(learner.model, matrices, [True], [True, True, True], size=1.0)
    with pytest.raises(ValueError, match="must be judged"):
        verdict_step(learner.model, matrices, [True, False, True], [True, True, False], size=1.0)


def test_verdict_step_needs_gsde_and_a_size_of_at_least_zero():
    with pytest.raises(ValueError, match="use_sde"):
        PolicySettings(use_sde=False, verdict_step=1.0)
    with pytest.raises(ValueError, match="negative"):
        PolicySettings(verdict_step=-1.0)


def test_worker_moves_by_the_last_batchs_verdicts(factory, data_dir):
    """Each gSDE batch's exploration matrices are stored with it (the policy as
    checkpointed, its action layer moved by candidate j's matrix, acts as candidate j did),
    and episode 2 starts with the move its verdicts point."""
    from trainer.config import TransferConfig
    from trainer.emulator import Emulator, EmulatorSettings
    from trainer.labelers import EmulatorLabeler
    from trainer.run import resume_or_create
    from trainer.store import get_episode, list_candidates
    from trainer.types import Trajectory, Verdict
    from trainer.worker import EXPLORATION_FILE, TransferWorker

    config = TransferConfig(task=TASK.name, budget="smoke", render=False, seed=2).with_overrides(
        ["policy.verdict_step=2.0"]
    )
    run = resume_or_create(factory, config, data_dir)
    emulator = Emulator(EmulatorSettings(temperature=1.0), np.random.default_rng(0))
    worker = TransferWorker(factory, run.id, EmulatorLabeler(emulator, factory), data_dir=data_dir)
    stats = worker.run_all()
    assert [s.episode for s in stats] == [1, 2]
    matrices = np.load(worker.artifacts / "episodes" / "1" / EXPLORATION_FILE)
    assert matrices.shape[0] == config.budget_settings.candidates
    with factory.begin() as session:
        episode = get_episode(session, run.id, 1)
        records = list_candidates(session, episode.id)
    policy = worker.learner_after(1).model.policy
    weight = policy.action_net.weight.detach().clone()
    for j in (0, len(records) - 1):
        traj = Trajectory.load(str(worker.artifacts / records[j].traj_path))
        with torch.no_grad():
            policy.action_net.weight.copy_(weight + torch.as_tensor(matrices[j]).T)
        acted = _first_actions(policy, traj.obs[:-1].astype(np.float32), deterministic=True)
        free = np.abs(traj.actions) < 1.0  # the stored actions are clipped
        assert free.mean() > 0.5
        np.testing.assert_allclose(acted[free], traj.actions[free], atol=1e-4)

    verdicts = worker.sets.verdicts_of(1)
    accepted = np.array([v is Verdict.ACCEPT for v in verdicts])
    judged = np.array([v is not None for v in verdicts])
    assert 0 < accepted.sum() < judged.sum()
    expected = 2.0 * np.linalg.norm(matrices[accepted].mean(axis=0) - matrices[judged].mean(axis=0))
    assert stats[0].train.verdict_step == 0.0
    assert stats[1].train.verdict_step == pytest.approx(expected, rel=1e-5)
