"""An example eospp planner plug-in: every UAV flies straight at its target."""

from __future__ import annotations

import numpy as np

from eospp.observation import Observation, Plan
from eospp.planners.velocity import preferred_velocities, velocity_plan


class StraightPlanner:
    """Every UAV straight at its target at top speed, slowing to land on it (no avoidance)."""

    dimensions = (2, 3)  # what it flies: 2D and 3D workspaces
    mixed_swarms = False  # one speed table for the whole swarm

    def __init__(self, scenario, rng: np.random.Generator, budget) -> None:
        self.name = "straight"

    def plan(self, observation: Observation) -> Plan:
        s_max = float(np.max(observation.limits.speed_levels))
        velocities = preferred_velocities(observation.positions, observation.targets, s_max,
                                          observation.limits.tau)
        return velocity_plan(velocities, observation, message="straight lines")
