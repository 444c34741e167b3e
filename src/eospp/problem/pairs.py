"""How many UAV pairs a step may interact in: the bound that N UAVs keeping d_uav apart can
reach (`packing_pairs`), a grid bound of the pairs within a radius that never costs O(N²)
(`_pair_bound`), and the error `StepProblem.build` raises rather than list more pairs than
it was allowed (`TooManyPairs`).
"""

from __future__ import annotations

import itertools

import numpy as np

DENSE_PAIRS_UP_TO = 64  # UAVs; above this, candidate pairs come from a k-d tree
MAX_PAIRS_PER_UAV = 32  # the pair list a planner builds within a step's budget, per UAV on
# average: at the paper's limits a swarm that keeps d_uav has at most 14 (disc packing,
# `packing_pairs`), so only a swarm already in violation (or a far smaller d_uav) exceeds it


class TooManyPairs(Exception):
    """The step has more interacting UAV pairs than `StepProblem.build` was allowed to list
    (co-located UAVs: N² / 2 pairs); raised before any pair is listed."""

    def __init__(self, pairs: int, limit: int):
        super().__init__(f"{pairs} interacting UAV pairs, more than the {limit} allowed")
        self.pairs, self.limit = pairs, limit


def packing_pairs(n: int, radius: float, d_uav: float, dimension: int = 2) -> int:
    """Most UAV pairs within `radius` of each other that N UAVs at least d_uav apart can
    have: discs (balls in 3D) of radius d_uav / 2 around a UAV's neighbours are disjoint and
    lie within radius + d_uav / 2 of it, as does its own: at most
    ((2 radius + d_uav) / d_uav)^D − 1, and never more than all N (N − 1) / 2 pairs."""
    every = n * (n - 1) // 2
    ratio = (2.0 * radius + d_uav) / d_uav
    if not ratio < float(max(n, 1)) ** (1.0 / dimension):  # the packing allows them all
        return every
    return min(every, n * (int(ratio ** dimension) - 1) // 2)


def _pair_bound(positions: np.ndarray, radius: float) -> int:
    """An upper bound of the pairs within `radius` (m), from a grid of cells of that side:
    such a pair lies in one cell or two adjacent ones. O(N log N), never O(N²). positions:
    (N, D) float, m, D = 2 or 3."""
    cell = np.floor((positions - positions.min(axis=0)) / radius).astype(np.int64)
    dim = positions.shape[1]
    stride = np.ones(dim, dtype=np.int64)  # mixed radix of the shifted cells, last axis fastest
    for k in range(dim - 2, -1, -1):
        stride[k] = stride[k + 1] * (int(cell[:, k + 1].max()) + 3)
    key = ((cell + 1) * stride).sum(axis=1)
    keys, counts = np.unique(key, return_counts=True)
    near = np.zeros(len(keys), dtype=np.int64)
    for offset in itertools.product((-1, 0, 1), repeat=dim):
        k = keys + int(np.dot(offset, stride))
        at = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
        near += np.where(keys[at] == k, counts[at], 0)
    return int((counts * (near - 1)).sum()) // 2
