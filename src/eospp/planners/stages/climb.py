"""Over or around: which UAVs of a 3D step fly over the buildings in their way.

The guide stage's 3D field routes round the buildings' footprints (`Guidance.anchors_3d`).
A building can also be flown over when its top, plus the clearance and the field's
inflation (the crossing height), stays below the ceiling less the clearance: the UAV is
above that height before it reaches the footprint (inflated as in the field) and may
descend once past it. For a UAV whose straight horizontal line to its target crosses only
such buildings, two lower-bound-like times are compared, and the sooner is flown:

- round: the field's horizontal path at the top speed s, the climb or descent dz to the
  target at the vertical speed v: max(hypot(L_round, dz) / s, |dz| / v);
- over: the straight horizontal line L, up to the crossing height h and down to the
  target, V = (max(h, z) - z) + |max(h, z) - z_target|: max(hypot(L, V) / s, V / v).

A UAV that flies over keeps flying over while it can (`committed`): the climb it made is
spent, and a fresh comparison on the way (near a slot round the wall, or inside a
footprint's inflated disc, where the field's value is charged for the way out of the disc)
could undercut it and turn the UAV back down before the wall. The cost-to-go
of a UAV that could fly over is s times the time of the way it flies (m), round or over.
Along that way it does not rise: flying over, the buildings the straight line crosses only
drop out (the line to a fixed target from a point moving along it is a part of it), so h
does not grow, and a step along the line or up towards h shortens L or V; flying round,
the round time drops as the field's does; a switch to over is to a sooner time. That is
what the escape stage's progress measure needs. A building too tall to clear, on the
straight line, leaves the UAV to the footprint field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import closest_approach
from eospp.problem.step import StepProblem

LIFT_ROOM = 0.5  # m, a lifted crossing height stays this far under the ceiling's clearance


@dataclass(frozen=True)
class Climb:
    """The step's choice for the UAVs in `rows` (K,) int, those the footprint field routes
    round: `over` (K,) bool, flying over; `height` (K,) m, the crossing height (top +
    clearance + inflation of the highest building the straight line crosses; nan where
    not over); `cost` (K,) m, s times the time of the way flown where flying over is
    possible, nan elsewhere (the footprint field's cost-to-go stands)."""

    rows: np.ndarray
    over: np.ndarray
    height: np.ndarray
    cost: np.ndarray


def over_or_around(problem: StepProblem, rows: np.ndarray, around: np.ndarray,
                   inflation: float, committed: np.ndarray | None = None,
                   lift: np.ndarray | None = None) -> Climb:
    """Over or round for the UAVs `rows` (K,) int of a 3D step with buildings, whose
    horizontal path round the footprints is `around` (K,) m; inflation: m, the field's,
    added to every footprint's radius and clearance and to the crossing height;
    committed: (K,) bool, the UAVs that flew over last step (they go on while they can);
    lift: (K,) m, added to each UAV's crossing height (`lifts`; kept below the ceiling
    less the clearance; None: none)."""
    assert problem.cylinder_centers is not None and problem.cylinder_radii is not None \
        and problem.cylinder_z is not None
    k = len(rows)
    over = np.zeros(k, dtype=bool)
    height = np.full(k, np.nan)
    cost = np.full(k, np.nan)
    if not k:
        return Climb(rows, over, height, cost)
    clearance = problem.cylinder_clearance
    pos, tgt = problem.positions[rows], problem.targets[rows]
    way = tgt[:, :2] - pos[:, :2]  # (K, 2) m
    rel = pos[:, None, :2] - problem.cylinder_centers[None]  # (K, C, 2) m
    _, gap = closest_approach(rel, way[:, None, :])  # (K, C) m, centre to the straight line
    crossed = gap < (problem.cylinder_radii + clearance + inflation)[None]
    top = problem.cylinder_z[:, 1] + clearance + inflation  # (C,) m, crossing heights
    ceiling = problem.bounds[2, 1] - clearance
    tall = top >= ceiling
    able = crossed.any(axis=1) & ~(crossed & tall[None]).any(axis=1)
    if not able.any():
        return Climb(rows, over, height, cost)
    h = np.max(np.where(crossed, top[None], -np.inf), axis=1)  # (K,) m
    if lift is not None:
        h = np.minimum(h + lift, np.maximum(h, ceiling - LIFT_ROOM))
    z, zt = pos[:, 2], tgt[:, 2]
    peak = np.maximum(h, z)
    climb = (peak - z) + np.abs(peak - zt)  # (K,) m, up and down flying over
    speed = _top_speeds(problem)[rows]  # (K,) m/s
    vertical = _vertical_speeds(problem, speed, rows)  # (K,) m/s
    flat = np.hypot(*way.T)
    t_over = _time(flat, climb, speed, vertical)
    t_round = _time(around, np.abs(zt - z), speed, vertical)
    keep = np.zeros(k, dtype=bool) if committed is None else committed
    over = able & ((t_over < t_round) | keep)
    height = np.where(over, h, np.nan)
    cost = np.where(able, speed * np.where(over, t_over, t_round), np.nan)
    return Climb(rows, over, height, cost)


def lifts(positions: np.ndarray, rows: np.ndarray, d_uav: float) -> np.ndarray:
    """(K,) m: how far above the lowest UAV of its column each of the UAVs `rows` (K,) int
    is (positions (N, 3) m; a column: the UAVs of `rows` less than d_uav apart across).
    Added to the crossing height, a layered swarm crosses in its layers: at one height
    the UAVs of a column would have to pass the top one by one, each waiting under the
    one before (a 3 x 3 x 2 block over a wall: its lower layer reached the height up to
    17 steps after its climb's time)."""
    lift = np.zeros(len(rows))
    if len(rows) < 2:
        return lift
    z = positions[rows, 2]
    pairs = cKDTree(positions[rows, :2]).query_pairs(d_uav, output_type="ndarray")
    if not len(pairs):
        return lift
    i, j = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1],
                                                                       pairs[:, 0]])
    np.maximum.at(lift, i, z[i] - z[j])  # the column-mate farthest below
    return lift


def over_anchors(problem: StepProblem, climb: Climb, ahead: float) -> np.ndarray:
    """(K', 3) m: the anchors of the UAVs that fly over (climb.rows[climb.over]), `ahead`
    m along the straight horizontal line to the target (the target nearer), at the crossing
    height while below it, else where the straight descent or climb to the target reaches
    there but not below the crossing height."""
    rows = climb.rows[climb.over]
    h = climb.height[climb.over]
    pos, tgt = problem.positions[rows], problem.targets[rows]
    way = tgt[:, :2] - pos[:, :2]
    flat = np.hypot(*way.T)
    step = np.minimum(ahead, flat)
    frac = np.divide(step, flat, out=np.ones_like(flat), where=flat > 0.0)
    z = pos[:, 2] + frac * (tgt[:, 2] - pos[:, 2])
    return np.column_stack([pos[:, :2] + frac[:, None] * way, np.maximum(z, h)])


def _time(flat: np.ndarray, rise: np.ndarray, speed: np.ndarray, vertical: np.ndarray
          ) -> np.ndarray:
    """(K,) s: flat (K,) m at the top speed (K,) m/s and rise (K,) m at the vertical speed
    (K,) m/s, as the sides of one motion (inf for a rise with no vertical speed)."""
    slow = np.divide(rise, vertical, out=np.where(rise > 0.0, np.inf, 0.0),
                     where=vertical > 0.0)
    return np.maximum(np.hypot(flat, rise) / np.maximum(speed, 1e-12), slow)


def _top_speeds(problem: StepProblem) -> np.ndarray:
    """(N,) m/s: each UAV's top speed."""
    if problem.speed_table is not None:
        return problem.speed_table.max(axis=1)
    return np.full(problem.size, float(problem.speed_levels.max()))


def _vertical_speeds(problem: StepProblem, speed: np.ndarray, rows: np.ndarray
                     ) -> np.ndarray:
    """(K,) m/s: the climb rate of the UAVs `rows`, at most their top speeds (K,) m/s."""
    v = problem.max_vertical_speed
    if v is None:
        return speed
    v = np.asarray(v, dtype=float)
    return np.minimum(v[rows] if v.ndim else np.full(len(rows), float(v)), speed)
