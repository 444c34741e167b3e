"""A lower bound from a moving obstacle's swept cut: a UAV must cross a line the obstacle
slides along, and may do so only where and when the obstacle leaves the line free.

The argument, for a UAV flying continuously at a ground speed of at most s (s_max, or the
fastest UAV's top speed, plus the largest recorded wind speed) and keeping clearance R =
r + d_obs (less CLEARANCE_SLACK) from every obstacle's centre at every instant (the swept
check: within a step the UAV and each obstacle move in straight lines), inside the
workspace:

1. **A crossing.** Take a line L = {P : n · P = c} with the UAV's start a strictly on one
   side and its target q at least the arrival tolerance on the other (every point within
   the tolerance of q is on that side). The UAV's path is continuous, so at some instant t
   it is at a point P of L inside the workspace; it flew from a to P, so s t >= |P − a|,
   and it still flies from P to within the tolerance of q, so s (T τ − t) >= |P − q| − tol.
   At t, |P − o_j(t)| >= R_j for every obstacle j.
2. **Cells.** Cut L inside the workspace into segments Y_i. For P in Y_i, |P − a| >= α_i
   = dist(a, Y_i) and |P − q| >= β_i = dist(q, Y_i). The keep-out disc of j at t is
   convex and open, so when it holds both ends of Y_i it holds all of Y_i and no P of Y_i is
   free: t lies outside the set B_i of instants at which some disc holds the whole cell. A
   static disc holds a cell always or never; a disc moving at constant velocity v_j holds
   an end E while |E − o_j(0) − t v_j| < R_j, one open interval of t (a quadratic), so it
   holds the cell in the intersection of its two ends' intervals. The earliest instant at
   or after α_i / s outside B_i is g_i (B_i is open: g_i is attained), and
   T τ >= min_i [g_i + (β_i − tol) / s].
3. **The swarm.** Each UAV-target pair gets the largest such time over the lines tried
   (each is a valid bound; 0 for a pair no line separates), and the bound is the least
   largest over the assignments (the bottleneck value: every assignment has a pair at least
   that long), or the fixed assignment's largest, in whole steps of τ.

Every obstacle's motion is taken from the record and must be constant in velocity there
(the scenario model's obstacles are); it is held beyond the record. Lines: for each
moving obstacle, LINES lines parallel to its velocity across its keep-out disc. Other
UAVs are ignored (each UAV alone), so the bound is valid, weaker; a run with safety or
workspace violations may beat it. Not covered: 3D, show sequences, more than MAX_PAIRS
UAV-target pairs, moving obstacles whose recorded velocity changes (left out: weaker), and
plants other than the kinematic one (`congestion_lower_bound` then skips it: a physics
plant's flown speed may pass its set-point's).
"""

from __future__ import annotations

import math

import numpy as np

CLEARANCE_SLACK = 1.0e-6  # m, taken off every keep-out radius (as `makespan_way`)
LINES = 9  # lines per moving obstacle, evenly across its keep-out disc's width
CELL = 0.02  # m, the length of a line's cells (at most MAX_CELLS of them)
MAX_CELLS = 4000  # cells a line is cut into
MAX_PAIRS = 64 ** 2  # UAV-target pairs up to which the bound is computed (above: 0)
STEADY = 1.0e-9  # m, how far a recorded frame may be from constant-velocity motion
_EDGE = 1.0e-9  # s, taken off each end of a blocked interval (rounding)


def constant_velocities(centers: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Each obstacle's velocity (M, 2) m/s from the recorded centres (T+1, M, 2) m and
    whether it holds over the whole record (M,) bool (a single frame: velocity 0, held)."""
    if len(centers) < 2:
        return np.zeros(centers.shape[1:]), np.ones(centers.shape[1], dtype=bool)
    step = centers[1] - centers[0]  # (M, 2) m
    k = np.arange(len(centers))[:, None, None]
    steady = np.all(np.abs(centers - (centers[0] + k * step)) <= STEADY * (1.0 + k), axis=(0, 2))
    return step / tau, steady


def _clip(n: np.ndarray, c: float, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The ends (2,) m of the part of the line n · P = c (n a unit (2,) vector) inside the
    workspace bounds (2, 2) m, or None when the line misses it."""
    along = np.array([-n[1], n[0]])
    base = c * n
    lo, hi = -math.inf, math.inf
    for axis in range(2):
        if abs(along[axis]) < 1e-15:
            if not bounds[axis, 0] <= base[axis] <= bounds[axis, 1]:
                return None
            continue
        t1 = (bounds[axis, 0] - base[axis]) / along[axis]
        t2 = (bounds[axis, 1] - base[axis]) / along[axis]
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    if not lo < hi:
        return None
    return base + lo * along, base + hi * along


def _held(ends: np.ndarray, o0: np.ndarray, v: np.ndarray, r: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """The open interval (lo, hi) (C,) s in which the disc of radius r centred at o0 + t v
    holds both ends of each cell (ends (C + 1, 2) m, cell i from ends[i] to ends[i + 1]);
    lo >= hi where it never does, (−inf, inf) where it always does (a static disc)."""
    rel = ends - o0  # (C + 1, 2)
    a = float(v @ v)
    if a == 0.0:
        inside = np.einsum("cd,cd->c", rel, rel) < r * r
        both = inside[:-1] & inside[1:]
        return np.where(both, -np.inf, 0.0), np.where(both, np.inf, 0.0)
    b = -2.0 * rel @ v
    cc = np.einsum("cd,cd->c", rel, rel) - r * r
    disc = b * b - 4.0 * a * cc
    root = np.sqrt(np.maximum(disc, 0.0))
    lo = np.where(disc > 0.0, (-b - root) / (2.0 * a), np.inf)
    hi = np.where(disc > 0.0, (-b + root) / (2.0 * a), -np.inf)
    return np.maximum(lo[:-1], lo[1:]) + _EDGE, np.minimum(hi[:-1], hi[1:]) - _EDGE


def _segment_distance(points: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(P, C) float, m: each of points (P, 2) m to each cell of ends (C + 1, 2) m."""
    p, seg = ends[:-1], ends[1:] - ends[:-1]  # (C, 2)
    rel = points[:, None, :] - p[None, :, :]  # (P, C, 2)
    t = np.clip(np.einsum("pcd,cd->pc", rel, seg) / np.einsum("cd,cd->c", seg, seg), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * seg[None], axis=2)


def line_times(n: np.ndarray, c: float, starts: np.ndarray, targets: np.ndarray,
               centers: np.ndarray, velocities: np.ndarray, keep: np.ndarray,
               bounds: np.ndarray, speed: float, tolerance: float) -> np.ndarray:
    """(N, K) float, s: for each start (N, 2) m and target (K, 2) m on opposite sides of the
    line n · P = c (n a unit (2,) vector), the least time in which a UAV flies from the one
    to within `tolerance` m of the other crossing the line only where no keep-out disc
    (centres (M, 2) m at t = 0, velocities (M, 2) m/s, radii keep (M,) m) holds it (module
    docstring, 1-2); 0 for pairs the line does not separate or a line outside the
    workspace bounds (2, 2) m. speed: m/s, the most ground speed."""
    out = np.zeros((len(starts), len(targets)))
    line = _clip(n, c, bounds)
    if line is None:
        return out
    s_off, t_off = starts @ n - c, targets @ n - c
    cross = (((s_off < 0.0)[:, None] & (t_off > tolerance)[None, :])
             | ((s_off > 0.0)[:, None] & (t_off < -tolerance)[None, :]))
    if not cross.any():
        return out
    length = float(np.linalg.norm(line[1] - line[0]))
    cells = min(MAX_CELLS, max(1, math.ceil(length / CELL)))
    ends = line[0] + np.linspace(0.0, 1.0, cells + 1)[:, None] * (line[1] - line[0])
    held = [_held(ends, o, v, float(r)) for o, v, r in zip(centers, velocities, keep,
                                                           strict=True)]
    t = _segment_distance(starts, ends) / speed  # (N, C) s, the earliest at each cell
    for _ in range(len(held)):  # chained intervals: at most one move per disc
        moved = t
        for lo, hi in held:
            moved = np.where((lo < moved) & (moved < hi), hi, moved)
        if np.array_equal(moved, t):
            break
        t = moved
    after = np.maximum(_segment_distance(targets, ends) - tolerance, 0.0) / speed  # (K, C)
    for u in np.flatnonzero(cross.any(axis=1)):
        best = np.min(t[u][None, :] + after, axis=1)  # (K,) s
        out[u] = np.where(cross[u] & np.isfinite(best), best, 0.0)  # inf: no free cell
        # ever (static discs wall the line off), the target unreachable: no claim
    return out


def pair_times(starts: np.ndarray, targets: np.ndarray, centers: np.ndarray,
               velocities: np.ndarray, keep: np.ndarray, bounds: np.ndarray, speed: float,
               tolerance: float) -> np.ndarray:
    """(N, K) float, s: for each start (N, 2) m and target (K, 2) m, the largest time over
    the lines tried (LINES parallel to each moving disc's velocity across its keep-out disc)
    that `line_times` gives; obstacles and the rest as `line_times` takes them."""
    best = np.zeros((len(starts), len(targets)))
    for j in np.flatnonzero(np.linalg.norm(velocities, axis=1) > 0.0):
        along = velocities[j] / np.linalg.norm(velocities[j])
        n = np.array([-along[1], along[0]])
        middle = float(n @ centers[j])
        for offset in keep[j] * np.linspace(-1.0, 1.0, LINES + 2)[1:-1]:
            times = line_times(n, middle + float(offset), starts, targets, centers, velocities,
                               keep, bounds, speed, tolerance)
            best = np.maximum(best, times)
    return best


def moving_cut_bound(starts: np.ndarray, targets: np.ndarray, goal: np.ndarray | None,
                     centers: np.ndarray, velocities: np.ndarray, keep: np.ndarray,
                     bounds: np.ndarray, speed: float, tau: float, tolerance: float) -> int:
    """Steps no run keeping the hard constraints can beat because a moving obstacle blocks a
    line its UAVs must cross (module docstring): starts (N, 2) m, targets (K, 2) m, goal (N,)
    int each UAV's target under a fixed assignment (None: any); obstacles as `line_times`
    takes them; 0 without a moving obstacle or above MAX_PAIRS pairs."""
    from eospp.problem.assignment import assign_bottleneck

    ends = targets if goal is None else targets[goal]
    if (not np.any(np.linalg.norm(velocities, axis=1) > 0.0) or len(starts) == 0
            or len(starts) * len(ends) > MAX_PAIRS):
        return 0
    best = pair_times(starts, ends, centers, velocities, keep, bounds, speed, tolerance)
    if goal is not None:
        seconds = float(np.diag(best).max())
    else:
        seconds = float(best[np.arange(len(starts)), assign_bottleneck(cost=best)].max())
    return max(math.ceil(seconds / tau - 1e-9), 0)
