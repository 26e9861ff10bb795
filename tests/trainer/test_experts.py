"""Shipped experts: re-recording demonstrations without training, and a mode whose expert is
the oracle."""

from __future__ import annotations

import dataclasses
import shutil

import torch

from trainer.experts import load_demos, make_shipped, shipped_dir
from trainer.tasks import get_task


def test_reuse_oracle_records_demos_again_without_training(tmp_path):
    task = dataclasses.replace(get_task("mountaincar-two-peaks"), oracle_mode=1)
    out = tmp_path / "shipped"
    shutil.copytree(shipped_dir(task), out)
    oracle_bytes = (out / "oracle.zip").read_bytes()
    report = make_shipped(
        task, seed=3, n_demos=4, out=out, reuse_experts=True, reuse_oracle=True, eval_episodes=4
    )
    assert (out / "oracle.zip").read_bytes() == oracle_bytes  # kept, not trained again
    assert len(load_demos(out / "demos.npz")) == 4
    assert sorted(set(report.demo_modes)) == [0, 1]
    # Mode 1's expert is the oracle: the same network, and the oracle's curve.
    from stable_baselines3 import PPO

    oracle = PPO.load(out / "oracle.zip", device="cpu").policy.state_dict()
    expert = PPO.load(out / "expert_1.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(oracle[k], expert[k]) for k in oracle)
    assert report.mode_curves[1] == report.oracle_curve
