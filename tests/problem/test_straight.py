"""Synchronised straight lines: the broad phase finds every pair a check of all pairs
finds, and a UAV judged to need no search keeps its separation on its line."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from eospp.geometry.distance import min_distance_over_step
from eospp.problem.straight import needs_search, synchronised_separations

CASES = settings(max_examples=40, derandomize=True, deadline=None, database=None)


def _every_pair(start, targets):
    n = len(start)
    i, j = np.triu_indices(n, k=1)
    move = targets - start
    d = min_distance_over_step(start[i] - start[j], move[i] - move[j])
    out = np.full(n, np.inf)
    np.minimum.at(out, i, d)
    np.minimum.at(out, j, d)
    return out


@CASES
@given(n=st.integers(2, 120), dims=st.sampled_from([2, 3]), side=st.floats(5.0, 80.0),
       way=st.floats(0.0, 60.0), radius=st.floats(0.5, 4.0), seed=st.integers(0, 2**32 - 1))
def test_the_broad_phase_finds_every_pair_within_the_radius(n, dims, side, way, radius,
                                                              seed):
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, side, (n, dims))
    targets = start + rng.uniform(-way, way, (n, dims))
    fast, brute = synchronised_separations(start, targets, radius), _every_pair(start, targets)
    near = brute <= radius
    assert np.array_equal(fast[near], brute[near])
    assert np.all(fast[~near] > radius)



@CASES
@given(n=st.integers(2, 120), dims=st.sampled_from([2, 3]), side=st.floats(5.0, 80.0),
       way=st.floats(0.0, 6.0), common=st.floats(0.0, 300.0), radius=st.floats(0.5, 4.0),
       seed=st.integers(0, 2**32 - 1))
def test_a_swarm_that_moves_as_a_block_has_every_pair_found_in_its_own_frame(
        n, dims, side, way, common, radius, seed):
    # the broad phase slices the transition in the frame of the swarm's common motion:
    # a block flown `common` m while it changes shape by up to `way` m still has every
    # pair that comes within the radius, with the distance a check of all pairs gives
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, side, (n, dims))
    heading = rng.normal(size=dims)
    shift = common * heading / max(float(np.linalg.norm(heading)), 1e-12)
    targets = start + shift + rng.uniform(-way, way, (n, dims))
    fast, brute = synchronised_separations(start, targets, radius), _every_pair(start, targets)
    near = brute <= radius
    assert np.array_equal(fast[near], brute[near])
    assert np.all(fast[~near] > radius)

@CASES
@given(n=st.integers(2, 80), seed=st.integers(0, 2**32 - 1))
def test_uavs_needing_no_search_keep_their_separation_when_flown(n, seed):
    """Flown in 400 small synchronised steps (the swept check of each), every UAV the
    layer passes keeps d from every other UAV, and from the obstacle."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, 40.0, (n, 2))
    targets = rng.uniform(0.0, 40.0, (n, 2))
    d, centre, keep = 1.5, np.array([[20.0, 20.0]]), np.array([3.0])
    free = ~needs_search(start, targets, d, centre, keep)
    path = start[None] + np.linspace(0.0, 1.0, 401)[:, None, None] * (targets - start)[None]
    for a, b in itertools.pairwise(path):
        rel0 = a[:, None] - a[None]
        gap = min_distance_over_step(rel0, (b[:, None] - b[None]) - rel0)
        np.fill_diagonal(gap, np.inf)
        assert np.all(gap[free] >= d - 1e-9)
        to_obstacle = min_distance_over_step(a - centre, b - a)
        assert np.all(to_obstacle[free] >= keep[0] - 1e-9)
