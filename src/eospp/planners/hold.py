"""Holds that hold: during a show's `hold` every UAV stays where the hold began.

**Settling.** Under acceleration limits a UAV cannot stop at once, so a hold only begins
once every UAV is on its point and at rest (the world waits for it), and before that, in a
leg that will be held (`Observation.settle`), each UAV within braking reach of its target
(its stopping distance plus a step at the top speed) is flown to a stop on it: of every
level and a fan of directions, the command whose flown velocity (the plant's map) leaves
the point where full braking would stop it nearest the target, a slower motion winning
near-ties (`stages.brake3d.stopping_controls`; in 3D also straight up and down). The ES
plans the others; the mixed plan is used only if it keeps every hard constraint of the step
with the braking guarantee (the step problem with `[dynamics]`).

**Holding.**
While the world says the swarm holds its formation (`Observation.holding`), each UAV is
commanded the speed level and direction that bring it back to its hold point (its position
when the hold began) as closely as eq. (2) predicts, with the drift of the last step
(the wind, measured from the observed motion and the plant's flown velocity) taken into
account:

    c_i = (h_i − p_i) / τ − ŵ,   level k_i = argmin_k | |c_i| − s_k |,   direction c_i / |c_i|

ties going to the slower level, so that without wind every UAV is commanded hover (zero
speed), and under wind the smallest level that holds the point. The plan is used only when
it keeps every hard constraint of the step (`keeps_constraints`); otherwise the wrapped
planner plans the step as it would outside a hold (a moving obstacle, say).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from eospp import portable
from eospp.geometry.heading import level_elevations, wrap_heading
from eospp.observation import SEPARATION_MARGIN, Observation, Plan
from eospp.planners.base import Planner, commanded_violation, step_arguments_3d
from eospp.planners.stages.brake3d import stopping_controls
from eospp.problem.step import StepProblem

HOLD_DRIFT = 0.05  # m, the most a UAV may wander from its hold point during a hold
HOLD_SPEED = 0.05  # m/s, the most a UAV may fly during a hold


class HoldingPlanner:
    """A planner that holds the formation during a show's holds and is `planner` otherwise;
    every other attribute (`name`, `assign`, ...) is the wrapped planner's."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self._points: dict[int, np.ndarray] = {}  # uav id -> (D,) m, where its hold began
        self._last: tuple[int, np.ndarray, np.ndarray] | None = None  # step, ids, positions

    def __getattr__(self, name: str) -> Any:
        if name == "planner":  # not set yet (a copy being built): no recursion
            raise AttributeError(name)
        return getattr(self.planner, name)

    def plan(self, observation: Observation) -> Plan:
        drift = self._drift(observation)
        self._last = (observation.step, observation.ids().copy(),
                      np.array(observation.positions, dtype=float))
        if not observation.holding:
            self._points = {}
            plan = self.planner.plan(observation)
            if observation.settle and observation.limits.dynamics is not None:
                plan = self._settle(observation, plan, drift)
            return plan
        return self._hold(observation, drift)

    def _settle(self, observation: Observation, plan: Plan, drift: np.ndarray | None
                ) -> Plan:
        """The plan with every UAV within braking reach of its target flown to a stop on
        it (module docstring), if that keeps every hard constraint; else `plan`."""
        if plan.assignment is not None:  # the targets the plan flies to
            observation = dataclasses.replace(
                observation, targets=observation.targets[plan.assignment])
        near, levels, headings, elevations = settle_controls(observation, drift)
        if not near.any():
            return plan
        levels = np.where(near, levels, plan.levels)
        headings = np.where(near, headings, plan.headings)
        if elevations is not None:
            planned = np.zeros(len(levels)) if plan.elevations is None else plan.elevations
            elevations = np.where(near, elevations, planned)
        if not keeps_constraints(observation, levels, headings, elevations):
            return plan
        speeds = observation.speed_table()[np.arange(len(levels)), levels]
        settled = dataclasses.replace(plan, levels=levels, headings=headings, speeds=speeds,
                                      elevations=elevations, feasible=True,
                                      message=f"{plan.message}; settle {int(near.sum())}")
        told = getattr(self.planner, "flown", None)
        if told is not None:  # what flew instead of its plan, for its drift estimate
            told(observation, settled)
        return settled

    def _drift(self, observation: Observation) -> np.ndarray | None:
        """(D,) float, m/s: what moved the UAVs over the last step beyond what the plant flew
        (eq. 2: the wind), averaged over the UAVs seen at both steps; None at the first."""
        if self._last is None or self._last[0] != observation.step - 1:
            return None
        _, ids, before = self._last
        _, now, then = np.intersect1d(observation.ids(), ids, assume_unique=True,
                                      return_indices=True)
        if len(now) == 0:
            return None
        moved = (observation.positions[now] - before[then]) / observation.limits.tau
        return (moved - np.asarray(observation.velocities)[now]).mean(axis=0)

    def _hold(self, observation: Observation, drift: np.ndarray | None) -> Plan:
        ids = observation.ids()
        for uav, p in zip(ids.tolist(), observation.positions, strict=True):
            self._points.setdefault(uav, p.copy())
        points = np.array([self._points[uav] for uav in ids.tolist()])
        levels, headings, elevations = hold_controls(observation, points, drift)
        speeds = observation.speed_table()[np.arange(len(levels)), levels]
        if not keeps_constraints(observation, levels, headings, elevations):
            return self.planner.plan(observation)
        return Plan(levels=levels, headings=headings, speeds=speeds, feasible=True,
                    message="hold", elevations=elevations)


def keeps_constraints(observation: Observation, levels: np.ndarray, headings: np.ndarray,
                      elevations: np.ndarray | None = None) -> bool:
    """Whether the controls keep every hard constraint of the step: swept separation and
    clearance, the workspace, and with acceleration limits the flown velocities and the
    braking guarantee (the step problem with `[dynamics]`; 3D: with its buildings and
    vertical speed limit)."""
    lim = observation.limits
    table = observation.speed_table()
    if lim.dynamics is None:
        speeds = table[np.arange(len(levels)), levels]
        return commanded_violation(observation, speeds, headings, elevations) == 0.0
    vertical = step_arguments_3d(observation, moving=True)
    problem = StepProblem.build(
        observation.positions, observation.targets, speed_table=table, tau=lim.tau,
        d_uav=lim.d_uav, bounds=observation.bounds,
        obstacle_centers=observation.obstacle_centers,
        obstacle_radii=observation.obstacle_radii,
        obstacle_velocities=observation.obstacle_velocities,
        obstacle_clearance=observation.obstacle_clearance, collision_check="swept",
        velocities=observation.velocities, dynamics=lim.dynamics,
        uav_radii=observation.uav_radii, separation_margin=SEPARATION_MARGIN, **vertical)
    e = level_elevations(elevations, len(levels), observation.dimension)
    return bool(problem.evaluate(levels[None, :], headings[None, :],
                                 None if e is None else e[None, :]).feasible[0])


def settle_controls(observation: Observation, drift: np.ndarray | None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """With acceleration limits: which UAVs are within braking reach of their targets
    (N,) bool, and the level (N,) int, heading (N,) rad and (3D, else None) elevation (N,)
    rad that fly each to a stop on its target (`stages.brake3d.stopping_controls`)."""
    lim = observation.limits
    assert lim.dynamics is not None and observation.velocities is not None
    climb = observation.vertical_speeds()  # None in 2D (no vertical to limit)
    return stopping_controls(observation.positions, observation.targets,
                             observation.velocities, observation.speed_table(), lim.dynamics,
                             lim.tau, drift, climb)


def hold_controls(observation: Observation, points: np.ndarray, drift: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The controls that keep each UAV at its hold point (module docstring).

    points: (N, D) float, m, the hold points; drift: (D,) float, m/s, the estimated wind
    (None: none). Returns levels (N,) int, headings (N,) rad in [0, 2π) and, in 3D,
    elevations (N,) rad (None in 2D).
    """
    tau = observation.limits.tau
    wind = np.zeros(observation.dimension) if drift is None else np.asarray(drift, float)
    need = (points - observation.positions) / tau - wind  # (N, D) m/s
    size = np.linalg.norm(need, axis=1)  # (N,) m/s
    table = observation.speed_table()  # (N, L) m/s
    error = np.abs(size[:, None] - table)  # (N, L): argmin takes the first, the slowest
    levels = np.argmin(error, axis=1).astype(np.int64)
    unit = np.where(size[:, None] > 0.0, need / np.where(size > 0.0, size, 1.0)[:, None], 0.0)
    headings = wrap_heading(portable.arctan2(unit[:, 1], unit[:, 0]))
    if observation.dimension == 2:
        return levels, headings, None
    elevations = portable.arcsin(np.clip(unit[:, 2], -1.0, 1.0))
    climb = observation.vertical_speeds()
    if climb is not None:  # as the planners fly it: |s sin φ| <= v_z,max
        speeds = table[np.arange(len(levels)), levels]
        most = np.where(speeds > 0.0, np.clip(climb / np.where(speeds > 0.0, speeds, 1.0),
                                              0.0, 1.0), 1.0)
        elevations = np.clip(elevations, -portable.arcsin(most), portable.arcsin(most))
    return levels, headings, elevations
