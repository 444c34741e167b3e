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
guaranteed optimal in general.

scipy's sparse `min_weight_full_bipartite_matching` is not used: its Hopcroft-Karp check
(run first on every call) takes seconds on k-nearest-neighbour graphs of 2,000 UAVs and a
minute at 4,000, and it holds the GIL, so nothing answers Ctrl-C meanwhile. The compiled
solvers here return to Python every `WORK_PER_CALL` operations (one matching phase, or the
augmenting paths of a few rows), where a pending SIGINT raises KeyboardInterrupt.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum
from typing import Any, NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from eospp import portable
from eospp.kernels import compiled

DENSE_UP_TO = 2000  # UAVs: a dense N × K cost matrix and scipy's solver up to N × K = this²
K_NEAREST = (16, 32)  # candidate targets per UAV (and UAVs per target), tried in turn
COMPLETION_WINDOW = 2  # rank-order completion links each left-over UAV to 2·2+1 targets
EXACT_ROUNDS = 20  # rounds of added pairs of the exact squared-distance assignment, at most
EXACT_PAIRS = 8  # each UAV's nearest lifted targets tried a round (`_min_squared_sum`)
REDUCED_TOLERANCE = 1e-12  # relative to the largest candidate cost: a reduced cost below
# minus this improves the assignment
WORK_PER_CALL = 2_000_000  # heap or edge operations per compiled call between signal checks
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
    graph = _candidate_graph(positions, targets, squared=squared)
    if squared:
        return _min_squared_sum(np.asarray(positions, dtype=float),
                                np.asarray(targets, dtype=float), graph)
    return _min_sum_sparse(graph)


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

class _Graph(NamedTuple):
    """Bipartite graph of candidate pairs in CSR form: UAV i's pairs are
    ``indices[indptr[i]:indptr[i + 1]]`` (target indices, sorted) with costs ``cost[...]``."""

    indptr: np.ndarray  # (N + 1,) int64
    indices: np.ndarray  # (E,) int64
    cost: np.ndarray  # (E,) float
    n_cols: int  # K


def _graph_from_pairs(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int,
                      cost_of: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> _Graph:
    key = np.sort(rows.astype(np.int64) * n_cols + cols)  # (np.unique hashes: 10x slower)
    key = key[np.concatenate([[True], key[1:] != key[:-1]])]
    rows, cols = np.divmod(key, n_cols)
    indptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_rows), out=indptr[1:])
    return _Graph(indptr, cols, cost_of(rows, cols), n_cols)


def _dense_graph(cost: np.ndarray) -> _Graph:
    n, k = cost.shape
    indptr = np.arange(0, n * k + 1, k, dtype=np.int64)
    return _Graph(indptr, np.tile(np.arange(k, dtype=np.int64), n), cost.ravel().copy(), k)


def _subgraph(graph: _Graph, keep: np.ndarray) -> _Graph:
    n = len(graph.indptr) - 1
    rows = np.repeat(np.arange(n), np.diff(graph.indptr))[keep]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return _Graph(indptr, graph.indices[keep], graph.cost[keep], graph.n_cols)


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


# --- compiled solvers ----------------------------------------------------------------------

def _max_matching(graph: _Graph) -> np.ndarray:
    """A largest matching of the candidate pairs (Hopcroft-Karp): (N,) int, the target of
    each UAV or -1. One phase a compiled call."""
    n = len(graph.indptr) - 1
    col4row = np.full(n, -1, dtype=np.int64)
    row4col = np.full(graph.n_cols, -1, dtype=np.int64)
    layer, queue, stack = (np.empty(n, dtype=np.int64) for _ in range(3))
    cursor = np.empty(n, dtype=np.int64)
    _greedy_matching(graph.indptr, graph.indices, col4row, row4col)
    while _hopcroft_karp_phase(graph.indptr, graph.indices, col4row, row4col, layer, queue,
                               stack, cursor) > 0:
        pass
    return col4row


@compiled
def _greedy_matching(indptr: np.ndarray, indices: np.ndarray, col4row: np.ndarray,
                     row4col: np.ndarray) -> None:
    """Each UAV in turn takes its first free candidate target."""
    for r in range(len(indptr) - 1):
        for e in range(indptr[r], indptr[r + 1]):
            c = indices[e]
            if row4col[c] < 0:
                row4col[c] = r
                col4row[r] = c
                break


@compiled
def _hopcroft_karp_phase(indptr: np.ndarray, indices: np.ndarray, col4row: np.ndarray,
                         row4col: np.ndarray, layer: np.ndarray, queue: np.ndarray,
                         stack: np.ndarray, cursor: np.ndarray) -> int:
    """One Hopcroft-Karp phase: layers by breadth-first search from the unmatched rows, then
    vertex-disjoint shortest augmenting paths by depth-first search, each edge looked at once
    (a row whose edges are exhausted is dropped from its layer). Returns the paths found."""
    n = len(indptr) - 1
    unreached = n + 1
    head = 0
    tail = 0
    for r in range(n):
        if col4row[r] < 0:
            layer[r] = 0
            queue[tail] = r
            tail += 1
        else:
            layer[r] = unreached
    free_layer = unreached  # layer + 1 of the rows next to a free target
    while head < tail:
        r = queue[head]
        head += 1
        if layer[r] + 1 >= free_layer:
            continue
        for e in range(indptr[r], indptr[r + 1]):
            owner = row4col[indices[e]]
            if owner < 0:
                free_layer = layer[r] + 1
            elif layer[owner] == unreached:
                layer[owner] = layer[r] + 1
                queue[tail] = owner
                tail += 1
    if free_layer == unreached:
        return 0
    for r in range(n):
        cursor[r] = indptr[r]
    paths = 0
    for root in range(n):
        if col4row[root] >= 0:
            continue
        top = 0
        stack[0] = root
        while top >= 0:
            r = stack[top]
            descended = False
            augmented = False
            while cursor[r] < indptr[r + 1]:
                c = indices[cursor[r]]
                owner = row4col[c]
                if owner < 0:
                    if layer[r] + 1 == free_layer:
                        for s in range(top + 1):  # row stack[s] takes its cursor's target
                            rs = stack[s]
                            cs = indices[cursor[rs]]
                            col4row[rs] = cs
                            row4col[cs] = rs
                            layer[rs] = unreached
                        augmented = True
                        break
                    cursor[r] += 1
                elif layer[owner] == layer[r] + 1 and layer[owner] < free_layer:
                    top += 1
                    stack[top] = owner
                    descended = True
                    break
                else:
                    cursor[r] += 1
            if augmented:
                paths += 1
                break
            if not descended:
                layer[r] = unreached
                top -= 1
                if top >= 0:
                    cursor[stack[top]] += 1
    return paths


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


def _min_squared_sum(positions: np.ndarray, targets: np.ndarray, graph: _Graph
                     ) -> np.ndarray:
    """The assignment of least sum of squared distances over ALL pairs, from the candidate
    pairs' solution by adding pairs: with the duals (u, v) of the solution over the
    candidates, a pair (i, j) outside them can improve it only if its reduced cost
    |p_i - q_j|² - u_i - v_j < 0. Since v_j <= 0, |p_i - q_j|² - v_j is the squared distance
    from (p_i, 0) to the lifted target (q_j, sqrt(-v_j)), so each UAV's most improving pairs
    are its nearest lifted targets (a k-d tree, no N x K table). Those pairs join the
    candidates and the assignment is solved again, until none improves: then the duals are
    feasible for every pair and the assignment is the exact optimum (LP duality). Returns
    (N,) int."""
    n = len(positions)
    rows, cols = np.repeat(np.arange(n), np.diff(graph.indptr)), graph.indices

    def cost_of(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        d = positions[i] - targets[j]
        return np.einsum("ij,ij->i", d, d)

    scale = float(np.abs(graph.cost).max(initial=1.0))
    warm = None
    for _ in range(EXACT_ROUNDS):
        col4row, u, v = _min_sum_sparse(graph, duals=True, warm=warm)
        lifted = np.column_stack([targets, np.sqrt(np.maximum(-v, 0.0))])
        k = min(EXACT_PAIRS, len(targets))
        _, near = cKDTree(lifted).query(np.column_stack([positions, np.zeros(n)]), k=k)
        near = np.asarray(near).reshape(n, k)
        i = np.repeat(np.arange(n), k)
        j = near.ravel()
        reduced = cost_of(i, j) - u[i] - v[j]
        bad = reduced < -REDUCED_TOLERANCE * scale
        if not bad.any():
            return col4row
        rows, cols = np.concatenate([rows, i[bad]]), np.concatenate([cols, j[bad]])
        graph = _graph_from_pairs(rows, cols, n, len(targets), cost_of)
        if len(targets) == n:  # square: every target ends matched, so the rows with an
            # improving pair are freed and re-augmented from the duals (a free target's
            # dual need not return to 0)
            col4row = col4row.copy()
            col4row[np.unique(i[bad])] = -1
            warm = (u, v, col4row)
    return col4row


def _min_sum_sparse(graph: _Graph, duals: bool = False,
                    warm: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Any:
    """Assignment of least total cost over the candidate pairs (which admit a full matching):
    successive shortest augmenting paths (Dijkstra on reduced costs, row and column duals),
    a few rows per compiled call. Returns (N,) int; with duals, also the row and column
    duals u (N,) and v (K,) (every candidate's c_ij - u_i - v_j >= 0, 0 on the chosen
    pairs, v <= 0 and 0 on the targets left free). warm: (u, v, col4row) of an earlier
    solution on fewer pairs of a square problem, the rows to augment again at -1: they
    start from those duals (u_i lowered to their least reduced cost)."""
    n = len(graph.indptr) - 1
    m = graph.n_cols
    if warm is None:
        u = np.empty(n)
        v = np.zeros(m)
        col4row = np.full(n, -1, dtype=np.int64)
        row4col = np.full(m, -1, dtype=np.int64)
        free = np.empty(n, dtype=np.int64)
        n_free = _init_duals(graph.indptr, graph.indices, graph.cost, u, col4row, row4col,
                             free)
    else:
        u, v = warm[0].copy(), warm[1].copy()
        col4row = warm[2].astype(np.int64)
        row4col = np.full(m, -1, dtype=np.int64)
        matched = np.flatnonzero(col4row >= 0)
        row4col[col4row[matched]] = matched
        free = np.flatnonzero(col4row < 0).astype(np.int64)
        n_free = len(free)
        least = np.minimum.reduceat(graph.cost - v[graph.indices], graph.indptr[:-1])
        u[free] = least[free]
        free = np.concatenate([free, np.empty(n - n_free, dtype=np.int64)])
    dist = np.full(m, np.inf)
    pred = np.empty(m, dtype=np.int64)
    done = np.zeros(m, dtype=np.uint8)
    touched = np.empty(m, dtype=np.int64)
    final = np.empty(m, dtype=np.int64)
    heap_key = np.empty(len(graph.indices) + 1)
    heap_col = np.empty(len(graph.indices) + 1, dtype=np.int64)
    at = 0
    while at < n_free:
        at = _augment_rows(graph.indptr, graph.indices, graph.cost, u, v, col4row, row4col,
                           free, at, n_free, WORK_PER_CALL, dist, pred, done, touched, final,
                           heap_key, heap_col)
        if at < 0:
            raise RuntimeError("assignment: the candidate pairs admit no full matching")
    if duals:
        return col4row.astype(np.intp), u, v
    return col4row.astype(np.intp)


@compiled
def _init_duals(indptr: np.ndarray, indices: np.ndarray, cost: np.ndarray, u: np.ndarray,
                col4row: np.ndarray, row4col: np.ndarray, free: np.ndarray) -> int:
    """Row duals u_i = least cost of row i (column duals 0); a row whose cheapest target is
    still free takes it (reduced cost 0). Returns the number of rows left in `free`."""
    n_free = 0
    for r in range(len(indptr) - 1):
        best = np.inf
        arg = -1
        for e in range(indptr[r], indptr[r + 1]):
            if cost[e] < best:
                best = cost[e]
                arg = indices[e]
        u[r] = best
        if arg >= 0 and row4col[arg] < 0:
            row4col[arg] = r
            col4row[r] = arg
        else:
            free[n_free] = r
            n_free += 1
    return n_free


@compiled
def _heap_push(key: np.ndarray, col: np.ndarray, size: int, k: float, c: int) -> int:
    i = size
    while i > 0:
        parent = (i - 1) // 2
        if key[parent] <= k:
            break
        key[i] = key[parent]
        col[i] = col[parent]
        i = parent
    key[i] = k
    col[i] = c
    return size + 1


@compiled
def _heap_pop(key: np.ndarray, col: np.ndarray, size: int) -> int:
    """Remove the root (the caller has read it); returns the new size."""
    size -= 1
    k = key[size]
    c = col[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and key[child + 1] < key[child]:
            child += 1
        if key[child] >= k:
            break
        key[i] = key[child]
        col[i] = col[child]
        i = child
    key[i] = k
    col[i] = c
    return size


@compiled
def _augment_rows(indptr: np.ndarray, indices: np.ndarray, cost: np.ndarray, u: np.ndarray,
                  v: np.ndarray, col4row: np.ndarray, row4col: np.ndarray, free: np.ndarray,
                  at: int, n_free: int, work: int, dist: np.ndarray, pred: np.ndarray,
                  done: np.ndarray, touched: np.ndarray, final: np.ndarray,
                  heap_key: np.ndarray, heap_col: np.ndarray) -> int:
    """Augment free[at], free[at + 1], ... along shortest paths of reduced cost
    c_ij - u_i - v_j >= 0 until `work` operations are spent; returns the next `at`, or -1
    when a row reaches no free target. Duals as in Crouse's rectangular LSAP (the one
    scipy's dense solver uses): v_j <= 0, and 0 on the targets still free, so the result is
    optimal over the candidate pairs also when K > N."""
    spent = 0
    while at < n_free and spent < work:
        root = free[at]
        size = 0
        n_touched = 0
        n_final = 0
        for e in range(indptr[root], indptr[root + 1]):
            c = indices[e]
            d = cost[e] - u[root] - v[c]
            if d < dist[c]:
                if dist[c] == np.inf:
                    touched[n_touched] = c
                    n_touched += 1
                dist[c] = d
                pred[c] = root
                size = _heap_push(heap_key, heap_col, size, d, c)
        sink = -1
        reach = 0.0
        while size > 0:
            d = heap_key[0]
            c = heap_col[0]
            size = _heap_pop(heap_key, heap_col, size)
            spent += 1
            if done[c] or d > dist[c]:
                continue
            done[c] = 1
            final[n_final] = c
            n_final += 1
            r = row4col[c]
            if r < 0:
                sink = c
                reach = d
                break
            for e in range(indptr[r], indptr[r + 1]):
                c2 = indices[e]
                if done[c2]:
                    continue
                d2 = d + cost[e] - u[r] - v[c2]
                spent += 1
                if d2 < dist[c2]:
                    if dist[c2] == np.inf:
                        touched[n_touched] = c2
                        n_touched += 1
                    dist[c2] = d2
                    pred[c2] = r
                    size = _heap_push(heap_key, heap_col, size, d2, c2)
        if sink < 0:
            return -1
        u[root] += reach
        for t in range(n_final):
            c = final[t]
            if c != sink:
                u[row4col[c]] += reach - dist[c]
                v[c] -= reach - dist[c]
        c = sink
        while True:
            r = pred[c]
            previous = col4row[r]
            row4col[c] = r
            col4row[r] = c
            if r == root:
                break
            c = previous
        for t in range(n_touched):
            dist[touched[t]] = np.inf
            done[touched[t]] = 0
        at += 1
    return at


def _min_sum_matrix(cost: np.ndarray, dense_up_to: int = DENSE_UP_TO) -> np.ndarray:
    """Least-sum assignment for an (N, K) cost matrix: (N,) int."""
    n, k = cost.shape
    if n * k <= dense_up_to ** 2:
        rows, cols = linear_sum_assignment(cost)
        out = np.empty(n, dtype=np.intp)
        out[rows] = cols
        return out
    return _min_sum_sparse(_candidate_graph_from_matrix(cost))
