"""The promise a moving UAV's word carries: no sharp turn at speed in the step after it.

Every UAV decides its step at the same instant as its neighbours, so a word, however
fresh, says nothing of the step being planned: without a promise the neighbour can be
anywhere within s_max · (t − until) of `next`, turned back at full speed. A UAV that
moves announces instead that its velocity u in the step after `until` lies in the ball
of radius b about b · v̂ (v: the velocity it flies now, v̂ = v / |v|), with
b = s_max / (2 cos `TURN`): the ball through the hover (u = 0) and the full-speed
velocities `TURN` to either side of v. It may keep on, slow down, hover, or turn at
speed s by θ where s ≤ 2 b cos θ (up to `TURN` at s_max, a right angle only hovering),
never turn back. The hover is in the ball, so the tie rule and the safety argument's
hover stay open to it; what the neighbours gain is the half of the disc behind the hover
point: a follower keeps d_uav from where its leader can stop, not from where it could
fly back to.

The places a promising neighbour can be at t ≥ until are the disc about
next + b v̂ · min(t − until, τ) of radius b · min(t − until, τ) + s_max · max(t − until − τ, 0)
(`place`): the Minkowski sum of the promised step's ball and the free reach after it. A
UAV's own command breaks no promise it made (`keeps`); a planned step that would is
replaced by the best that keeps it (`comply`). In a world whose obstacles move no UAV
promises (`DecentralisedPlanner`): an obstacle never yields, and can force the turn the
promise rules out.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eospp import portable
from eospp.comms.evade import candidates, displacements, world_violation
from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Observation, Plan

TURN = math.pi / 6  # rad: a UAV at full speed may turn this much in the promised step (45°
# flew wind run 1 in 93 steps and crossing run 1 in 184: docs/decentralised.md)


def bound(s_max: float) -> float:
    """m/s: the radius b of the promised velocity ball, about b · v̂."""
    return s_max / (2.0 * float(portable.cos(TURN)))


def keeps(velocities: np.ndarray, direction: np.ndarray, radius: float) -> np.ndarray:
    """(P,) bool: whether each velocity ((P, D) m/s) lies in the ball of `radius` (m/s)
    about radius · `direction` ((D,) unit vector): |u|² ≤ 2 · radius · u · v̂."""
    return (np.einsum("pd,pd->p", velocities, velocities)
            <= 2.0 * radius * velocities @ direction + 1e-9)


def place(nxt: np.ndarray, velocity: np.ndarray, radius: np.ndarray, until: np.ndarray,
          t: float, tau: float, s_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a neighbour whose word promised can be at t ≥ until: its word's `next`
    ((J, D) m, reached at `until`, (J,) s), `velocity` ((J, D) m/s, non-zero) and promised
    `radius` ((J,) m/s); centres (J, D) m and radii (J,) m. The promised step is
    [until, until + τ]; after it the neighbour is free (s_max)."""
    late = np.maximum(t - until, 0.0)  # s
    kept = np.minimum(late, tau)  # s of the promised step flown by t
    direction = velocity / np.linalg.norm(velocity, axis=1, keepdims=True)
    return (nxt + (radius * kept)[:, None] * direction,
            radius * kept + s_max * (late - kept))


def comply(own: Observation, world_obstacles: int, plan: Plan, direction: np.ndarray,
           radius: float) -> Plan:
    """The step UAV `own` flies instead of `plan` (one UAV) when `plan` breaks its promise
    (the ball of `radius` m/s about radius · `direction`, (D,) unit vector): of the hover
    and every speed level at the candidate headings of `eospp.comms.evade.candidates`,
    those in the ball that keep every neighbour's disc (the obstacles of `own` after the
    first `world_obstacles`) clear over the swept motion; the one of least world violation,
    then nearest the planner's own step at the step's end (its intent, which its horizon
    chose: nearest the target instead, a UAV kept straight at full speed into the
    crossing obstacle's way); the hover when none is."""
    lim = own.limits
    levels, headings = candidates(own, plan.headings[0])
    step = displacements(own, levels, headings)  # (P, D) m
    ok = keeps(step / lim.tau, direction, radius)
    centers = own.obstacle_centers[world_obstacles:]  # (J, D) m
    need = own.obstacle_radii[world_obstacles:] + own.obstacle_clearance[world_obstacles:]
    drift = lim.tau * own.obstacle_velocities[world_obstacles:]  # (J, D) m
    start = own.positions[0] - centers
    swept = min_distance_over_step(start[None, :, :], step[:, None, :] - drift)  # (P, J) m
    ok &= (swept >= need - 1e-9).all(axis=1)
    best, feasible = 0, False  # the hover
    if ok.any():
        violation = np.where(ok, world_violation(own, world_obstacles, levels, headings),
                             np.inf)
        wanted = lim.tau * plan.velocities[0]  # (D,) m, the planner's step
        best = int(np.lexsort((np.linalg.norm(step - wanted, axis=1), violation))[0])
        feasible = bool(violation[best] <= 0.0)
    speeds = np.asarray(lim.speed_levels)[levels]
    return dataclasses.replace(plan, levels=levels[best:best + 1],
                               headings=headings[best:best + 1], speeds=speeds[best:best + 1],
                               feasible=feasible,
                               message="keeps its promise: no sharp turn at speed")
