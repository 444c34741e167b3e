"""CAPT-style peer (Turpin, Michael, Kumar 2014): assignment on squared distances and
synchronised straight lines, with no obstacle avoidance.

At the first step every UAV i is given its target by the Hungarian algorithm on squared
distances (the simulator asks `assign`, so success is judged on this assignment), and the
common arrival time is fixed, T = K τ with K = ⌈max_i d_i / (s_max τ)⌉ steps. Each step the
velocity is the remaining displacement over the remaining time, (q_i − p_i) / (T − t),
capped at s_max: without wind these are CAPT's straight lines at constant speeds, all
arriving together at T; with wind the position feedback pulls each UAV back onto its line.
After T each UAV flies straight at its target at up to s_max, landing within one step.

In 3D the same straight lines in space (CAPT is dimension-free); with
`limits.max_vertical_speed` v_z the arrival time also covers the largest climb or descent,
K = ⌈max_i max(d_i / s_max, |Δz_i| / v_z) / τ⌉, and a velocity over either limit is scaled
down along its own direction (the line is kept, the UAV is late).
"""

from __future__ import annotations

import math

import numpy as np

from eospp.observation import Observation, Plan
from eospp.planners.velocity import velocity_plan
from eospp.problem.assignment import assign_targets


class CAPTPlanner:
    """Concurrent assignment (squared distances) and synchronised straight-line motion."""

    name = "capt"
    dimensions = (2, 3)

    def __init__(self) -> None:
        self._arrival_step: int | None = None  # K: the step at whose end all arrive

    @staticmethod
    def assign(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """CAPT's assignment: minimise the sum of squared distances (positions (N, D),
        targets (K, D), m)."""
        return assign_targets(positions, targets, squared=True)

    def plan(self, observation: Observation) -> Plan:
        lim = observation.limits
        levels = np.asarray(lim.speed_levels, dtype=float)
        s_max, tau = float(levels.max()), lim.tau
        gap = observation.targets - observation.positions
        dist = np.linalg.norm(gap, axis=1)
        climb = lim.max_vertical_speed  # m/s, None in 2D (no vertical to limit)
        if self._arrival_step is None:
            if climb is None:
                longest = float(dist.max()) if len(dist) else 0.0
                steps = math.ceil(longest / (s_max * tau) - 1e-9)
            else:
                need = np.maximum(dist / s_max, np.abs(gap[:, 2]) / climb)  # s
                steps = math.ceil(float(need.max(initial=0.0)) / tau - 1e-9)
            self._arrival_step = observation.step + max(1, steps)
        remaining = max(self._arrival_step - observation.step, 1) * tau  # s
        velocity = gap / remaining
        speed = np.linalg.norm(velocity, axis=1)
        over = speed > s_max
        velocity[over] *= (s_max / speed[over])[:, None]
        if climb is not None:
            vertical = np.abs(velocity[:, 2])
            steep = vertical > climb
            velocity[steep] *= (climb / vertical[steep])[:, None]
        late = observation.step >= self._arrival_step
        return velocity_plan(velocity, observation,
                             message="capt: after T, straight at target" if late else "capt")
