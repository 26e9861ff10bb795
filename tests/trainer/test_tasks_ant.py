"""The ant-direction task: costs in closed form, the velocity's place in a real observation,
the demonstrator's choice of direction, a hidden-reward env that never ends early, and
shipped demos that hold all four directions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.trainer.smoke import assert_draws, smoke_transfer
from trainer.experts import load_demos, shipped_dir
from trainer.tasks import all_tasks, get_task
from trainer.tasks.ant import DIRECTIONS, VX, VY, Z

NAME = "ant-direction"
OBS_DIM, ACT_DIM = 27, 8


def _arrays(vx: float, vy: float, action: float = 0.5, *, z: float = 0.6, n: int = 3):
    obs = np.zeros((n, OBS_DIM), dtype=np.float32)
    obs[:, Z], obs[:, VX], obs[:, VY] = z, vx, vy
    return obs, np.full((n, ACT_DIM), action, dtype=np.float32)


@pytest.fixture(scope="module")
def task():
    return get_task(NAME)


def test_registered(task):
    assert NAME in [t.name for t in all_tasks(transfer_only=True)]
    assert task.horizon * task.dt == pytest.approx(15.0)
    assert len(task.mode_costs) == 4 and task.oracle_mode == 1


def test_costs_in_closed_form(task):
    ctrl, healthy = 0.1 * ACT_DIM * 0.25, 1.0
    diagonal = _arrays(3.0, 4.0)
    np.testing.assert_allclose(task.basic_cost(*diagonal), -5.0 - healthy + ctrl, rtol=1e-6)
    np.testing.assert_allclose(task.target_cost(*diagonal), -9.0 - healthy + ctrl, rtol=1e-6)
    # A flipped ant (torso below 0.2 m) loses the healthy term in every cost alike.
    flipped = _arrays(3.0, 4.0, z=0.1)
    np.testing.assert_allclose(task.basic_cost(*flipped), -5.0 + ctrl, rtol=1e-6)
    # c_h = -v_y: the further along +y the better; standing still is judged as running
    # sideways (the first version's c_h = |v_xy| - v_y rated it as good as running +y).
    rng = np.random.default_rng(0)
    for vx, vy in rng.normal(0, 2, (20, 2)):
        np.testing.assert_allclose(task.hidden_cost(*_arrays(vx, vy, 0.7)), -vy, atol=1e-5)
    still, sideways = task.hidden_cost(*_arrays(0.0, 0.0)), task.hidden_cost(*_arrays(2.5, 0.0))
    forward = task.hidden_cost(*_arrays(0.0, 2.5))
    assert (forward < still).all() and (forward < sideways).all()
    np.testing.assert_allclose(still, sideways, atol=1e-6)
    # Each mode's cost is c_b - v . u_k: it prefers its own direction, and is c_b less the
    # speed along it; the +y mode's is c_tar itself (its expert is the oracle).
    for k, cost in enumerate(task.mode_costs):
        own = cost(*_arrays(*(2 * DIRECTIONS[k])))
        for j in range(4):
            if j != k:
                assert (own < cost(*_arrays(*(2 * DIRECTIONS[j])))).all()
        np.testing.assert_allclose(own, task.basic_cost(*_arrays(*(2 * DIRECTIONS[k]))) - 2.0)
    for vx, vy in rng.normal(0, 2, (20, 2)):
        arrays = _arrays(vx, vy, 0.7)
        np.testing.assert_allclose(task.mode_costs[1](*arrays), task.target_cost(*arrays))
    by_direction = [task.target_cost(*_arrays(*(2 * u))) for u in DIRECTIONS]
    assert all((by_direction[1] < c).all() for k, c in enumerate(by_direction) if k != 1)


def test_observation_holds_the_world_frame_planar_velocity(task):
    env = task.make_env()
    try:
        env.reset(seed=0)
        inner = env.unwrapped
        qpos, qvel = inner.data.qpos.copy(), inner.data.qvel.copy()
        qvel[:2] = (0.7, -1.3)
        inner.set_state(qpos, qvel)
        obs = inner._get_obs()
        assert obs.shape == (OBS_DIM,)
        assert obs[VX] == pytest.approx(0.7) and obs[VY] == pytest.approx(-1.3)
        assert obs[Z] == pytest.approx(qpos[2])
        obs, *_ = env.step(np.zeros(ACT_DIM))
        np.testing.assert_allclose(obs[[VX, VY]], inner.data.qvel[:2])
    finally:
        env.close()


def test_demo_mode_is_the_nearest_axis_of_the_drift(task):
    def mode(vx, vy):
        return task.demo_mode(_arrays(vx, vy, n=1)[0][0])

    assert [mode(1, 0.2), mode(-0.2, 1), mode(-1, -0.2), mode(0.2, -1)] == [0, 1, 2, 3]
    assert [mode(1, 0.9), mode(-1, 0.9), mode(-1, -0.9), mode(0.9, -1)] == [0, 2, 2, 3]
    # The reset noise spreads the starts over all four directions, about evenly.
    env = task.make_env()
    modes = np.bincount([task.demo_mode(env.reset(seed=s)[0]) for s in range(200)], minlength=4)
    env.close()
    assert (modes > 30).all(), modes


def test_env_never_ends_early_and_hides_the_reward(task):
    env = task.make_env()
    env.reset(seed=0)
    inner = env.unwrapped
    # Turn the ant upside down: unhealthy from the first step on, yet the episode goes on.
    qpos = inner.data.qpos.copy()
    qpos[3:7] = (0.0, 1.0, 0.0, 0.0)
    inner.set_state(qpos, inner.data.qvel.copy())
    steps, truncated = 0, False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == 0.0 and info == {} and not terminated
        steps += 1
    assert steps == task.horizon
    env.close()
    expert = task.expert_env()
    expert.reset(seed=0)
    inner = expert.unwrapped
    qpos = inner.data.qpos.copy()
    qpos[2] = 1.5  # above the healthy range (0.2, 1.0), still so a step later: it ends
    inner.set_state(qpos, inner.data.qvel.copy())
    _, reward, terminated, _, info = expert.step(np.zeros(ACT_DIM))
    assert terminated and reward == 0.0 and info == {}
    expert.close()


@pytest.fixture(scope="module")
def shipped(task):
    folder = shipped_dir(task)
    if not (folder / "demos.npz").exists():
        pytest.skip("ant-direction demos not shipped")
    return load_demos(folder / "demos.npz"), json.loads((folder / "experts.json").read_text())


def test_shipped_demos_hold_all_four_directions(task, shipped):
    demos, report = shipped
    assert len(demos) == report["n_demos"]
    assert all(d.length == task.horizon for d in demos)
    modes = np.array(report["demo_modes"])
    assert np.bincount(modes, minlength=4).tolist() == [len(demos) // 4] * 4
    assert modes.tolist() == [task.demo_mode(d.obs[0]) for d in demos]
    # Most move the way their mode says (all 20 shipped ones within 45 degrees at noise 0.15;
    # 17 at the earlier 0.3, which slowed some down and turned a few), and every direction
    # is there.
    v = np.array([d.obs[:-1][:, [VX, VY]].mean(axis=0) for d in demos])
    along = np.einsum("ij,ij->i", v, DIRECTIONS[modes])
    aligned = along > np.linalg.norm(v, axis=1) * np.cos(np.pi / 4)
    assert aligned.sum() >= 0.75 * len(demos)
    for k in range(4):
        assert (aligned & (modes == k)).sum() >= 3 and along[modes == k].mean() > 0.3
    # The basic expert (a quarter of it runs along +y) is far from the oracle on c_tar, next
    # to the standard errors of the two means (100 evaluation rollouts each).
    gap = report["basic_target_cost"] - report["oracle_target_cost"]
    stderr = np.hypot(report["basic_target_cost_std"], report["oracle_target_cost_std"]) / 10
    assert gap > 5 * stderr


def test_renderer_draws_a_demonstration(task, shipped):
    assert_draws(task, shipped[0][0])


def test_smoke_transfer_run(factory, data_dir):
    """Two episodes of Algorithm 1 from the shipped demos, every candidate judged and stored."""
    config, stats = smoke_transfer(factory, data_dir, NAME)
    assert [s.episode for s in stats] == [1, 2]
    k, demos = (
        config.budget_settings.candidates,
        len(load_demos(shipped_dir(get_task(NAME)) / "demos.npz")),
    )
    assert config.policy.judged_demos  # episode 1 judges B_0 beside its K candidates
    for s, batch in zip(stats, (k + demos, k), strict=True):
        assert s.accepted + s.rejected == s.candidates == batch
        assert s.rejected <= s.candidates // 2
        assert np.isfinite(s.evaluation.target_cost)
