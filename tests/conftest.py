"""Shared fixtures: a fresh store in a temporary folder per test, torch on one thread."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture
def data_dir(tmp_path):
    path = tmp_path / "data"
    path.mkdir()
    return path


@pytest.fixture
def factory(data_dir):
    from trainer.run import open_store

    return open_store(data_dir)
