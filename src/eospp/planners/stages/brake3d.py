"""A 3D step under acceleration limits: the joint ES on the step problem's braking check,
seeded with each UAV's command that stops it nearest its anchor.

The coevolution's local terms predict eq. (1) (a UAV that changes its velocity at once), so
under `[dynamics]` a 3D step in a drift (of either preset; a calm one is the
coevolution's, judged by the braking check) is solved by the paper's joint ES on
`StepProblem`, whose terms fly the plant map and check the braking manoeuvre
(docs/dynamics.md). Its initial population starts with the plant-aware
seeds below, then the cheap layer's plan and hover, then uniform candidates.

`stopping_controls` (shared with the holds' settling, `planners.hold`): for every UAV
independently, of every speed level and the directions tried (straight at the target, a
fan of horizontal headings, straight up and down), the command whose flown velocity (the
plant's map, from the UAV's current velocity) leaves the point where full braking would
stop it nearest the target, a slower motion winning near-ties (`SLOWER`).
"""

from __future__ import annotations

import math

import numpy as np

from eospp import portable
from eospp.geometry.heading import angles_of, velocity, wrap_heading
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.es import MixedIntegerES
from eospp.optimizers.result import OptimizeResult
from eospp.planners.stages.search import anytime
from eospp.planners.stages.seed import level_table
from eospp.problem.dynamics import (
    Dynamics,
    achieved_velocity,
    braking_change,
    stopping_distance,
)
from eospp.problem.step import StepProblem

DIRECTIONS = 32  # horizontal headings tried per level, besides the one to the target
SLOWER = 0.1  # of the step's flown distance, added to a command's stop error


def stopping_controls(positions: np.ndarray, targets: np.ndarray, velocities: np.ndarray,
                      table: np.ndarray, dynamics: Dynamics, tau: float,
                      drift: np.ndarray | None = None,
                      climb: np.ndarray | float | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Each UAV's command that stops it nearest its target (module docstring).

    positions, targets, velocities: (N, D) float, m and m/s (velocities as the plant flew
    the last step); table: (N, L) float, m/s, each UAV's speed levels; drift: (D,) m/s
    added to the flown motion over the step (None: none); climb: m/s, 3D, the bound on
    |s sin φ| (float or (N,) float; None: none). Returns which UAVs are within braking
    reach of their targets (N,) bool (their stopping distance plus a step at their top
    speed), and the level (N,) int, heading (N,) rad and, in 3D, elevation (N,) rad (None
    in 2D) of each UAV's command.
    """
    pos, tgt = np.asarray(positions, float), np.asarray(targets, float)
    vel = np.asarray(velocities, float)
    n, levels = table.shape
    dim = pos.shape[1]
    wind = np.zeros(dim) if drift is None else np.asarray(drift, dtype=float)
    gap = np.linalg.norm(tgt - pos, axis=1)
    speed = np.linalg.norm(vel, axis=1)
    near = gap <= stopping_distance(speed, dynamics, tau, braking_change(vel, dynamics, tau)) \
        + table.max(axis=1) * tau
    way = tgt - pos
    fan = 2.0 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    if dim == 2:
        to_target = portable.arctan2(way[:, 1], way[:, 0])
        heading = np.concatenate([to_target[:, None], np.broadcast_to(fan, (n, DIRECTIONS))],
                                 axis=1)  # (N, H)
        elevation = None
    else:  # 3D adds straight up and down to the fan, not only a column
        psi, phi = angles_of(way)
        half = 0.5 * math.pi
        heading = np.concatenate([psi[:, None], np.broadcast_to(fan, (n, DIRECTIONS)),
                                  np.zeros((n, 2))], axis=1)
        elevation = np.concatenate([phi[:, None], np.zeros((n, DIRECTIONS)),
                                    np.full((n, 1), half), np.full((n, 1), -half)], axis=1)
    h = heading.shape[1]
    cand_l = np.repeat(np.arange(levels), h)[None, :].repeat(n, axis=0)  # (N, L·H)
    cand_h = np.tile(heading, (1, levels))
    cand_e = None if elevation is None else np.tile(elevation, (1, levels))
    s = np.take_along_axis(table, cand_l, axis=1)
    if climb is not None and cand_e is not None:  # as `StepProblem.flown_elevations` clips
        c = np.asarray(climb, dtype=float)
        ratio = np.divide(c if c.ndim == 0 else c[:, None], s, out=np.ones(s.shape),
                          where=s > 0.0)
        limit = portable.arcsin(np.minimum(ratio, 1.0))
        cand_e = np.clip(cand_e, -limit, limit)
    command = velocity(s, cand_h, cand_e)
    flown = achieved_velocity(vel[:, None, :], command, dynamics, tau)  # (N, L·H, D)
    after = pos[:, None, :] + tau * (flown + wind)
    size = np.linalg.norm(flown, axis=2)
    unit = flown / np.where(size > 0.0, size, 1.0)[..., None]
    stop = after + stopping_distance(size, dynamics, tau, braking_change(
        flown, dynamics, tau))[..., None] * unit
    cost = np.linalg.norm(stop - tgt[:, None, :], axis=2) + SLOWER * tau * size
    best = np.argmin(cost, axis=1)
    rows = np.arange(n)
    out_e = None if cand_e is None else cand_e[rows, best]
    return near, cand_l[rows, best].astype(np.int64), wrap_heading(cand_h[rows, best]), out_e


def braking_joint_3d(es: MixedIntegerES, problem: StepProblem, cheap: OptimizeResult | None,
                     budget: Budget, rng: np.random.Generator, deadline: Deadline
                     ) -> OptimizeResult:
    """The joint ES on a 3D step problem with `[dynamics]` (its targets the anchors, or
    the targets themselves for the fast preset), from the seeds of the module docstring;
    the better of its answer and the cheap layer's (`search.anytime`; cheap None: none,
    the ES's answer)."""
    assert problem.dynamics is not None and problem.velocities is not None
    n = problem.size
    _, levels, headings, elevations = stopping_controls(
        problem.positions, problem.targets, problem.velocities, level_table(problem),
        problem.dynamics, problem.tau, climb=problem.max_vertical_speed)
    assert elevations is not None
    population = es.initial_population(n, rng, dimension=3)
    assert population.elevations is not None
    seeds = [(levels, headings, elevations)]
    if cheap is not None:
        seeds.append((cheap.levels, cheap.headings,
                      np.zeros(n) if cheap.elevations is None else cheap.elevations))
    seeds.append((np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)))  # hover: brake
    for row, (lv, hd, el) in enumerate(seeds[:len(population)]):
        population.levels[row] = lv
        population.headings[row] = hd
        population.elevations[row] = el
    result = es.minimize(problem, budget, rng, initial=population, deadline=deadline)
    return result if cheap is None else anytime(result, cheap)
