"""Target assignment (paper §III-A, docs/model.md, The problem).

Four rules (`AssignmentRule`): the paper's min-sum Hungarian assignment on Euclidean
distances, CAPT's min-sum on squared distances, a makespan-first bottleneck assignment (least
largest cost, ties broken by the least sum) and the fixed one (UAV i to target point i); and
`auto`, a scenario's default, which is no rule but "the planner's choice" (the world resolves
it: `eospp.world.loop.World`).

Up to `DENSE_UP_TO` UAVs (N × K <= DENSE_UP_TO² cells) the min-sum rules solve the dense
matrix with scipy's `linear_sum_assignment`, exactly as the paper preset always has (its
runs depend on it bit for bit). Above, memory stays proportional to N: the candidate pairs
are each UAV's k nearest targets and each target's k nearest UAVs (k-d tree, k = 16, 32, 64
until the pairs admit a full matching), completed where they do not by an angular rank-order
pairing of the UAVs and targets the largest matching leaves over, so a full matching always
exists. A shortest-augmenting-path solver (Jonker-Volgenant style, compiled) then finds the
assignment of least sum *over the candidate pairs*: optimal when the optimum uses only
candidate pairs (it does in the layouts measured in benchmarks/assignment_scale.py), not
guaranteed optimal in general. The squared rule (CAPT) is exact at every size instead
(`_min_squared_sum`): its candidates come from a coarser problem's duals, and pairs are
added until the duals certify the optimum over all pairs.

scipy's sparse `min_weight_full_bipartite_matching` is not used: its Hopcroft-Karp check
(run first on every call) takes seconds on k-nearest-neighbour graphs of 2,000 UAVs and a
minute at 4,000, and it holds the GIL, so nothing answers Ctrl-C meanwhile. The compiled
solvers (`eospp.problem.matching`) return to Python every `WORK_PER_CALL` operations (one
matching phase, or the augmenting paths of a few rows), where a pending SIGINT raises
KeyboardInterrupt.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from eospp import portable
from eospp.problem import envelope
from eospp.problem.matching import (
    _dense_graph,
    _Graph,
    _graph_from_pairs,
    _max_matching,
    _min_sum_sparse,
    _subgraph,
)

DENSE_UP_TO = 2000  # UAVs: a dense N × K cost matrix and scipy's solver up to N × K = this²
K_NEAREST = (16, 32)  # candidate targets per UAV (and UAVs per target), tried in turn
COMPLETION_WINDOW = 2  # rank-order completion links each left-over UAV to 2·2+1 targets
EXACT_ROUNDS = 20  # rounds of added pairs of the exact squared-distance assignment, at most
EXACT_PAIRS = 8  # each UAV's most improving pairs added a round, at most (`_min_squared_sum`)
COARSEN = 2  # the exact squared assignment's coarser problem: every 2nd UAV and target
COARSEST = 256  # a problem of at most 256² UAV-target pairs is solved over every pair
DUAL_PAIRS = 24  # candidates of each UAV and each target by the estimated reduced cost
MORTON_BITS = 10  # cells per axis 2^10: the Z-order curve that spreads the coarse points
REDUCED_TOLERANCE = 1e-12  # relative to the largest candidate cost: a reduced cost below
# minus this improves the assignment
QUERY_CHUNK = 2_000  # points per k-d tree query call (0.2 s where the targets are far)
BOTTLENECK_TOLERANCE = 1e-9  # relative: costs this close to the bottleneck count as ties
SWAP_NEIGHBOURS = 8  # improve_by_swaps: pairs of each UAV with its 8 nearest UAVs (large N)

Cost = np.ndarray | Callable[[np.ndarray, np.ndarray], np.ndarray]


class AssignmentRule(StrEnum):
    """How UAVs are matched to target points."""

    HUNGARIAN = "hungarian"  # least sum of Euclidean distances (paper §III-A)
    FIXED = "fixed"  # UAV i to target point i (swap benchmarks of ORCA and CBF papers)
    BOTTLENECK = "bottleneck"  # least largest distance, then least sum (makespan first)
    SQUARED = "squared"  # least sum of squared distances (CAPT)
    AUTO = "auto"  # the planner's choice: its `assign` hook, and online swaps


def assign(rule: AssignmentRule | str, positions: np.ndarray, targets: np.ndarray,
           cost: np.ndarray | None = None) -> np.ndarray:
    """Target index of each UAV under `rule`: (N,) int, a distinct target each.

    positions: (N, 2) float, m; targets: (K, 2) float, m, K >= N (K == N for FIXED).
    cost: optional (N, K) float, m, replacing Euclidean distances (e.g. guidance distances
    around obstacles); SQUARED then squares it.
    """
    rule = AssignmentRule(rule)
    n, k = len(positions), len(targets)
    if rule is AssignmentRule.AUTO:
        raise ValueError("assignment: 'auto' is the planner's choice, not a rule to apply")
    if rule is AssignmentRule.FIXED:
        if k != n:
            raise ValueError(f"assignment: 'fixed' needs as many targets as UAVs, got {k} "
                             f"targets for {n} UAVs")
        return np.arange(n, dtype=np.intp)
    if rule is AssignmentRule.BOTTLENECK:
        return assign_bottleneck(positions, targets, cost=cost)
    squared = rule is AssignmentRule.SQUARED
    if cost is None:
        return assign_targets(positions, targets, squared=squared)
    cost = _check_cost(cost, n, k)
    return _min_sum_matrix(cost * cost if squared else cost)


def travel_times(positions: np.ndarray, targets: np.ndarray, top_speeds: np.ndarray,
                 vertical_speeds: np.ndarray | None = None) -> np.ndarray:
    """(N, K) float, s: each UAV's straight-line time to each target point at its own top
    speed, the cost `assign` takes for a mixed swarm (time, not distance).
    positions: (N, D) m; targets: (K, D) m; top_speeds: (N,) m/s, > 0; vertical_speeds:
    (N,) m/s, > 0, 3D: each UAV's limit on |v_z|, so the time is also at least the climb or
    descent at it (None: no limit)."""
    rel = (np.asarray(positions, dtype=float)[:, None, :]
           - np.asarray(targets, dtype=float)[None, :, :])
    time = np.linalg.norm(rel, axis=-1) / np.asarray(top_speeds, dtype=float)[:, None]
    if vertical_speeds is None:
        return time
    climb = np.abs(rel[..., 2]) / np.asarray(vertical_speeds, dtype=float)[:, None]
    return np.maximum(time, climb)


def assign_targets(positions: np.ndarray, targets: np.ndarray, *, squared: bool = False,
                   dense_up_to: int = DENSE_UP_TO) -> np.ndarray:
    """Index of the target point assigned to each UAV.

    positions: (N, D) float, m; targets: (K, D) float, m with K >= N, D = 2 or 3.
    Minimises the sum of Euclidean distances (or of squared distances, as CAPT does, with
    `squared=True`).
    Returns (N,) int: UAV i flies to ``targets[result[i]]``. Above `dense_up_to`² cells the
    sum is least over the candidate pairs (module docstring).
    """
    _check_points(positions, targets)
    if len(positions) * len(targets) <= dense_up_to ** 2:
        cost = cdist(positions, targets, "sqeuclidean" if squared else "euclidean")
        rows, cols = linear_sum_assignment(cost)
        out = np.empty(len(positions), dtype=np.intp)
        out[rows] = cols
        return out
    if squared:
        return _min_squared_sum(np.asarray(positions, dtype=float),
                                np.asarray(targets, dtype=float))[0]
    return _min_sum_sparse(_candidate_graph(positions, targets, squared=False))


def assign_bottleneck(positions: np.ndarray | None = None, targets: np.ndarray | None = None,
                      *, cost: np.ndarray | None = None, dense_up_to: int = DENSE_UP_TO
                      ) -> np.ndarray:
    """Makespan-first assignment: least largest cost, then least sum among those.

    Either positions: (N, 2) float, m and targets: (K, 2) float, m, K >= N (Euclidean
    distances), or cost: (N, K) float (any non-negative cost, e.g. guidance distances).
    Returns (N,) int. The bottleneck is found by binary search over the sorted candidate
    costs, each threshold checked by a maximum bipartite matching of the pairs at or below
    it; the sum is then minimised over the pairs within BOTTLENECK_TOLERANCE of it. Above
    `dense_up_to`² cells both are over the candidate pairs (module docstring), so not
    guaranteed optimal.
    """
    if cost is not None:
        n, k = cost.shape if np.ndim(cost) == 2 else (0, 0)
        cost = _check_cost(cost, n, k)
        graph = (_dense_graph(cost) if n * k <= dense_up_to ** 2
                 else _candidate_graph_from_matrix(cost))
    else:
        if positions is None or targets is None:
            raise ValueError("assign_bottleneck: give either cost or positions and targets")
        _check_points(positions, targets)
        n, k = len(positions), len(targets)
        graph = (_dense_graph(cdist(positions, targets)) if n * k <= dense_up_to ** 2
                 else _candidate_graph(positions, targets, squared=False))
    if n == 0:
        return np.empty(0, dtype=np.intp)
    bottleneck = _bottleneck_value(graph)
    # Ties within rounding (25 m as 24.999999999999996 or 25.000000000000004) are ties.
    keep = graph.cost <= bottleneck * (1.0 + BOTTLENECK_TOLERANCE)
    sub = _subgraph(graph, keep)
    if n * k <= dense_up_to ** 2:
        dense = np.full((n, k), np.inf)
        dense[np.repeat(np.arange(n), np.diff(sub.indptr)), sub.indices] = sub.cost
        rows, cols = linear_sum_assignment(dense)
        out = np.empty(n, dtype=np.intp)
        out[rows] = cols
        return out
    return _min_sum_sparse(sub)


def improve_by_swaps(positions: np.ndarray, targets: np.ndarray, assignment: np.ndarray, *,
                     cost: Cost | None = None, hysteresis: float = 0.0,
                     neighbours: int = SWAP_NEIGHBOURS, bound: Cost | None = None,
                     stop: Callable[[], bool] | None = None) -> np.ndarray:
    """Online re-assignment: swap the targets of two UAVs while that shortens the longer of
    their two ways by more than `hysteresis` (m).

    positions: (N, 2) float, m; targets: (K, 2) float, m; assignment: (N,) int, distinct.
    cost: None (Euclidean distance), an (N, K) matrix, or a function
    ``cost(uav_indices (M,) int, target_indices (M,) int) -> (M,) float``. Only pairs of
    each UAV with its `neighbours` nearest UAVs are tried (all pairs when N <= neighbours + 1).
    bound: optional, in the same forms, a cheap lower bound of cost (the straight line under
    a guidance distance): a pair whose swapped ways' bound shows no gain is not asked, which
    changes no result.
    stop: asked after each round of swaps (a deadline's `passed`); True returns the swaps
    made so far, each of them an improvement (None: never).
    Returns a new (N,) int assignment, a fixed point: no pair qualifies any more, so calling
    it again on its output changes nothing (unless `stop` cut it short).

    It never oscillates: a swap replaces the pair's costs {a, b} by {a', b'} with
    max(a', b') < max(a, b), so the list of all N costs sorted in decreasing order falls
    strictly in lexicographic order at every swap, and there are finitely many assignments.
    """
    positions = np.asarray(positions, dtype=float)
    assignment = np.asarray(assignment, dtype=np.intp)
    n = len(positions)
    if assignment.shape != (n,):
        raise ValueError(f"improve_by_swaps: assignment must have shape ({n},), "
                         f"got {assignment.shape}")
    in_range = n == 0 or (assignment.min() >= 0 and assignment.max() < len(targets))
    if not in_range or len(np.unique(assignment)) != n:
        raise ValueError("improve_by_swaps: assignment must give every UAV a distinct target")
    if not hysteresis >= 0.0:
        raise ValueError(f"improve_by_swaps: hysteresis must be >= 0 m, got {hysteresis}")
    pair_cost = _pair_cost(positions, np.asarray(targets, dtype=float), cost)
    pair_bound = None if bound is None else _pair_cost(positions, np.asarray(targets, dtype=float),
                                                       bound)
    if n < 2:
        return assignment.copy()
    if n <= neighbours + 1:
        first, second = np.triu_indices(n, 1)
    else:
        _, near = cKDTree(positions).query(positions, k=neighbours + 1)
        first = np.repeat(np.arange(n), neighbours)
        second = near[:, 1:].ravel()
        keep = first < second
        first, second = first[keep], second[keep]
    out = assignment.copy()
    while True:
        ta, tb = out[first], out[second]
        way = pair_cost(np.arange(n), out)  # (N,) each UAV's way now
        now = np.maximum(way[first], way[second])
        if pair_bound is None:
            swapped = np.maximum(pair_cost(first, tb), pair_cost(second, ta))
        else:
            ask = np.maximum(pair_bound(first, tb), pair_bound(second, ta)) < now - hysteresis
            swapped = np.full(len(first), np.inf)
            swapped[ask] = np.maximum(pair_cost(first[ask], tb[ask]),
                                      pair_cost(second[ask], ta[ask]))
        gain = now - swapped
        good = np.flatnonzero(gain > hysteresis)
        if len(good) == 0:
            return out
        # Each UAV in at most one swap a round, the largest gains first; every swap made
        # still has its gain, as neither UAV's target changed before it.
        order = good[np.argsort(-gain[good], kind="stable")]
        busy = np.zeros(n, dtype=bool)
        for p in order:
            i, j = first[p], second[p]
            if not (busy[i] or busy[j]):
                busy[i] = busy[j] = True
                out[i], out[j] = out[j], out[i]
        if stop is not None and stop():
            return out


# --- validation ----------------------------------------------------------------------------

def _check_points(positions: np.ndarray, targets: np.ndarray) -> None:
    """Points (n, 2) or (n, 3), both of one dimension. The dense path is dimension-free;
    the sparse path's k-d tree candidates are too, and its rank-order completion orders the
    left-over UAVs and targets by their horizontal bearing (x, y) in 3D, which still
    always completes a full matching."""
    for name, a in (("positions", positions), ("targets", targets)):
        if np.ndim(a) != 2 or np.shape(a)[1] not in (2, 3):
            raise ValueError(f"assignment: {name} must have shape (n, 2) or (n, 3), got "
                             f"{np.shape(a)}")
    if np.shape(positions)[1] != np.shape(targets)[1]:
        raise ValueError(f"assignment: positions are {np.shape(positions)[1]}D but targets "
                         f"{np.shape(targets)[1]}D")
    if len(targets) < len(positions):
        raise ValueError(f"assignment: {len(targets)} targets cannot serve "
                         f"{len(positions)} UAVs")


def _check_cost(cost: np.ndarray, n: int, k: int) -> np.ndarray:
    cost = np.asarray(cost, dtype=float)
    if cost.shape != (n, k):
        raise ValueError(f"assignment: cost must have shape ({n}, {k}), got {cost.shape}")
    if k < n:
        raise ValueError(f"assignment: {k} targets cannot serve {n} UAVs")
    if not np.all(np.isfinite(cost)):
        raise ValueError("assignment: cost must be finite")
    return cost


def _pair_cost(positions: np.ndarray, targets: np.ndarray, cost: Cost | None
               ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    if cost is None:
        return lambda i, j: np.linalg.norm(positions[i] - targets[j], axis=1)
    if callable(cost):
        return lambda i, j: np.asarray(cost(i, j), dtype=float)
    matrix = _check_cost(cost, len(positions), len(targets))
    return lambda i, j: matrix[i, j]


# --- candidate graphs ----------------------------------------------------------------------

def _knn(tree: cKDTree, points: np.ndarray, k: int) -> np.ndarray:
    """Indices of the k nearest tree points of each point: (len(points), k) int."""
    out = np.empty((len(points), k), dtype=np.int64)
    for s in range(0, len(points), QUERY_CHUNK):
        _, idx = tree.query(points[s:s + QUERY_CHUNK], k=k)
        out[s:s + QUERY_CHUNK] = np.asarray(idx).reshape(-1, k)
    return out


def _candidate_graph(positions: np.ndarray, targets: np.ndarray, *, squared: bool) -> _Graph:
    """Each UAV's k nearest targets and each target's k nearest UAVs, k growing along
    K_NEAREST until they admit a full matching, else completed (module docstring)."""
    positions = np.asarray(positions, dtype=float)
    targets = np.asarray(targets, dtype=float)
    n, m = len(positions), len(targets)

    def cost_of(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        d = positions[i] - targets[j]
        sq = np.einsum("ij,ij->i", d, d)
        return sq if squared else np.sqrt(sq)

    # Where the start and target formations lie apart (a far circle, a shifted grid), every
    # UAV's nearest targets are the same few; so also each UAV's nearest targets seen from
    # its place in the start formation moved and scaled onto the target formation.
    moved = _moved_onto(positions, targets)
    k_max = K_NEAREST[-1]
    near = [_knn(cKDTree(targets), p, min(k_max, m)) for p in (positions, moved)]
    back = _moved_onto(targets, positions)
    near_back = [_knn(cKDTree(positions), p, min(k_max, n)) for p in (targets, back)]
    for k in K_NEAREST:
        rows = np.concatenate([np.repeat(np.arange(n), min(k, m))] * 2
                              + [a[:, :min(k, n)].ravel() for a in near_back])
        cols = np.concatenate([a[:, :min(k, m)].ravel() for a in near]
                              + [np.repeat(np.arange(m), min(k, n))] * 2)
        graph = _graph_from_pairs(rows, cols, n, m, cost_of)
        col4row = _max_matching(graph)
        if np.all(col4row >= 0):
            return graph
    del near, near_back
    extra_rows, extra_cols = _completion(col4row, positions, targets)
    return _graph_from_pairs(np.concatenate([rows, extra_rows]),
                             np.concatenate([cols, extra_cols]), n, m, cost_of)


def _moved_onto(points: np.ndarray, onto: np.ndarray) -> np.ndarray:
    """`points` translated and scaled so that their centroid and RMS spread are those of
    `onto`: (len(points), 2) float, m."""
    centre, onto_centre = points.mean(axis=0), onto.mean(axis=0)
    spread = np.sqrt(np.mean(np.sum((points - centre) ** 2, axis=1)))
    onto_spread = np.sqrt(np.mean(np.sum((onto - onto_centre) ** 2, axis=1)))
    scale = onto_spread / spread if spread > 0 else 1.0
    return onto_centre + (points - centre) * scale


def _candidate_graph_from_matrix(cost: np.ndarray) -> _Graph:
    """The k cheapest targets of each UAV and k cheapest UAVs of each target from a cost
    matrix too large for the dense solver, completed in index order where needed."""
    n, m = cost.shape
    k = K_NEAREST[-1]
    chunk = max(1, QUERY_CHUNK * 64 // max(m, 1))
    near_t = np.concatenate([np.argpartition(cost[s:s + chunk], min(k, m) - 1, axis=1)
                             [:, :min(k, m)] for s in range(0, n, chunk)])
    col_chunk = max(1, QUERY_CHUNK * 64 // max(n, 1))
    near_u = np.concatenate([np.argpartition(cost[:, s:s + col_chunk], min(k, n) - 1, axis=0)
                             [:min(k, n)].T for s in range(0, m, col_chunk)])
    rows = np.concatenate([np.repeat(np.arange(n), near_t.shape[1]), near_u.ravel()])
    cols = np.concatenate([near_t.ravel(), np.repeat(np.arange(m), near_u.shape[1])])

    def cost_of(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return cost[i, j]

    graph = _graph_from_pairs(rows, cols, n, m, cost_of)
    col4row = _max_matching(graph)
    if np.all(col4row >= 0):
        return graph
    extra_rows, extra_cols = _completion(col4row, None, None, m)
    return _graph_from_pairs(np.concatenate([rows, extra_rows]),
                             np.concatenate([cols, extra_cols]), n, m, cost_of)


def _completion(col4row: np.ndarray, positions: np.ndarray | None, targets: np.ndarray | None,
                n_cols: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pairs that make a full matching exist: the UAVs a largest matching leaves unmatched,
    sorted by bearing from their centroid, each linked to the free targets of nearby rank
    (sorted by bearing from theirs), so the rank-order pairing is among them.
    Returns (rows, cols): (M,) int each."""
    n_cols = len(targets) if targets is not None else n_cols
    if n_cols is None:
        raise ValueError("n_cols: needed when targets is None")
    free_rows = np.flatnonzero(col4row < 0)
    taken = np.zeros(n_cols, dtype=np.bool_)
    taken[col4row[col4row >= 0]] = True
    free_cols = np.flatnonzero(np.logical_not(taken))
    if positions is not None and targets is not None:
        free_rows = free_rows[np.argsort(_bearing(positions[free_rows]), kind="stable")]
        free_cols = free_cols[np.argsort(_bearing(targets[free_cols]), kind="stable")]
    # The r-th of U rows faces the free target of rank ⌊r·C/U⌋ and its neighbours in rank.
    u, c = len(free_rows), len(free_cols)
    base = (np.arange(u) * c) // max(u, 1)
    offsets = np.arange(-COMPLETION_WINDOW, COMPLETION_WINDOW + 1)
    ranks = (base[:, None] + offsets[None, :]) % max(c, 1)
    return np.repeat(free_rows, len(offsets)), free_cols[ranks.ravel()]


def _bearing(points: np.ndarray) -> np.ndarray:
    """(n,) rad: each point's bearing about the points' centroid, in the (x, y) plane (the
    horizontal bearing in 3D)."""
    rel = points - points.mean(axis=0)
    return portable.arctan2(rel[:, 1], rel[:, 0])


# --- solvers over the candidate graphs ---------------------------------------------------

def _bottleneck_value(graph: _Graph) -> float:
    """Least threshold t such that the pairs of cost <= t admit a full matching."""
    values = np.unique(graph.cost)
    lo, hi = 0, len(values) - 1  # values[hi] is feasible: the graph has a full matching
    while lo < hi:
        mid = (lo + hi) // 2
        if np.all(_max_matching(_subgraph(graph, graph.cost <= values[mid])) >= 0):
            hi = mid
        else:
            lo = mid + 1
    return float(values[lo])


def _min_squared_sum(positions: np.ndarray, targets: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The assignment of least sum of squared distances over ALL pairs, with its duals:
    (N,) int, u (N,) and v (K,) (|p_i - q_j|² - u_i - v_j >= 0 for every pair, 0 on the
    chosen ones).

    Coarse to fine: the same problem on every COARSEN-th UAV and target (spread over
    space, `_spread`) is solved first, down to COARSEST² pairs (all of them); its UAV
    duals, extended to every target and back to every UAV (`_c_transform`), name each
    UAV's and each target's DUAL_PAIRS partners of least estimated reduced cost: the
    candidate pairs (completed where they admit no full matching, `_completion`), and a
    square problem's solve starts from the estimated target duals. Then pairs are added
    while any improves: with the duals of the solution over the candidates, a pair (i, j)
    outside them can improve it only if its reduced cost |p_i - q_j|² - u_i - v_j < 0, and
    each UAV's most improving pairs are the least of an envelope of affine functions
    (`_least_reduced`, no N x K table). When none improves, the duals are feasible for
    every pair: the assignment is the exact optimum (LP duality), whatever the estimate."""
    n, m = len(positions), len(targets)

    def cost_of(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        d = positions[i] - targets[j]
        return np.einsum("ij,ij->i", d, d)

    if n * m <= COARSEST ** 2:
        return _min_sum_sparse(_dense_graph(cdist(positions, targets, "sqeuclidean")),
                               duals=True)
    n_coarse = -(-n // COARSEN)
    coarse_p = positions[_spread(positions, n_coarse)]
    coarse_q = targets[_spread(targets, max(n_coarse, -(-m // COARSEN)))]
    _, coarse_u, _ = _min_squared_sum(coarse_p, coarse_q)
    uav_tree, target_tree = envelope.build(positions), envelope.build(targets)
    v = _c_transform(envelope.build(coarse_p), coarse_p, coarse_u, targets)
    u = _c_transform(target_tree, targets, v, positions)
    k = min(DUAL_PAIRS, m)
    rows = np.concatenate([np.repeat(np.arange(n), k),
                           envelope.least_squared(uav_tree, u, targets, min(k, n)).ravel()])
    cols = np.concatenate([envelope.least_squared(target_tree, v, positions, k).ravel(),
                           np.repeat(np.arange(m), min(k, n))])
    graph = _graph_from_pairs(rows, cols, n, m, cost_of)
    col4row = _max_matching(graph)
    if not np.all(col4row >= 0):
        extra_rows, extra_cols = _completion(col4row, positions, targets)
        rows, cols = np.concatenate([rows, extra_rows]), np.concatenate([cols, extra_cols])
        graph = _graph_from_pairs(rows, cols, n, m, cost_of)
    # A square problem's targets all end matched, so any target duals are a valid start;
    # with free targets left over, the solver's duals must start at 0 (`_min_sum_sparse`).
    warm = (u, v, np.full(n, -1, dtype=np.int64)) if m == n else None
    tolerance = REDUCED_TOLERANCE * float(np.abs(graph.cost).max(initial=1.0))
    kk = min(EXACT_PAIRS, m)
    check = np.arange(n)
    for _ in range(EXACT_ROUNDS):
        col4row, u_next, v = _min_sum_sparse(graph, duals=True, warm=warm)
        if warm is not None:  # re-augmenting only raises row duals and lowers column
            # duals: a pair can become improving only in a row that was freed or whose
            # dual rose; every other row's pairs all passed the last check
            check = np.union1d(np.flatnonzero(u_next != u), np.flatnonzero(warm[2] < 0))
        u = u_next
        near = envelope.least_squared(target_tree, v, positions[check], kk,
                                      limit=u[check] - tolerance / 2.0)
        i = np.repeat(check, kk)[near.ravel() >= 0]
        j = near.ravel()[near.ravel() >= 0]
        bad = cost_of(i, j) - u[i] - v[j] < -tolerance
        if not bad.any():
            return col4row, u, v
        rows, cols = np.concatenate([rows, i[bad]]), np.concatenate([cols, j[bad]])
        graph = _graph_from_pairs(rows, cols, n, m, cost_of)
        if m == n:  # the rows with an improving pair are freed and re-augmented from the
            # duals (a free target's dual need not return to 0)
            col4row = col4row.copy()
            col4row[np.unique(i[bad])] = -1
            warm = (u, v, col4row)
    return col4row, u, v


def _c_transform(tree: envelope.EnvelopeTree, points: np.ndarray, duals: np.ndarray,
                 at: np.ndarray) -> np.ndarray:
    """min over i of |points_i - at_j|² - duals_i for each at_j: (len(at),) float, m².
    The duals of one side of a squared-distance assignment give the other side's this way,
    also at points of a finer problem (an estimate there). tree: over points."""
    near = envelope.least_squared(tree, duals, at, 1)[:, 0]
    d = points[near] - at
    return np.einsum("ij,ij->i", d, d) - duals[near]


def _spread(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of `count` of the points spread over the space they fill: every
    (len/count)-th along a Z-order (Morton) curve of their bounding box, (count,) int."""
    lo = points.min(axis=0)
    extent = float((points.max(axis=0) - lo).max())
    cells = np.floor((points - lo) / (extent if extent > 0 else 1.0)
                     * (2 ** MORTON_BITS - 1)).astype(np.int64)
    code = np.zeros(len(points), dtype=np.int64)
    dim = points.shape[1]
    for b in range(MORTON_BITS):
        for axis in range(dim):
            code |= ((cells[:, axis] >> b) & 1) << (b * dim + axis)
    order = np.argsort(code, kind="stable")
    return order[(np.arange(count) * len(points)) // count]


def _min_sum_matrix(cost: np.ndarray, dense_up_to: int = DENSE_UP_TO) -> np.ndarray:
    """Least-sum assignment for an (N, K) cost matrix: (N,) int."""
    n, k = cost.shape
    if n * k <= dense_up_to ** 2:
        rows, cols = linear_sum_assignment(cost)
        out = np.empty(n, dtype=np.intp)
        out[rows] = cols
        return out
    return _min_sum_sparse(_candidate_graph_from_matrix(cost))
