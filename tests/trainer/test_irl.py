"""The cost-estimator identity, and density-ratio recovery on a problem with known densities."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from trainer.irl import (
    CostNet,
    IRLSettings,
    JudgedBatch,
    PairBatch,
    cost_estimate,
    discriminator_logit,
    make_optimizer,
    ranking_loss,
    train_discriminator,
)


def test_cost_estimator_identity_holds():
    """log(1 - D) - log D - log pi = c_theta for D = exp(-c) / (exp(-c) + pi)."""
    gen = torch.Generator().manual_seed(0)
    cost = torch.randn(1000, generator=gen, dtype=torch.float64) * 3
    log_pi = torch.randn(1000, generator=gen, dtype=torch.float64) * 2
    d_closed_form = torch.exp(-cost) / (torch.exp(-cost) + torch.exp(log_pi))
    d = torch.sigmoid(discriminator_logit(cost, log_pi))
    torch.testing.assert_close(d, d_closed_form, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(cost_estimate(d, log_pi), cost, rtol=1e-7, atol=1e-7)


def _normal_log_pdf(x: torch.Tensor, mean: float, std: float) -> torch.Tensor:
    return -0.5 * ((x - mean) / std) ** 2 - math.log(std) - 0.5 * math.log(2 * math.pi)


def _train_against_standard_normal(cost, settings, selected, policy, rng, **kw):
    """``train_discriminator`` with a fresh optimizer and ``pi = N(0, 1)`` on the actions."""
    return train_discriminator(
        cost,
        make_optimizer(cost, settings),
        selected=selected,
        policy=policy,
        log_prob=lambda o, a: _normal_log_pdf(a, 0.0, 1.0).squeeze(-1),
        settings=settings,
        rng=rng,
        **kw,
    )


def test_trained_discriminator_recovers_density_ratio():
    """With pi = N(0, 1) and the selected set ~ N(1, 0.5), D / (1 - D) -> p_E / pi."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    n = 20_000
    obs = np.zeros((n, 1), dtype=np.float32)
    expert = PairBatch(obs, rng.normal(1.0, 0.5, size=(n, 1)).astype(np.float32))
    policy = PairBatch(obs, rng.normal(0.0, 1.0, size=(n, 1)).astype(np.float32))
    settings = IRLSettings(
        hidden=(32, 32),
        learning_rate=3e-3,
        updates_per_round=3000,
        batch_size=512,
        grad_penalty=0.0,
        weight_decay=0.0,
    )
    cost = CostNet.for_data(policy.obs, policy.actions, settings.hidden)
    stats = _train_against_standard_normal(cost, settings, expert, policy, rng)
    grid = torch.linspace(0.2, 1.8, 9).unsqueeze(-1)
    with torch.no_grad():
        logit = discriminator_logit(
            cost(torch.zeros_like(grid), grid), _normal_log_pdf(grid, 0, 1).squeeze(-1)
        )
    true_log_ratio = (_normal_log_pdf(grid, 1.0, 0.5) - _normal_log_pdf(grid, 0.0, 1.0)).squeeze(-1)
    assert torch.max(torch.abs(logit - true_log_ratio)) < 0.25
    # and c_theta itself is -log p_E there, the normalized expert density (log Z = 0)
    with torch.no_grad():
        learned = cost(torch.zeros_like(grid), grid)
    assert torch.max(torch.abs(learned + _normal_log_pdf(grid, 1.0, 0.5).squeeze(-1))) < 0.25
    assert stats.accuracy > 0.6


def test_state_only_cost_ignores_actions():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, 3)).astype(np.float32)
    acts = rng.normal(size=(64, 2)).astype(np.float32)
    cost = CostNet.for_data(obs, acts, (16,), state_only=True)
    a = cost.numpy_cost(obs, acts)
    b = cost.numpy_cost(obs, rng.normal(size=(64, 2)).astype(np.float32))
    np.testing.assert_allclose(a, b)
    full = CostNet.for_data(obs, acts, (16,))
    assert not np.allclose(full.numpy_cost(obs, acts), full.numpy_cost(obs, -acts))


def test_cost_obs_sees_only_the_named_coordinates():
    """``irl.cost_obs``: the cost moves with the named coordinates and the action, and with
    nothing else; with ``state_only`` too, with the named coordinates alone."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, 5)).astype(np.float32)
    acts = rng.normal(size=(64, 2)).astype(np.float32)
    cost = CostNet.for_data(obs, acts, (16,), cost_obs=(3, 4))
    others, named = obs.copy(), obs.copy()
    others[:, :3] += 10.0
    named[:, 3] += 1.0
    np.testing.assert_allclose(cost.numpy_cost(obs, acts), cost.numpy_cost(others, acts))
    assert not np.allclose(cost.numpy_cost(obs, acts), cost.numpy_cost(named, acts))
    assert not np.allclose(cost.numpy_cost(obs, acts), cost.numpy_cost(obs, -acts))
    alone = CostNet.for_data(obs, acts, (16,), cost_obs=(3, 4), state_only=True)
    np.testing.assert_allclose(alone.numpy_cost(obs, acts), alone.numpy_cost(others, -acts))
    assert not np.allclose(alone.numpy_cost(obs, acts), alone.numpy_cost(named, acts))


def test_cost_obs_outside_the_observation_is_refused():
    obs, acts = np.zeros((4, 3), np.float32), np.zeros((4, 1), np.float32)
    with pytest.raises(ValueError, match="past the observation"):
        CostNet.for_data(obs, acts, (8,), cost_obs=(1, 3))
    with pytest.raises(ValueError, match="distinct observation indices"):
        IRLSettings(cost_obs=(1, 1))
    with pytest.raises(ValueError, match="distinct observation indices"):
        IRLSettings(cost_obs=(-1,))


def test_input_clip_bounds_what_one_far_coordinate_can_do():
    """A coordinate the demos hardly vary in puts a policy sample thousands of stds away;
    with ``input_clip`` the net sees at most +- clip there, and within it nothing changes."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, 3)).astype(np.float32)
    obs[:, 2] = 1e-4 * rng.normal(size=64)  # all but constant in the demos
    acts = rng.normal(size=(64, 2)).astype(np.float32)
    torch.manual_seed(0)
    clipped = CostNet.for_data(obs, acts, (16,), input_clip=5.0)
    torch.manual_seed(0)
    plain = CostNet.for_data(obs, acts, (16,))
    far, edge = obs.copy(), obs.copy()
    far[:, 2] = 1.0  # 1e3 stds away (the std is floored at 1e-3)
    edge[:, 2] = clipped.mean[2].item() + 4.99 * clipped.std[2].item()  # just inside the clip
    np.testing.assert_allclose(clipped.numpy_cost(obs, acts), plain.numpy_cost(obs, acts))
    np.testing.assert_allclose(clipped.numpy_cost(edge, acts), plain.numpy_cost(edge, acts))
    np.testing.assert_allclose(
        clipped.numpy_cost(far, acts), clipped.numpy_cost(edge, acts), rtol=1e-2, atol=1e-3
    )
    assert not np.allclose(plain.numpy_cost(far, acts), plain.numpy_cost(edge, acts), atol=1e-2)


def test_gail_discriminator_is_a_plain_classifier_with_reward_minus_log_one_minus_d():
    """The GAIL comparison on the same code path: D = sigmoid(-c), no pi inside it, and the
    policy's reward -log(1 - D); on the toy densities its logit learns log p_E / pi itself."""
    from trainer.irl import logit_for, policy_reward

    rng = np.random.default_rng(1)
    torch.manual_seed(1)
    n = 20_000
    obs = np.zeros((n, 1), dtype=np.float32)
    expert = PairBatch(obs, rng.normal(1.0, 0.5, size=(n, 1)).astype(np.float32))
    policy = PairBatch(obs, rng.normal(0.0, 1.0, size=(n, 1)).astype(np.float32))
    settings = IRLSettings(
        hidden=(32, 32),
        learning_rate=3e-3,
        updates_per_round=3000,
        batch_size=512,
        grad_penalty=0.0,
        weight_decay=0.0,
        discriminator="gail",
    )
    cost = CostNet.for_data(policy.obs, policy.actions, settings.hidden)
    calls = []

    def log_prob(o, a):
        calls.append(1)
        return _normal_log_pdf(a, 0.0, 1.0).squeeze(-1)

    train_discriminator(
        cost,
        make_optimizer(cost, settings),
        selected=expert,
        policy=policy,
        log_prob=log_prob,
        settings=settings,
        rng=rng,
    )
    grid = torch.linspace(0.2, 1.8, 9).unsqueeze(-1)
    log_pi = _normal_log_pdf(grid, 0, 1).squeeze(-1)
    with torch.no_grad():
        c = cost(torch.zeros_like(grid), grid)
        logit = logit_for(c, log_pi, settings)
        reward = policy_reward(c, log_pi, settings)
    true_log_ratio = (_normal_log_pdf(grid, 1.0, 0.5) - _normal_log_pdf(grid, 0.0, 1.0)).squeeze(-1)
    assert torch.allclose(logit, -c)  # pi is not part of GAIL's discriminator
    assert torch.max(torch.abs(logit - true_log_ratio)) < 0.25
    assert torch.allclose(reward, -torch.log1p(-torch.sigmoid(logit)), atol=1e-5)
    assert (reward > 0).all()
    with pytest.raises(ValueError, match="airl"):
        IRLSettings(discriminator="gan")


def test_entropy_weight_scales_only_the_policy_rewards_log_pi_term():
    """``irl.entropy_weight=0`` (the fixed-std learners' default): reward ``-c``, while D keeps
    ``pi``; GAIL reads neither, as ``GAIL_UNUSED_SETTINGS`` says."""
    from trainer.irl import GAIL_UNUSED_SETTINGS, logit_for, policy_reward

    cost, log_pi = torch.tensor([0.5, -1.0, 2.0]), torch.tensor([-3.0, 1.5, 0.2])
    for weight in (0.0, 0.5, 1.0):
        airl = IRLSettings(entropy_weight=weight)
        assert torch.allclose(policy_reward(cost, log_pi, airl), -cost - weight * log_pi)
        assert torch.allclose(logit_for(cost, log_pi, airl), -cost - log_pi)
    gails = [
        IRLSettings(discriminator="gail", **dict.fromkeys(GAIL_UNUSED_SETTINGS, w))
        for w in (0.0, 1.0)
    ]
    assert torch.equal(*(policy_reward(cost, log_pi, g) for g in gails))
    assert torch.equal(*(logit_for(cost, log_pi, g) for g in gails))


def _ranked_by_first_coordinate(rng: np.random.Generator, n: int = 40, steps: int = 10):
    """A batch whose verdicts accept the half with the lower mean first coordinate."""
    obs = rng.normal(size=(n, steps, 2)).astype(np.float32)
    obs[..., 0] += rng.normal(size=(n, 1))  # each trajectory's own level
    actions = rng.normal(size=(n, steps, 1)).astype(np.float32)
    level = obs[..., 0].mean(axis=1)
    return JudgedBatch(obs, actions, level < np.median(level))


def _pairs_of(batch: JudgedBatch) -> PairBatch:
    return PairBatch(batch.obs.reshape(-1, 2), batch.actions.reshape(-1, 1))


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_ranking_term_teaches_the_cost_the_verdicts_order(weight):
    """``irl.ranking_weight``: where the BCE has nothing to tell apart (selected and policy
    pairs from one distribution), the ranking term alone makes the cost rank the verdicts'
    pairs, and a fresh batch judged the same way, as they were judged."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    train, fresh = _ranked_by_first_coordinate(rng), _ranked_by_first_coordinate(rng)
    flat = _pairs_of(train)
    settings = IRLSettings(
        hidden=(16,), updates_per_round=300, ranking_weight=weight, grad_penalty=0.0
    )
    cost = CostNet.for_data(flat.obs, flat.actions, settings.hidden)
    stats = _train_against_standard_normal(cost, settings, flat, flat, rng, judged=[train])
    with torch.no_grad():
        totals = cost(torch.as_tensor(fresh.obs), torch.as_tensor(fresh.actions)).sum(1).numpy()
    right = (totals[~fresh.accepted][None, :] > totals[fresh.accepted][:, None]).mean()
    if weight:
        assert stats.ranking_accuracy > 0.75  # the mean over all updates, the first ones too
        assert right > 0.9
    else:
        assert np.isnan(stats.ranking_accuracy)
        assert right < 0.8


def test_ranking_pairs_stay_within_their_batch():
    """Pairs are drawn inside one batch: with a cost equal to the first coordinate, batch A
    (accepted at 0, rejected at 1) and batch B (accepted at 10, rejected at 11) rank right
    within each, while an accepted candidate of B against a rejected one of A would not."""
    steps = 5

    def batch(accepted_at: float, rejected_at: float) -> JudgedBatch:
        obs = np.zeros((4, steps, 2), dtype=np.float32)
        obs[:2, :, 0], obs[2:, :, 0] = accepted_at, rejected_at
        return JudgedBatch(obs, np.zeros((4, steps, 1), np.float32), np.array([1, 1, 0, 0], bool))

    loss, right = ranking_loss(
        lambda obs, actions: obs[..., 0],
        [batch(0.0, 1.0), batch(10.0, 11.0)],
        200,
        np.random.default_rng(0),
    )
    assert right == 1.0
    assert loss.item() == pytest.approx(math.log1p(math.exp(-steps)), rel=1e-6)


def test_ranking_weight_zero_changes_nothing():
    """At weight 0 the judged batches are not read: the same updates, the same draws."""
    rng = np.random.default_rng(0)
    judged = _ranked_by_first_coordinate(rng)
    flat = _pairs_of(judged)
    settings = IRLSettings(hidden=(8,), updates_per_round=20)
    results = []
    for given in ([judged], ()):
        torch.manual_seed(0)
        cost = CostNet.for_data(flat.obs, flat.actions, settings.hidden)
        draws = np.random.default_rng(1)
        _train_against_standard_normal(cost, settings, flat, flat, draws, judged=given)
        results.append(([p.detach().clone() for p in cost.parameters()], draws.random()))
    (with_judged, next_a), (without, next_b) = results
    assert next_a == next_b
    assert all(torch.equal(a, b) for a, b in zip(with_judged, without, strict=True))


def test_ranking_settings_are_checked():
    with pytest.raises(ValueError, match="ranking_weight"):
        IRLSettings(ranking_weight=-1)
    with pytest.raises(ValueError, match="ranking_pairs"):
        IRLSettings(ranking_pairs=0)
    with pytest.raises(ValueError, match="bool"):
        JudgedBatch(np.zeros((2, 3, 1)), np.zeros((2, 3, 1)), np.array([1, 0]))
    with pytest.raises(ValueError, match="both an accepted and a rejected"):
        everyone = JudgedBatch(np.zeros((2, 3, 1)), np.zeros((2, 3, 1)), np.ones(2, bool))
        ranking_loss(lambda o, a: o[..., 0], [everyone], 4, np.random.default_rng(0))
