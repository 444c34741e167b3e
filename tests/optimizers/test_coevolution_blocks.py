"""A colour class scored in blocks (`LOCAL_BLOCK` UAVs a call) gives the coevolution the
same result bit for bit as one call over the whole class."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.bench.common import scale_problem
from eospp.optimizers import coevolution
from eospp.optimizers.budget import Budget
from eospp.optimizers.coevolution import CoevolutionOptimizer
from eospp.planners.stages.search import Search

COEVOLUTION = Search().coevolution  # the default planner's settings above es_up_to


def _solve(pb, priority):
    return CoevolutionOptimizer(COEVOLUTION).minimize(
        pb, Budget(generations=3), np.random.default_rng(7), priority=priority)


@pytest.mark.parametrize("block", [1, 5, 64])
def test_blocks_of_a_colour_class_give_the_whole_class_result(monkeypatch, block):
    pb = scale_problem(400)
    priority = np.random.default_rng(1).uniform(0.0, 50.0, pb.size)
    monkeypatch.setattr(coevolution, "LOCAL_BLOCK", 10**9)
    whole = _solve(pb, priority)
    monkeypatch.setattr(coevolution, "LOCAL_BLOCK", block)
    blocks = _solve(pb, priority)
    assert whole.nit == blocks.nit == 3 and max(len(c) for c in coevolution._Step(
        pb, COEVOLUTION, None, None, priority).classes) > block
    assert np.array_equal(whole.levels, blocks.levels)
    assert np.array_equal(whole.headings, blocks.headings)
    assert whole.fun == blocks.fun and whole.violation == blocks.violation
