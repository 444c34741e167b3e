"""Helpers shared by the velocity-commanding peers (ORCA, CBF, CAPT).

These planners produce continuous velocities. A `Plan` carries them as `speeds` (m/s, any
value in [0, s_max]) and `headings` (and, in 3D, `elevations`); the simulator executes
`Plan.velocities`, and the metrics read only executed positions. `levels` then holds the
nearest speed level, kept for the record and for anything that indexes `speed_levels` with
it, never executed.
"""

from __future__ import annotations

import numpy as np

from eospp.geometry.heading import angles
from eospp.observation import Observation, Plan
from eospp.planners.base import commanded_violation


def preferred_velocities(positions: np.ndarray, targets: np.ndarray,
                         s_max: float | np.ndarray, tau: float) -> np.ndarray:
    """(N, D) m/s: straight at the target at s_max (a number, or (N,) m/s each UAV's own),
    slowing to land on it within one step (positions, targets: (N, D) m)."""
    gap = targets - positions
    dist = np.linalg.norm(gap, axis=1)
    speed = np.minimum(s_max, dist / tau)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(dist[:, None] > 0.0, gap / dist[:, None], 0.0)
    return unit * speed[:, None]


def nearest_levels(speeds: np.ndarray, speed_levels: np.ndarray) -> np.ndarray:
    """(N,) int: index of the speed level closest to each speed (for the record);
    speed_levels: (L,), or (N, L) each UAV's own."""
    table = speed_levels if np.ndim(speed_levels) == 2 else speed_levels[None, :]
    return np.argmin(np.abs(speeds[:, None] - table), axis=1)


def velocity_plan(velocities: np.ndarray, observation: Observation, feasible: bool = True,
                  message: str = "") -> Plan:
    """A plan executing `velocities` as they are: (N, D) m/s, speeds continuous; in 3D
    the plan carries each velocity's elevation φ = atan2(v_z, |v_xy|).

    `levels` holds the nearest speed level only for the record; the simulator executes
    `speeds` and `headings` (Plan.velocities), and the metrics never read `levels`.
    """
    speeds = np.linalg.norm(velocities, axis=1)
    headings, elevations = angles(velocities)
    speed_levels = (observation.speed_table() if observation.mixed
                    else np.asarray(observation.limits.speed_levels, dtype=float))
    # `feasible`: the planner's own verdict (a solved QP) and the step's hard constraints
    # measured on the commanded velocities, as for every planner.
    feasible = feasible and commanded_violation(observation, speeds, headings,
                                                elevations) <= 0.0
    return Plan(levels=nearest_levels(speeds, speed_levels), headings=headings, speeds=speeds,
                feasible=bool(feasible), message=message, elevations=elevations)
