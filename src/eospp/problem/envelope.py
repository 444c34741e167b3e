"""The k least of affine functions: for query points a, the indices j of the least
psi_j - 2 a·x_j over a fixed point set x (a lower envelope of affine functions of a).

A squared-distance assignment's pair (i, j) has the reduced cost |p_i - q_j|² - u_i - v_j,
and about the targets' centroid c, |p_i - q_j|² - v_j = |p_i - c|² + psi_j
- 2 (p_i - c)·(q_j - c) with psi_j = |q_j - c|² - v_j; so the targets of least reduced
cost of UAV i are the least of these affine functions at p_i (`eospp.problem.assignment`
asks it of every UAV in each of its rounds). A k-d tree over x (leaves of LEAF points, cut
at the median of the widest side) keeps each node's box and least psi; a query descends
into the nodes whose bound, the least psi less the largest 2 a·x over the box, is below its
k-th best so far (or its limit). The bound's slack is 2 |a| times the box's size: where the
targets lie on a shell about the UAVs (a block to a sphere) psi is nearly constant and the
search skips the far side, which a Euclidean search among lifted points
(q_j, sqrt(top - v_j)) cannot: there |q_j|² varies over each box by its size times the
shell's radius.

The query is compiled (numba) and keeps the helpers it calls in this file (numba's on-disk
cache does not track calls across files); each call answers QUERY_CHUNK points, so a
pending SIGINT raises KeyboardInterrupt between calls.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from eospp.kernels import compiled

LEAF = 16  # points a leaf holds at most
QUERY_CHUNK = 2_000  # query points a compiled call
STACK = 256  # nodes pending in one query, at most (two a level of a depth-64 tree)


class EnvelopeTree(NamedTuple):
    """A k-d tree over points x (M, D) float, m, for `least`: node n holds the points
    ``order[start[n]:stop[n]]``, its children ``left[n]``, ``right[n]`` (-1: a leaf), its
    box ``lo[n]``, ``hi[n]`` (D,) float, m; ``points`` is x in tree order less ``centre``,
    the points' centroid (D,), m (`least_squared` takes queries in the points' own frame,
    `least` in the tree's)."""

    centre: np.ndarray
    points: np.ndarray
    order: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    left: np.ndarray
    right: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def build(points: np.ndarray) -> EnvelopeTree:
    """The tree over points: (M, D) float, m, M >= 1."""
    centre = np.asarray(points, dtype=float).mean(axis=0)
    points = np.asarray(points, dtype=float) - centre
    order = np.arange(len(points))
    start, stop, left, right = [0], [len(points)], [-1], [-1]
    pending = [0]
    while pending:
        node = pending.pop()
        s, e = start[node], stop[node]
        if e - s <= LEAF:
            continue
        idx = order[s:e]
        span = points[idx].max(axis=0) - points[idx].min(axis=0)
        axis = int(np.argmax(span))
        half = (e - s) // 2
        part = np.argpartition(points[idx, axis], half)
        order[s:e] = idx[part]
        for a, b in ((s, s + half), (s + half, e)):
            start.append(a)
            stop.append(b)
            left.append(-1)
            right.append(-1)
            pending.append(len(start) - 1)
        left[node], right[node] = len(start) - 2, len(start) - 1
    start_a, stop_a = np.array(start, dtype=np.int64), np.array(stop, dtype=np.int64)
    tree_points = np.ascontiguousarray(points[order])
    lo = np.empty((len(start), points.shape[1]))
    hi = np.empty_like(lo)
    _boxes(tree_points, start_a, stop_a, lo, hi)
    return EnvelopeTree(centre, tree_points, order, start_a, stop_a, np.array(left, dtype=np.int64),
                        np.array(right, dtype=np.int64), lo, hi)


def least_squared(tree: EnvelopeTree, duals: np.ndarray, queries: np.ndarray, k: int,
                  limit: np.ndarray | None = None) -> np.ndarray:
    """For each query point a_q, the indices j of the k least |x_j - a_q|² - duals_j,
    least first, among those below limit_q (-1 fills the places none takes): (Q, k) int.

    duals: (M,) float, m², by the points' own index; queries: (Q, D) float, m; limit: (Q,)
    float, m² (None: no limit). About the centroid c, |x_j - a|² - duals_j =
    |a - c|² + psi_j - 2 (a - c)·(x_j - c) with psi_j = |x_j - c|² - duals_j: an envelope
    of affine functions of a, whose psi varies least in the centroid's frame."""
    x = tree.points
    psi = np.einsum("ij,ij->i", x, x) - np.asarray(duals, dtype=float)[tree.order]
    queries = np.asarray(queries, dtype=float) - tree.centre
    if limit is not None:
        limit = limit - np.einsum("ij,ij->i", queries, queries)
    return least(tree, psi, queries, k, limit)


def least(tree: EnvelopeTree, psi: np.ndarray, queries: np.ndarray, k: int,
          limit: np.ndarray | None = None) -> np.ndarray:
    """For each query a_q (in the tree's frame: less its centre), the indices j of the k
    least psi_j - 2 a_q·x_j, least first, among those below limit_q (-1 fills the places
    none takes): (Q, k) int.

    psi: (M,) float, m², in tree order; queries: (Q, D) float, m; limit: (Q,) float, m²
    (None: no limit)."""
    psi_tree = np.ascontiguousarray(psi, dtype=float)
    node_min = np.empty(len(tree.start))
    _node_minima(psi_tree, tree.start, tree.stop, tree.left, tree.right, node_min)
    queries = np.ascontiguousarray(queries, dtype=float)
    if limit is None:
        limit = np.full(len(queries), np.inf)
    limit = np.ascontiguousarray(limit, dtype=float)
    out = np.full((len(queries), k), -1, dtype=np.int64)
    values = np.empty(k)
    stack = np.empty(STACK, dtype=np.int64)
    for s in range(0, len(queries), QUERY_CHUNK):
        _least(tree.points, psi_tree, tree.start, tree.stop, tree.left, tree.right, tree.lo,
               tree.hi, node_min, queries[s:s + QUERY_CHUNK], limit[s:s + QUERY_CHUNK],
               out[s:s + QUERY_CHUNK], values, stack)
    found = out >= 0
    out[found] = tree.order[out[found]]
    return out


@compiled
def _boxes(points: np.ndarray, start: np.ndarray, stop: np.ndarray, lo: np.ndarray,
           hi: np.ndarray) -> None:
    for node in range(len(start)):
        for d in range(points.shape[1]):
            lo[node, d] = np.inf
            hi[node, d] = -np.inf
        for p in range(start[node], stop[node]):
            for d in range(points.shape[1]):
                lo[node, d] = min(lo[node, d], points[p, d])
                hi[node, d] = max(hi[node, d], points[p, d])


@compiled
def _node_minima(psi: np.ndarray, start: np.ndarray, stop: np.ndarray, left: np.ndarray,
                 right: np.ndarray, node_min: np.ndarray) -> None:
    """Each node's least psi; children come after their parent, so in reverse order."""
    for node in range(len(start) - 1, -1, -1):
        if left[node] < 0:
            best = np.inf
            for p in range(start[node], stop[node]):
                best = min(best, psi[p])
            node_min[node] = best
        else:
            node_min[node] = min(node_min[left[node]], node_min[right[node]])


@compiled
def _bound(node_min: np.ndarray, lo: np.ndarray, hi: np.ndarray, node: int,
           a: np.ndarray) -> float:
    """A lower bound of psi_j - 2 a·x_j over the node: its least psi less the largest
    2 a·x over its box."""
    reach = 0.0
    for d in range(len(a)):
        reach += max(a[d] * lo[node, d], a[d] * hi[node, d])
    return node_min[node] - 2.0 * reach


@compiled
def _least(points: np.ndarray, psi: np.ndarray, start: np.ndarray, stop: np.ndarray,
           left: np.ndarray, right: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           node_min: np.ndarray, queries: np.ndarray, limit: np.ndarray, out: np.ndarray,
           values: np.ndarray, stack: np.ndarray) -> None:
    k = out.shape[1]
    dim = points.shape[1]
    for q in range(len(queries)):
        a = queries[q]
        count = 0
        cutoff = limit[q]
        top = 0
        stack[0] = 0
        while top >= 0:
            node = stack[top]
            top -= 1
            if _bound(node_min, lo, hi, node, a) >= cutoff:
                continue
            if left[node] < 0:
                for p in range(start[node], stop[node]):
                    g = psi[p]
                    for d in range(dim):
                        g -= 2.0 * a[d] * points[p, d]
                    if g >= cutoff:
                        continue
                    slot = count if count < k else k - 1  # insert g in order
                    while slot > 0 and values[slot - 1] > g:
                        values[slot] = values[slot - 1]
                        out[q, slot] = out[q, slot - 1]
                        slot -= 1
                    values[slot] = g
                    out[q, slot] = p
                    if count < k:
                        count += 1
                    if count == k:
                        cutoff = min(limit[q], values[k - 1])
            else:
                near, far = left[node], right[node]
                if _bound(node_min, lo, hi, far, a) < _bound(node_min, lo, hi, near, a):
                    near, far = far, near
                stack[top + 1] = far  # the nearer child is looked at first
                stack[top + 2] = near
                top += 2
