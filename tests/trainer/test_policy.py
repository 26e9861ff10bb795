"""The learned-reward PPO: value warm-up leaves the actor alone; fixed noise stays fixed."""

from __future__ import annotations

import numpy as np
import torch

from trainer.experts import load_demos, shipped_dir
from trainer.irl import IRLSettings
from trainer.policy import PolicySettings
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
