"""Target assignment: optimal rules on small cases (brute force), the sparse path at size,
valid permutations on adversarial layouts, swaps that never oscillate."""

from __future__ import annotations

import itertools
import tracemalloc

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from eospp.problem.assignment import (
    AssignmentRule,
    assign,
    assign_bottleneck,
    assign_targets,
    improve_by_swaps,
)


def _brute_force(cost: np.ndarray) -> list[tuple[int, ...]]:
    n, k = cost.shape
    return list(itertools.permutations(range(k), n))


def _random_case(rng: np.random.Generator, n: int, extra: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(0, 10, (n, 2)), rng.uniform(0, 10, (n + extra, 2))


def _is_permutation(a: np.ndarray, n: int, k: int) -> bool:
    return a.shape == (n,) and len(np.unique(a)) == n and a.min() >= 0 and a.max() < k


@pytest.mark.parametrize("squared", [False, True])
@pytest.mark.parametrize("sparse", [False, True])
def test_min_sum_matches_brute_force(squared: bool, sparse: bool) -> None:
    rng = np.random.default_rng(1)
    for _ in range(30):
        n = int(rng.integers(1, 7))
        pos, tgt = _random_case(rng, n, int(rng.integers(0, 2)))
        cost = cdist(pos, tgt, "sqeuclidean" if squared else "euclidean")
        best = min(cost[np.arange(n), list(p)].sum() for p in _brute_force(cost))
        a = assign_targets(pos, tgt, squared=squared, dense_up_to=0 if sparse else 2000)
        assert _is_permutation(a, n, len(tgt))
        assert cost[np.arange(n), a].sum() == pytest.approx(best, rel=1e-12)


@pytest.mark.parametrize("sparse", [False, True])
def test_bottleneck_then_min_sum_matches_brute_force(sparse: bool) -> None:
    rng = np.random.default_rng(2)
    for _ in range(30):
        n = int(rng.integers(1, 8))
        pos, tgt = _random_case(rng, n, int(rng.integers(0, 2)))
        cost = cdist(pos, tgt)
        perms = np.array(_brute_force(cost))
        costs = cost[np.arange(n), perms]  # (P, N)
        least_max = costs.max(axis=1).min()
        least_sum = costs.sum(axis=1)[costs.max(axis=1) <= least_max * (1 + 1e-9)].min()
        a = assign_bottleneck(pos, tgt, dense_up_to=0 if sparse else 2000)
        assert _is_permutation(a, n, len(tgt))
        assert cost[np.arange(n), a].max() == pytest.approx(least_max, rel=1e-9)
        assert cost[np.arange(n), a].sum() == pytest.approx(least_sum, rel=1e-12)


def test_bottleneck_accepts_a_cost_matrix() -> None:
    rng = np.random.default_rng(3)
    cost = rng.uniform(1, 5, (6, 6))
    perms = np.array(_brute_force(cost))
    a = assign_bottleneck(cost=cost)
    assert cost[np.arange(6), a].max() == cost[np.arange(6), perms].max(axis=1).min()


def test_paper_sized_assignment_is_the_dense_scipy_call() -> None:
    rng = np.random.default_rng(4)
    pos, tgt = _random_case(rng, 9, 0)
    rows, cols = linear_sum_assignment(cdist(pos, tgt))
    assert np.array_equal(assign_targets(pos, tgt), cols[np.argsort(rows)])


def test_sparse_path_equals_dense_optimum_on_a_medium_case() -> None:
    # 300 UAVs to targets near a shuffled copy of their own positions: the optimum pairs
    # each UAV with a target a few neighbours away, well inside the candidate pairs.
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 100, (300, 2))
    tgt = rng.permutation(pos + rng.normal(0, 3, pos.shape))
    for squared in (False, True):
        dense = assign_targets(pos, tgt, squared=squared)
        sparse = assign_targets(pos, tgt, squared=squared, dense_up_to=0)
        assert np.array_equal(dense, sparse)
    cost = cdist(pos, tgt)
    dense_b, sparse_b = assign_bottleneck(pos, tgt), assign_bottleneck(pos, tgt, dense_up_to=0)
    assert cost[np.arange(300), sparse_b].max() == cost[np.arange(300), dense_b].max()
    assert cost[np.arange(300), sparse_b].sum() == pytest.approx(
        cost[np.arange(300), dense_b].sum(), rel=1e-12)


@pytest.mark.parametrize("layout", ["cluster-to-far-circle", "coincident-starts", "line"])
def test_sparse_path_gives_a_permutation_on_adversarial_layouts(layout: str) -> None:
    # Every UAV's nearest targets are the same few: the candidate pairs alone admit no full
    # matching, and the completion must make one.
    rng = np.random.default_rng(6)
    n = 800
    angles = 2 * np.pi * np.arange(n + 50) / (n + 50)
    far_circle = 5000 + 2000 * np.column_stack([np.cos(angles), np.sin(angles)])
    if layout == "cluster-to-far-circle":
        pos, tgt = rng.normal(0, 1, (n, 2)), far_circle
    elif layout == "coincident-starts":
        pos, tgt = np.zeros((n, 2)), far_circle
    else:
        pos = np.column_stack([np.arange(n) * 2.0, np.zeros(n)])
        tgt = np.column_stack([np.full(n + 50, 1e4), np.arange(n + 50) * 0.01])
    for rule in ("min-sum", "squared", "bottleneck"):
        if rule == "bottleneck":
            a = assign_bottleneck(pos, tgt, dense_up_to=0)
        else:
            a = assign_targets(pos, tgt, squared=rule == "squared", dense_up_to=0)
        assert _is_permutation(a, n, len(tgt))


def test_five_thousand_uavs_without_an_n_by_n_matrix() -> None:
    side = 71  # 5,041 UAVs on a grid of spacing 2 m, to a circle 2 m apart around them
    xs = np.arange(side) * 2.0
    pos = np.column_stack([np.repeat(xs, side), np.tile(xs, side)])
    n = len(pos)
    angles = 2 * np.pi * np.arange(n) / n
    tgt = 70 + n / np.pi * np.column_stack([np.cos(angles), np.sin(angles)])
    tracemalloc.start()
    try:
        a = assign_targets(pos, tgt)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert _is_permutation(a, n, n)
    # Linear memory: about 9 kB a UAV (128 candidate pairs before dedupe, index arrays,
    # heap) where a dense float matrix would take 8 N bytes a UAV (203 MB in all).
    assert peak < 16_000 * n < n * n * 8 / 2.5


def test_rule_dispatch() -> None:
    rng = np.random.default_rng(7)
    pos, tgt = _random_case(rng, 6, 0)
    cost = cdist(pos, tgt)
    assert np.array_equal(assign(AssignmentRule.FIXED, pos, tgt), np.arange(6))
    assert np.array_equal(assign("hungarian", pos, tgt), assign_targets(pos, tgt))
    assert np.array_equal(assign("squared", pos, tgt), assign_targets(pos, tgt, squared=True))
    assert np.array_equal(assign("bottleneck", pos, tgt), assign_bottleneck(pos, tgt))
    assert np.array_equal(assign("hungarian", pos, tgt, cost), assign_targets(pos, tgt))
    assert np.array_equal(assign("squared", pos, tgt, cost),
                          assign_targets(pos, tgt, squared=True))
    with pytest.raises(ValueError, match="fixed"):
        assign("fixed", pos, tgt[:5])
    with pytest.raises(ValueError):
        assign("nearest", pos, tgt)
    with pytest.raises(ValueError, match="planner's choice"):
        assign("auto", pos, tgt)  # resolved by the world, never applied as a rule
    with pytest.raises(ValueError, match="targets cannot serve"):
        assign_targets(pos, tgt[:4])
    with pytest.raises(ValueError, match="cost must have shape"):
        assign("hungarian", pos, tgt, cost[:, :3])


def _pair_costs(pos: np.ndarray, tgt: np.ndarray, a: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos - tgt[a], axis=1)


@pytest.mark.parametrize("n", [7, 400])
def test_swaps_reach_a_fixed_point_and_never_oscillate(n: int) -> None:
    rng = np.random.default_rng(8)
    pos, tgt = _random_case(rng, n, 0)
    start = rng.permutation(n)
    for hysteresis in (0.0, 0.5):
        once = improve_by_swaps(pos, tgt, start, hysteresis=hysteresis)
        assert _is_permutation(once, n, n)
        assert np.array_equal(improve_by_swaps(pos, tgt, once, hysteresis=hysteresis), once)
        # A swap lowers the sorted-decreasing list of costs lexicographically.
        before = np.sort(_pair_costs(pos, tgt, start))[::-1]
        after = np.sort(_pair_costs(pos, tgt, once))[::-1]
        diff = np.flatnonzero(before != after)
        assert len(diff) and after[diff[0]] < before[diff[0]]


def test_a_swap_pass_told_to_stop_returns_after_a_round_and_resumes_to_the_same_point():
    # a swap pass under a deadline: stopped after each round, every call still improves, and
    # calling it again from where it stopped reaches the unstopped pass's fixed point
    rng = np.random.default_rng(8)
    pos, tgt = _random_case(rng, 400, 0)
    start = rng.permutation(400)
    whole = improve_by_swaps(pos, tgt, start)
    current, calls = start, 0
    while True:
        step = improve_by_swaps(pos, tgt, current, stop=lambda: True)  # one round
        assert _is_permutation(step, 400, 400)
        if np.array_equal(step, current):
            break
        before = np.sort(_pair_costs(pos, tgt, current))[::-1]
        after = np.sort(_pair_costs(pos, tgt, step))[::-1]
        diff = np.flatnonzero(before != after)
        assert len(diff) and after[diff[0]] < before[diff[0]]
        current, calls = step, calls + 1
    assert calls > 1  # the whole pass has more than one round
    assert np.array_equal(improve_by_swaps(pos, tgt, current), current)
    assert np.array_equal(current, whole)


def test_swaps_respect_the_hysteresis() -> None:
    # UAV 0 at x=0 heads to x=10, UAV 1 at x=9 heads to x=1: swapping shortens the longer
    # way from 10 m to 1 m; a 9 m hysteresis allows it, a 9.5 m one does not.
    pos = np.array([[0.0, 0.0], [9.0, 0.0]])
    tgt = np.array([[1.0, 0.0], [10.0, 0.0]])
    assert np.array_equal(improve_by_swaps(pos, tgt, np.array([1, 0]), hysteresis=8.9), [0, 1])
    assert np.array_equal(improve_by_swaps(pos, tgt, np.array([1, 0]), hysteresis=9.5), [1, 0])


def test_swaps_converge_over_a_sequence_of_calls_with_a_cost_function() -> None:
    rng = np.random.default_rng(9)
    pos, tgt = _random_case(rng, 60, 10)
    calls = []

    def cost(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        calls.append(len(i))
        return np.abs(pos[i] - tgt[j]).sum(axis=1)  # Manhattan, as a stand-in for guidance

    a = rng.permutation(70)[:60]
    seen = [a]
    for _ in range(5):
        a = improve_by_swaps(pos, tgt, a, cost=cost, hysteresis=0.1)
        seen.append(a)
    assert all(np.array_equal(seen[1], s) for s in seen[2:])
    assert calls
    with pytest.raises(ValueError, match="hysteresis"):
        improve_by_swaps(pos, tgt, a, hysteresis=-1.0)
    with pytest.raises(ValueError, match="distinct"):
        improve_by_swaps(pos, tgt, np.zeros(60, dtype=int))


def test_bottleneck_counts_rounding_ties_as_ties_on_the_paper_setup() -> None:
    # The centre UAV of the 3 x 3 grid is 25 m from every circle point, computed as
    # 24.999999999999996 or 25.000000000000004 m: the min-sum assignment is also makespan-first.
    xs = np.array([-2.0, 0.0, 2.0]) + 30
    pos = np.column_stack([np.tile(xs, 3), np.repeat(xs, 3)])
    angles = 2 * np.pi * np.arange(9) / 9
    tgt = 30 + 25 * np.column_stack([np.cos(angles), np.sin(angles)])
    d = cdist(pos, tgt)
    b, h = assign_bottleneck(pos, tgt), assign_targets(pos, tgt)
    assert d[np.arange(9), b].sum() == pytest.approx(d[np.arange(9), h].sum(), rel=1e-12)


def test_a_lower_bound_only_spares_cost_queries() -> None:
    rng = np.random.default_rng(10)
    pos, tgt = _random_case(rng, 300, 0)
    asked = []

    def cost(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        asked.append(len(i))
        return np.abs(pos[i] - tgt[j]).sum(axis=1)  # Manhattan >= the straight line

    def straight(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return np.linalg.norm(pos[i] - tgt[j], axis=1)

    start = rng.permutation(300)
    plain = improve_by_swaps(pos, tgt, start, cost=cost, hysteresis=0.3)
    full = sum(asked)
    asked.clear()
    bounded = improve_by_swaps(pos, tgt, start, cost=cost, hysteresis=0.3, bound=straight)
    assert np.array_equal(bounded, plain)
    assert sum(asked) < full


def test_3d_points_are_assigned_densely_and_sparsely(rng):
    """(n, 3) points: the dense path is the optimum of the 3D distances; the sparse path
    (k-d tree candidates, horizontal-bearing completion) gives a full matching at most a
    little longer."""
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    pos, tgt = rng.uniform(0, 10, (60, 3)), rng.uniform(0, 10, (70, 3))
    dense = assign_targets(pos, tgt)
    cost = cdist(pos, tgt)
    rows, cols = linear_sum_assignment(cost)
    assert cost[np.arange(60), dense].sum() == pytest.approx(cost[rows, cols].sum())
    sparse = assign_targets(pos, tgt, dense_up_to=10)
    assert len(np.unique(sparse)) == 60
    assert cost[np.arange(60), sparse].sum() <= 1.05 * cost[rows, cols].sum()
    with pytest.raises(ValueError, match="3D"):
        assign_targets(pos, tgt[:, :2])


def test_swaps_measure_3d_ways_in_3d() -> None:
    # Two UAVs stacked vertically with crossed targets: swapping cuts both ways from 10 m to
    # 0 (the default cost once measured only x and y, and saw no gain).
    pos = np.array([[0.0, 0, 0], [0, 0, 10]])
    tgt = np.array([[0.0, 0, 10], [0, 0, 0]])
    assert improve_by_swaps(pos, tgt, np.array([0, 1])).tolist() == [1, 0]


@pytest.mark.parametrize("rows, cols", [(20, 30), (16, 50)])
def test_the_sparse_squared_assignment_is_the_exact_optimum_of_an_expanding_grid(rows, cols):
    """A grid expanding into a rotated one twice as wide: the optimal partners are far
    outside each UAV's nearest targets, and the candidates alone miss them; the pairs the
    duals add (nearest lifted targets) reach the dense solver's optimum, and CAPT's
    guarantee with it: no two synchronised straight lines come within the separation."""
    from scipy.optimize import linear_sum_assignment

    from eospp.problem import assignment
    from eospp.problem.straight import needs_search
    from eospp.scenario import Formation

    start = Formation("grid", center=(200.0, 200.0), rows=rows, cols=cols,
                      spacing=2.0).positions()
    targets = Formation("grid", center=(200.0, 200.0), rows=rows, cols=cols, spacing=4.0,
                        rotation=30.0).positions()
    cost = cdist(start, targets, "sqeuclidean")
    r, c = linear_sum_assignment(cost)
    optimum = cost[r, c].sum()
    candidates_only = assignment._min_sum_sparse(
        assignment._candidate_graph(start, targets, squared=True))
    assert cost[np.arange(len(start)), candidates_only].sum() > optimum * (1.0 + 1e-9)
    sparse = assign_targets(start, targets, squared=True, dense_up_to=10)
    assert cost[np.arange(len(start)), sparse].sum() == pytest.approx(optimum, rel=1e-12)
    assert not needs_search(start, targets[sparse], 1.5).any()
