"""Synchronised straight lines (CAPT's motion): which UAVs provably need no search.

When every UAV flies the straight line from its start to its assigned target at its own
constant speed, all arriving together, the relative position of two UAVs moves on a
straight line too, so their least distance over the whole transition is the closed-form
distance from the origin to a segment (`geometry.distance.min_distance_over_step`, the
transition taken as one step). A UAV whose least distance to every other is at least the
separation, and whose line keeps its clearance from the static obstacles, is provably safe
on that line; only the others need the planner's search (Turpin, Michael and Kumar's
condition holds for every pair after a least-squared-distance assignment; this check holds
each pair to it directly, for any assignment).

The pairs come from a broad phase (k-d tree pair lists of the swarm at slices of the
transition a separation's worth of motion apart, in the frame that moves with the swarm's
common motion), never the N x N pair table, and the broad phase keeps every pair that
comes within `radius` (tests hold it equal to every pair at small N, a block flown as one
included).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import (
    min_distance_nd,
    min_distance_over_step,
    min_distance_xy,
    pair_differences,
)


def synchronised_separations(start: np.ndarray, targets: np.ndarray, radius: float
                             ) -> np.ndarray:
    """Each UAV's least distance to any other over the synchronised straight-line
    transition start -> targets, m: (N,) float (inf for a UAV that comes within `radius`
    of no other; a value above `radius` may exceed the true one, which is all a check at
    `radius` needs). start, targets: (N, D) float, m, row i UAV i's start and target;
    radius: m, > 0."""
    start = np.asarray(start, dtype=float)
    move = np.asarray(targets, dtype=float) - start
    n = len(start)
    out = np.full(n, np.inf)
    if n < 2:
        return out
    # The broad phase in the frame that moves with the swarm's common motion (the middle
    # of the moves' range, per axis): every pair's relative motion is the same in any
    # frame, and a swarm that translates as it changes shape moves little in its own
    # (a grid flown 10 m as a block: one slice instead of 8, and an eighth of the pairs).
    # Between two slices a UAV moves at most `longest / slices`, so two UAVs within
    # `radius` at some time are within radius + 2 longest / slices at the slice before it;
    # the slack of 1e-9 radius covers the rounding of the slices' positions.
    own = move - 0.5 * (move.min(axis=0) + move.max(axis=0))
    longest = float(np.linalg.norm(own, axis=1).max())
    slices = max(1, math.ceil(longest / radius))
    reach = radius * (1.0 + 1e-9) + 2.0 * longest / slices
    found = []
    for k in range(slices + 1):
        found.append(cKDTree(start + (k / slices) * own).query_pairs(
            reach, output_type="ndarray"))
    # a pair found at several slices is scored once a slice: the least is the same, and
    # that costs less than sorting the list to drop the repeats
    pairs = np.vstack(found)
    if not len(pairs):
        return out
    i, j = pairs[:, 0], pairs[:, 1]
    rel, way = pair_differences(start, i, j), pair_differences(move, i, j)
    d = min_distance_xy(*rel, *way) if len(rel) == 2 else min_distance_nd(
        np.stack(rel, axis=-1), np.stack(way, axis=-1))
    np.minimum.at(out, i, d)
    np.minimum.at(out, j, d)
    return out


def needs_search(start: np.ndarray, targets: np.ndarray, separation: float,
                 obstacle_centers: np.ndarray | None = None,
                 obstacle_keep: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: the UAVs whose synchronised straight line comes closer than `separation`
    (m) to another's, or closer than `obstacle_keep` (M,) m to a static obstacle's centre
    (M, D) m; the others fly their lines provably safely."""
    start = np.asarray(start, dtype=float)
    close = synchronised_separations(start, targets, separation) < separation
    if obstacle_centers is not None and len(obstacle_centers):
        move = np.asarray(targets, dtype=float) - start
        rel = start[:, None, :] - np.asarray(obstacle_centers, dtype=float)[None, :, :]
        gap = min_distance_over_step(rel, move[:, None, :])
        close |= (gap < np.asarray(obstacle_keep, dtype=float)[None, :]).any(axis=1)
    return close
