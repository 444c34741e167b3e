"""The broad phases (k-d tree pair lists) find exactly the pairs a brute-force check of
every pair finds, so a large swarm is judged as a small one would be."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from eospp.geometry.distance import min_distance_over_step
from eospp.world.loop import DENSE_CHECK_UP_TO, executed_separations

CASES = settings(max_examples=40, derandomize=True, deadline=None, database=None)


def _brute_force(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(N,) each UAV's least swept distance to any other, every pair examined."""
    n = len(start)
    i, j = np.triu_indices(n, k=1)
    rel0 = start[i] - start[j]
    d = min_distance_over_step(rel0, (end[i] - end[j]) - rel0)
    out = np.full(n, np.inf)
    np.minimum.at(out, i, d)
    np.minimum.at(out, j, d)
    return out


@CASES
@given(n=st.integers(DENSE_CHECK_UP_TO + 1, 220), dims=st.sampled_from([2, 3]),
       side=st.floats(5.0, 60.0), step=st.floats(0.0, 3.0), seed=st.integers(0, 2**32 - 1))
def test_the_world_check_finds_every_pair_within_its_horizon(n, dims, side, step, seed):
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, side, (n, dims))
    end = start + rng.uniform(-step, step, (n, dims))
    horizon = 3.0
    fast, brute = executed_separations(start, end, horizon), _brute_force(start, end)
    near = brute <= horizon  # what safety depends on: every pair within the horizon
    assert np.array_equal(fast[near], brute[near])
    assert np.all(fast[~near] > horizon)


@CASES
@given(n=st.integers(2, 150), k=st.integers(1, 20), dims=st.sampled_from([2, 3]),
       side=st.floats(4.0, 40.0), seed=st.integers(0, 2**32 - 1))
def test_the_filling_finds_a_target_too_close_as_every_pair_does(n, k, dims, side, seed):
    from eospp.planners.filling import _Others
    from eospp.problem.step import StepProblem

    rng = np.random.default_rng(seed)
    targets = rng.uniform(0.0, side, (n, dims))
    pb = StepProblem.build(targets + 2.0 * side, targets,
                           speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
                           bounds=np.array([[-side, 4.0 * side]] * dims))
    members = rng.choice(n, size=min(k, n - 1), replace=False)
    taken = rng.uniform(0.0, side, (int(rng.integers(0, 5)), dims))
    others = _Others(pb, members, taken)
    tries = rng.uniform(0.0, side, (k, dims))
    every = np.vstack([np.delete(targets, members, axis=0), taken])
    brute = bool(len(every)) and bool(
        np.linalg.norm(tries[:, None] - every[None], axis=2).min() < others.gap)
    assert others.too_close(tries) == brute
