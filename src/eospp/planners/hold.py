"""Holds that hold: during a show's `hold` every UAV stays where the hold began.

While the world says the swarm holds its formation (`Observation.holding`), each UAV is
commanded the speed level and direction that bring it back to its hold point (its position
when the hold began) as closely as eq. (2) predicts, with the drift of the last step
(the wind, measured from the observed motion and the plant's flown velocity) taken into
account:

    c_i = (h_i − p_i) / τ − ŵ,   level k_i = argmin_k | |c_i| − s_k |,   direction c_i / |c_i|

ties going to the slower level, so that without wind every UAV is commanded hover (zero
speed), and under wind the smallest level that holds the point. The plan is used only when
it keeps every hard constraint of the step (`commanded_violation`, swept); otherwise the
wrapped planner plans the step as it would outside a hold (a moving obstacle, say).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eospp import portable
from eospp.geometry.heading import wrap_heading
from eospp.observation import Observation, Plan
from eospp.planners.base import Planner, commanded_violation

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
        return getattr(self.planner, name)

    def plan(self, observation: Observation) -> Plan:
        drift = self._drift(observation)
        self._last = (observation.step, observation.ids().copy(),
                      np.array(observation.positions, dtype=float))
        if not observation.holding:
            self._points = {}
            return self.planner.plan(observation)
        return self._hold(observation, drift)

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
        return (moved - observation.velocities[now]).mean(axis=0)

    def _hold(self, observation: Observation, drift: np.ndarray | None) -> Plan:
        ids = observation.ids()
        for uav, p in zip(ids.tolist(), observation.positions, strict=True):
            self._points.setdefault(uav, p.copy())
        points = np.array([self._points[uav] for uav in ids.tolist()])
        levels, headings, elevations = hold_controls(observation, points, drift)
        speeds = observation.speed_table()[np.arange(len(levels)), levels]
        if commanded_violation(observation, speeds, headings, elevations) > 0.0:
            return self.planner.plan(observation)
        return Plan(levels=levels, headings=headings, speeds=speeds, feasible=True,
                    message="hold", elevations=elevations)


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
