"""Fixtures of the trainer tests that drive the benchmark scripts."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.trainer.smoke import load_benchmark


@pytest.fixture(scope="module")
def paper():
    """``benchmarks/paper.py`` as a module."""
    return load_benchmark("paper")


@pytest.fixture
def run_paper(paper, monkeypatch):
    """``run_paper(figures, *argv)``: ``paper.py *argv`` with its figures written under
    ``figures`` (tiny budgets: the caller's flags)."""

    def run(figures: Path, *argv: str) -> None:
        monkeypatch.setattr(paper, "FIGURES", figures)
        monkeypatch.setattr(sys, "argv", ["paper.py", *argv])
        paper.main()

    return run
