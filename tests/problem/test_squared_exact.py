"""The exact squared-distance assignment above the dense size: coarse to fine, the
affine-envelope search of improving pairs, the warm start from any target duals; each
against scipy's `linear_sum_assignment` on every pair, or a brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from eospp.problem import assignment, envelope
from eospp.problem.assignment import assign_targets
from eospp.problem.matching import _graph_from_pairs, _min_sum_sparse

CASES = settings(max_examples=30, derandomize=True, deadline=None, database=None)


def _optimum(positions: np.ndarray, targets: np.ndarray) -> float:
    cost = cdist(positions, targets, "sqeuclidean")
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum())


def _squared_sum(positions: np.ndarray, targets: np.ndarray, a: np.ndarray) -> float:
    d = positions - targets[a]
    return float(np.einsum("ij,ij->", d, d))


@pytest.fixture
def small_levels(monkeypatch):
    """Coarse to fine from a few dozen UAVs on: every level of the sparse path runs."""
    monkeypatch.setattr(assignment, "COARSEST", 6)


@CASES
@given(n=st.integers(8, 120), extra=st.sampled_from([0, 0, 3, 40]),
       dims=st.sampled_from([2, 3]), layout=st.sampled_from(["uniform", "ties", "apart"]),
       seed=st.integers(0, 2**32 - 1))
def test_the_sparse_squared_assignment_has_the_dense_optimum(n, extra, dims, layout, seed):
    """Random layouts, square (K = N) and with spare targets, 2D and 3D; "ties": integer
    points on a small lattice (many equal costs and repeated points), "apart": the targets
    far off and spread wider (every UAV's nearest targets are the same few)."""
    rng = np.random.default_rng(seed)
    if layout == "ties":
        positions = rng.integers(0, 4, (n, dims)).astype(float)
        targets = rng.integers(0, 5, (n + extra, dims)).astype(float)
    else:
        positions = rng.uniform(0.0, 10.0, (n, dims))
        targets = rng.uniform(0.0, 10.0, (n + extra, dims))
        if layout == "apart":
            targets = 3.0 * targets + 60.0
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(assignment, "COARSEST", 6)
        a = assign_targets(positions, targets, squared=True, dense_up_to=0)
    assert len(np.unique(a)) == n and a.min() >= 0 and a.max() < n + extra
    assert _squared_sum(positions, targets, a) == pytest.approx(
        _optimum(positions, targets), rel=1e-9, abs=1e-9)


def test_the_completion_makes_up_candidates_that_admit_no_full_matching(small_levels,
                                                                         monkeypatch):
    """One candidate a side cannot match a cluster that every UAV sees alike: the
    completion pairs are added (counted here), and the result is still the optimum."""
    calls = []
    completion = assignment._completion

    def counted(*args, **kwargs):
        calls.append(1)
        return completion(*args, **kwargs)

    monkeypatch.setattr(assignment, "_completion", counted)
    monkeypatch.setattr(assignment, "DUAL_PAIRS", 1)
    rng = np.random.default_rng(3)
    positions = rng.normal(0.0, 0.5, (200, 2))
    targets = np.column_stack([np.cos(np.arange(230)), np.sin(np.arange(230))]) * 40.0
    a = assign_targets(positions, targets, squared=True, dense_up_to=0)
    assert calls
    assert _squared_sum(positions, targets, a) == pytest.approx(_optimum(positions, targets),
                                                                rel=1e-12)


def test_the_rounds_add_improving_pairs_until_none_is_left(small_levels, monkeypatch):
    """Candidates named by a useless estimate (every dual 0: each UAV's nearest target,
    on a grid expanding into a rotated one) miss the optimum; the rounds of improving pairs
    reach it, and the duals returned certify it: no pair has a negative reduced cost."""
    from eospp.scenario import Formation

    monkeypatch.setattr(assignment, "_c_transform",
                        lambda tree, points, duals, at: np.zeros(len(at)))
    solves = []
    solve = assignment._min_sum_sparse

    def counted(graph, *args, **kwargs):
        solves.append(len(graph.indptr) - 1)
        return solve(graph, *args, **kwargs)

    monkeypatch.setattr(assignment, "_min_sum_sparse", counted)
    start = Formation("grid", center=(0.0, 0.0), rows=12, cols=25, spacing=2.0).positions()
    targets = Formation("grid", center=(0.0, 0.0), rows=12, cols=25, spacing=4.0,
                        rotation=30.0).positions()
    a, u, v = assignment._min_squared_sum(start, targets)
    assert solves.count(len(start)) >= 2  # the candidates' solve, then a round's
    cost = cdist(start, targets, "sqeuclidean")
    assert _squared_sum(start, targets, a) == pytest.approx(_optimum(start, targets),
                                                            rel=1e-12)
    reduced = cost - u[:, None] - v[None, :]
    assert reduced.min() >= -1e-9 * cost.max()
    assert np.abs(reduced[np.arange(len(start)), a]).max() <= 1e-9 * cost.max()


@CASES
@given(n=st.integers(2, 60), extra=st.integers(0, 6), density=st.floats(0.05, 0.6),
       scale=st.floats(0.0, 1000.0), seed=st.integers(0, 2**32 - 1))
def test_the_sparse_solver_from_any_target_duals_has_the_optimum(n, extra, density, scale,
                                                                  seed):
    """Random sparse graphs that admit a full matching (a random one among their pairs):
    the least sum over the pairs, from scratch and, on square ones, from random target
    duals of either sign (the coarse estimate's start), equals scipy's on the matrix with
    the missing pairs forbidden."""
    rng = np.random.default_rng(seed)
    m = n + extra
    keep = rng.random((n, m)) < density
    keep[np.arange(n), rng.permutation(m)[:n]] = True
    rows, cols = np.nonzero(keep)
    cost = rng.integers(0, 20, (n, m)).astype(float)  # small integers: many ties

    graph = _graph_from_pairs(rows, cols, n, m, lambda i, j: cost[i, j])
    dense = np.where(keep, cost, np.inf)
    r, c = linear_sum_assignment(dense)
    optimum = dense[r, c].sum()
    cold = _min_sum_sparse(graph)
    assert cost[np.arange(n), cold].sum() == optimum
    if m == n:
        duals = rng.uniform(-scale, scale, m)
        warm = _min_sum_sparse(graph, warm=(np.zeros(n), duals, np.full(n, -1)))
        assert len(np.unique(warm)) == n and keep[np.arange(n), warm].all()
        assert cost[np.arange(n), warm].sum() == optimum


@CASES
@given(m=st.integers(1, 300), q=st.integers(1, 40), k=st.integers(1, 12),
       dims=st.sampled_from([2, 3]), offset=st.floats(-500.0, 500.0),
       spread=st.floats(0.0, 200.0), limited=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_the_envelope_search_finds_what_every_pair_finds(m, q, k, dims, offset, spread,
                                                         limited, seed):
    """The k least |x_j - a|² - duals_j (below a limit) are those of a full scan, in
    order: the same values (indices may differ only between equal values)."""
    rng = np.random.default_rng(seed)
    points = offset + rng.uniform(-50.0, 50.0, (m, dims))
    points[rng.random(m) < 0.2] = points[0]  # repeated points: equal values
    duals = rng.uniform(-spread, spread, m) ** 2 * np.sign(rng.normal(size=m))
    queries = offset + rng.uniform(-80.0, 80.0, (q, dims))
    value = cdist(queries, points, "sqeuclidean") - duals[None, :]
    limit = np.quantile(value, 0.1, axis=1) + 1e-3 if limited else None
    found = envelope.least_squared(envelope.build(points), duals, queries, k, limit)
    kk = min(k, m)
    for row in range(q):
        every = np.sort(value[row])[:kk]
        if limit is not None:
            every = every[every < limit[row]]
        got = found[row][found[row] >= 0]
        assert len(got) == len(every)
        assert np.allclose(value[row, got], every, rtol=0.0, atol=1e-7)
        assert np.all(found[row][len(got):] == -1)


def test_the_spread_subset_is_distinct_and_covers_the_space() -> None:
    """`_spread`: `count` distinct indices, in every quarter of a grid."""
    grid = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), axis=-1).reshape(-1, 2)
    picked = assignment._spread(grid, 400)
    assert len(np.unique(picked)) == 400
    quarter = (grid[picked] >= 20.0).astype(int) @ np.array([1, 2])
    assert np.bincount(quarter, minlength=4).min() >= 80
