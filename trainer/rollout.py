"""Sampling fixed-horizon trajectories from a policy, many environments in lockstep."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from trainer.tasks import Task, physical_state
from trainer.types import Trajectory

ActFn = Callable[[np.ndarray], np.ndarray]
"""Maps a batch of observations ``(n, obs_dim)`` to actions ``(n, act_dim)``."""


def rollout(
    task: Task,
    act: ActFn | list[ActFn],
    n: int,
    rng: np.random.Generator,
    *,
    seeds: Sequence[int] | None = None,
) -> list[Trajectory]:
    """Sample ``n`` trajectories of ``task.horizon`` steps.

    Args:
        task: the task whose environment to run.
        act: one action function for all, or one per trajectory (a mix of experts).
        n: number of trajectories.
        rng: seeds each environment's reset.
        seeds: the resets' seeds instead (``n`` of them; ``rng`` is then not drawn from).

    Returns:
        Trajectories with true basic and target costs filled in (for evaluation only).
    """
    acts = act if isinstance(act, list) else [act] * n
    if len(acts) != n:
        raise ValueError(f"got {len(acts)} action functions for {n} trajectories")
    if seeds is None:
        seeds = [int(rng.integers(2**31)) for _ in range(n)]
    elif len(seeds) != n:
        raise ValueError(f"got {len(seeds)} reset seeds for {n} trajectories")
    envs = [task.make_env() for _ in range(n)]
    obs = np.stack([env.reset(seed=int(seed))[0] for env, seed in zip(envs, seeds, strict=True)])
    states = [physical_state(env) for env in envs]
    all_obs, all_act = [obs], []
    qpos, qvel = [np.stack([s[0] for s in states])], [np.stack([s[1] for s in states])]
    low, high = envs[0].action_space.low, envs[0].action_space.high
    groups = _group_by_function(acts)
    for _ in range(task.horizon):
        action = np.empty((n, low.shape[0]), dtype=np.float64)
        for fn, idx in groups:
            action[idx] = fn(obs[idx])
        action = np.clip(action, low, high)
        obs = np.stack([env.step(a)[0] for env, a in zip(envs, action, strict=True)])
        states = [physical_state(env) for env in envs]
        all_obs.append(obs)
        all_act.append(action)
        qpos.append(np.stack([s[0] for s in states]))
        qvel.append(np.stack([s[1] for s in states]))
    for env in envs:
        env.close()
    obs_t = np.stack(all_obs, axis=1).astype(np.float32)  # (n, T+1, d)
    act_t = np.stack(all_act, axis=1).astype(np.float32)  # (n, T, k)
    qpos_t, qvel_t = np.stack(qpos, axis=1), np.stack(qvel, axis=1)
    return [
        trajectory_from_arrays(task, obs_t[i], act_t[i], qpos_t[i], qvel_t[i]) for i in range(n)
    ]


def trajectory_from_arrays(
    task: Task, obs: np.ndarray, actions: np.ndarray, qpos: np.ndarray, qvel: np.ndarray
) -> Trajectory:
    """Build a trajectory and compute its true per-step costs on ``(s_t, a_t)``."""
    return Trajectory(
        obs=obs,
        actions=actions,
        qpos=qpos,
        qvel=qvel,
        basic_costs=task.basic_cost(obs[:-1], actions).astype(np.float64),
        target_costs=task.target_cost(obs[:-1], actions).astype(np.float64),
    )


def follows_mean(policy, trajectory: Trajectory, low: np.ndarray, high: np.ndarray) -> bool:
    """Whether every action of ``trajectory`` is the SB3 ``policy``'s deterministic action,
    clipped to the box ``[low, high]``: a noiseless rollout of it."""
    import torch

    with torch.no_grad():
        obs = torch.as_tensor(trajectory.obs[:-1], dtype=torch.float32)
        mean = policy._predict(obs, deterministic=True).cpu().numpy()
    return bool(np.allclose(np.clip(mean, low, high), trajectory.actions, atol=1e-5))


def _group_by_function(acts: list[ActFn]) -> list[tuple[ActFn, np.ndarray]]:
    groups: dict[int, tuple[ActFn, list[int]]] = {}
    for i, fn in enumerate(acts):
        groups.setdefault(id(fn), (fn, []))[1].append(i)
    return [(fn, np.array(idx)) for fn, idx in groups.values()]


def mirrored_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The layout of ``n`` trajectories in mirrored pairs: trajectory ``j + n // 2`` shares
    the draw of ``j`` (its reset seed, its exploration matrix negated); an odd last one has a
    draw of its own.

    Returns:
        ``source (n,)``: the index of each trajectory's draw, among ``n - n // 2`` draws;
        ``sign (n,)``: +1, or -1 for the second half of the pairs.
    """
    half = n // 2
    source = np.concatenate([np.arange(half), np.arange(half), np.arange(half, n - half)])
    sign = np.concatenate([np.ones(half), -np.ones(half), np.ones(n - 2 * half)])
    return source, sign


def noisy_for_first(noisy: ActFn, mean: ActFn, steps: int) -> ActFn:
    """An action function that is ``noisy`` for its first ``steps`` calls and ``mean`` after:
    in ``rollout``, which calls it once per time step, the first ``steps`` actions explore
    and the rest follow the deterministic policy."""
    calls = 0

    def act(obs: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        return (noisy if calls <= steps else mean)(obs)

    return act


def sb3_actor(
    policy, *, deterministic: bool, batch: int | None = None, mirrored: bool = False
) -> ActFn:
    """Action function of an SB3 policy (raw actions; ``rollout`` clips them).

    With gSDE and ``batch``, each of the ``batch`` trajectories gets its own exploration
    matrix, drawn now and kept for the whole trajectory; ``mirrored`` lays them out in
    ``mirrored_pairs``.
    """
    import torch

    if not deterministic and batch and getattr(policy, "use_sde", False):
        policy.reset_noise(batch)
        if mirrored:
            source, sign = mirrored_pairs(batch)
            matrices = policy.action_dist.exploration_matrices
            policy.action_dist.exploration_matrices = matrices[source] * torch.as_tensor(
                sign, dtype=matrices.dtype
            ).view(-1, 1, 1)
    elif mirrored:
        raise ValueError("mirrored candidates need a stochastic gSDE policy and a batch size")

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            tensor = torch.as_tensor(obs, dtype=torch.float32)
            return policy._predict(tensor, deterministic=deterministic).cpu().numpy()

    return act
