"""Matching solvers over a bipartite graph of candidate pairs (`eospp.problem.assignment`
builds the graphs and states when each solver runs): a largest matching (Hopcroft-Karp) and
the assignment of least sum over the pairs (successive shortest augmenting paths with row
and column duals).

The solvers are compiled (numba) and kept in one file with the heap helpers they call:
numba's on-disk cache does not track calls across files. Each compiled call returns to
Python after one matching phase, or after `WORK_PER_CALL` heap and edge operations, where a
pending SIGINT raises KeyboardInterrupt.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from eospp.kernels import compiled

WORK_PER_CALL = 2_000_000  # heap or edge operations per compiled call between signal checks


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
