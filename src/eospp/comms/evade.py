"""What a UAV that cannot prove a step free flies when hovering would be run into.

A decentralised UAV whose step is infeasible hovers: nobody moves into a space it cannot
prove free. A hover is safe from the neighbours (it pays no more than its place already
costs) but not from the world: a moving obstacle, which never yields, can run into a UAV
that stands still. `evade` picks, in that case only, the step that breaks the world's
constraints (obstacles and walls) least among the steps whose least distance over the step
to every neighbour's disc centre is no less than the hover's. Against a neighbour anywhere
in its disc (centre c(t), radius R) the worst-case separation at t is |p(t) − c(t)| − R, so
such a step's worst case over the step is never below the hover's: it is as safe as
hovering from every neighbour and safer from the world.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp import portable
from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Observation, Plan
from eospp.problem.step import StepProblem

HEADINGS = 64  # candidate headings per speed level, evenly spaced over the full turn


def evade(own: Observation, world_obstacles: int, hover: Plan,
          strict: np.ndarray) -> Plan | None:
    """The step UAV `own` flies instead of `hover` (a one-UAV plan of speed 0), or None
    when the hover keeps the world's constraints or no candidate breaks them less.

    own: the UAV's own observation (one UAV), its first `world_obstacles` obstacles the
    world's, the rest its neighbours' discs (moving, clearance d_uav); strict: (J,) bool,
    the discs that must be kept clear (those of neighbours with the right of way, which
    count on this UAV hovering or keeping clear). The candidates are every speed level at
    `HEADINGS` headings; among those whose swept distance to every other disc's centre is
    at least the hover's (or that keep its clearance) and that keep the clearance of every
    strict disc, the one of least world violation (m), then nearest its target at the
    step's end. A strict disc the UAV already stands inside at the step's start (a
    neighbour with the right of way fleeing the same obstacle) is kept as the others are,
    no nearer than the hover: the moving obstacle hits a hover for sure, the neighbour is
    somewhere in its disc."""
    levels, headings = candidates(own, hover.headings[0])
    violation = world_violation(own, world_obstacles, levels, headings)  # (P,) m
    if violation[0] <= 0.0:
        return None
    lim = own.limits
    speeds = np.asarray(lim.speed_levels)[levels]
    step = displacements(own, levels, headings)
    centers = own.obstacle_centers[world_obstacles:]  # (J, 2) m
    need = own.obstacle_radii[world_obstacles:] + own.obstacle_clearance[world_obstacles:]
    drift = lim.tau * own.obstacle_velocities[world_obstacles:]  # (J, 2) m, the discs' step
    start = own.positions[0] - centers  # (J, 2) m
    swept = min_distance_over_step(start[None, :, :], step[:, None, :] - drift)  # (P, J) m
    still = min_distance_over_step(start, -drift)  # (J,) m, the hover's
    inside = np.linalg.norm(start, axis=1) < need - 1e-9  # (J,) the hover starts inside
    kept = strict & ~inside  # strict discs kept clear: all but those already inside
    no_nearer = (swept >= np.where(kept, need, np.minimum(still, need)) - 1e-9).all(axis=1)
    end = own.positions[0] + step
    rank = np.lexsort((np.linalg.norm(end - own.targets[0], axis=1),
                       np.where(no_nearer, violation, np.inf)))
    best = int(rank[0])
    if best == 0 or not no_nearer[best] or not violation[best] < violation[0]:
        return None
    return dataclasses.replace(hover, levels=levels[best:best + 1],
                               headings=headings[best:best + 1], speeds=speeds[best:best + 1],
                               message="evades: a hover breaks the world's constraints")


def candidates(own: Observation, heading: float) -> tuple[np.ndarray, np.ndarray]:
    """The hover (level 0 at `heading`, rad) first, then every moving speed level at
    `HEADINGS` headings: levels (P,) int and headings (P,) rad."""
    lim = own.limits
    levels = np.repeat(np.arange(1, len(lim.speed_levels)), HEADINGS)
    headings = np.tile(np.linspace(0.0, 2 * np.pi, HEADINGS, endpoint=False),
                       len(lim.speed_levels) - 1)
    return np.concatenate([[0], levels]), np.concatenate([[heading], headings])


def world_violation(own: Observation, world_obstacles: int, levels: np.ndarray,
                    headings: np.ndarray) -> np.ndarray:
    """(P,) m: how far each one-UAV step (levels (P,) int, headings (P,) rad) breaks the
    world's constraints (the first `world_obstacles` obstacles of `own`, and its walls),
    over the swept motion; 0 where it keeps them."""
    lim = own.limits
    world = StepProblem.build(
        own.positions, own.targets, speed_levels=np.asarray(lim.speed_levels), tau=lim.tau,
        d_uav=lim.d_uav, bounds=own.bounds,
        obstacle_centers=own.obstacle_centers[:world_obstacles],
        obstacle_radii=own.obstacle_radii[:world_obstacles],
        obstacle_velocities=own.obstacle_velocities[:world_obstacles],
        obstacle_clearance=own.obstacle_clearance[:world_obstacles], collision_check="swept")
    return world.evaluate(levels[:, None], headings[:, None]).violation


def displacements(own: Observation, levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(P, 2) m: each one-UAV step's displacement over τ by eq. (1)."""
    lim = own.limits
    speeds = np.asarray(lim.speed_levels)[levels]
    return lim.tau * speeds[:, None] * np.stack([portable.cos(headings),
                                                 portable.sin(headings)], axis=1)
