"""What a UAV flies when the planner's discs block every step but the places its
neighbours can really be do not.

The planner keeps a UAV clear of each lower-id neighbour's reachable set posed as a disc
of one radius R over the whole step: R = s_max · (now + τ − until), the reach at the
step's end, about `next` − v · (now + τ − t) at instant t. The places the neighbour can
really be at t, once its word is spent (until <= now), are the smaller disc of radius
s_max · (t − until) about `next`. For a straight step of speed at most s_max the margin
|p(t) − next| − s_max · (t − until) never grows over the step (its rate is at most the
UAV's speed minus s_max), so the step keeps d_uav from every such place at every instant
exactly when it keeps d_uav + R from `next` at the step's end (`clear_at_end`). The disc
is sound but wider at the step's start, where a UAV standing less than d_uav + R from its
centre finds no step at all (a jam), though the neighbour's true reach there is
s_max · (now − until) and moving away is safe. `sidestep` flies, in that case, the step
nearest its target among those that keep the world's constraints, keep d_uav from each
spent word's reach at the step's end, and keep every other disc clear over the swept
motion as the planner's constraints do; so the pair's safety argument is the planner's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.comms.evade import candidates, displacements, world_violation
from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Observation, Plan


def clear_at_end(position: np.ndarray, step: np.ndarray, ends: np.ndarray,
                 reach: np.ndarray, clearance: float) -> np.ndarray:
    """(P,) bool: whether each step (displacement (P, D) m from `position`, (D,) m, of
    speed at most s_max) keeps `clearance` (m) from every place within `reach` ((J,) m,
    s_max · (now + τ − until)) of the spent words' `next` points (`ends`, (J, D) m) at the
    step's end, and so at every instant of the step."""
    end = position + step  # (P, D) m
    gap = np.linalg.norm(end[:, None, :] - ends[None, :, :], axis=2) - reach[None, :]
    return (gap >= clearance - 1e-9).all(axis=1)


def sidestep(own: Observation, world_obstacles: int, plan: Plan, spent: np.ndarray
             ) -> Plan | None:
    """The step UAV `own` flies instead of its planner's infeasible `plan`, or None when
    no moving step keeps every constraint.

    own: the UAV's own observation (one UAV), its first `world_obstacles` obstacles the
    world's, the rest its neighbours' discs (moving, clearance d_uav); spent: (J,) bool,
    the discs of lower-id neighbours whose word is spent (until <= now), kept clear at the
    step's end by their true reach (`clear_at_end`); the others are kept clear over the
    swept motion. The planner's own step is taken when it qualifies, otherwise the
    qualifying candidate of `eospp.comms.evade.candidates` nearest the target at the
    step's end."""
    lim = own.limits
    levels, headings = candidates(own, plan.headings[0])
    levels[0] = plan.levels[0]  # the planner's step first, then every moving candidate
    levels, headings = levels[levels > 0], headings[levels > 0]
    step = displacements(own, levels, headings)  # (P, 2) m
    centers = own.obstacle_centers[world_obstacles:]  # (J, 2) m
    radii = own.obstacle_radii[world_obstacles:]
    need = radii + own.obstacle_clearance[world_obstacles:]
    drift = lim.tau * own.obstacle_velocities[world_obstacles:]  # (J, 2) m, the discs' step
    start = own.positions[0] - centers  # (J, 2) m
    swept = min_distance_over_step(start[None, :, :], step[:, None, :] - drift)  # (P, J) m
    ok = ((swept >= need - 1e-9) | spent[None, :]).all(axis=1)
    ok &= clear_at_end(own.positions[0], step, (centers + drift)[spent], radii[spent],
                       lim.d_uav)
    ok &= world_violation(own, world_obstacles, levels, headings) <= 0.0
    if not ok.any():
        return None
    end = own.positions[0] + step
    distance = np.where(ok, np.linalg.norm(end - own.targets[0], axis=1), np.inf)
    first = plan.levels[0] > 0 and ok[0]
    best = 0 if first else int(np.argmin(distance))
    return dataclasses.replace(plan, levels=levels[best:best + 1],
                               headings=headings[best:best + 1],
                               speeds=np.asarray(lim.speed_levels)[levels[best:best + 1]],
                               feasible=True, message="sidesteps: the discs block every step,"
                               " the neighbours' reach does not")
