"""Selection rules of Algorithm 1: at most half rejected, beta put-back, aggregation."""

from __future__ import annotations

import numpy as np
import pytest

from trainer.store import majority
from trainer.transfer import select
from trainer.types import Verdict

A, R = Verdict.ACCEPT, Verdict.REJECT


def test_selected_set_is_accepted_plus_put_back():
    verdicts = [A, R, A, R, R, A, A, R, A, A]
    sel = select(verdicts, beta=0.5, rng=np.random.default_rng(0))
    assert sel.accepted == (0, 2, 5, 6, 8, 9)
    assert sel.rejected == (1, 3, 4, 7)
    assert len(sel.put_back) == 2 and set(sel.put_back) <= set(sel.rejected)
    assert sel.members == tuple(sorted(sel.accepted + sel.put_back))
    assert sel.rejection_rate(10) == pytest.approx(0.4)


@pytest.mark.parametrize(("beta", "expected"), [(0.0, 0), (0.2, 1), (1.0, 5)])
def test_put_back_count_is_beta_times_rejected(beta, expected):
    verdicts = [R] * 5 + [A] * 5
    assert len(select(verdicts, beta=beta, rng=np.random.default_rng(1)).put_back) == expected


def test_put_back_is_random_but_seeded():
    verdicts = [R] * 20 + [A] * 20
    draws = {select(verdicts, beta=0.25, rng=np.random.default_rng(s)).put_back for s in range(6)}
    assert len(draws) > 1
    same = [select(verdicts, beta=0.25, rng=np.random.default_rng(3)).put_back for _ in range(2)]
    assert same[0] == same[1]


def test_more_than_half_rejected_is_refused():
    with pytest.raises(ValueError, match="at most 2"):
        select([R, R, R, A, A], beta=0.2, rng=np.random.default_rng(0))


def test_skipped_candidates_are_left_out():
    sel = select([A, None, R, None], beta=1.0, rng=np.random.default_rng(0))
    assert sel.skipped == (1, 3)
    assert sel.members == (0, 2)


def test_majority_tie_rejects_none_skips():
    assert majority({}) is None
    assert majority({1: A, 2: A, 3: R}) is A
    assert majority({1: A, 2: R}) is R
