"""The plan-once baseline of paper §IV-A and docs/model.md, The baseline."""

from __future__ import annotations

import numpy as np

from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.planners.base import commanded_violation
from eospp.planners.eospp import EOSPPPlanner
from eospp.planners.settings import PlannerSettings


class BaselinePlanner:
    """One ES optimisation at t = 0, its controls held for the whole flight.

    A UAV that comes within the arrival tolerance of its target switches to speed 0 for the
    rest of the flight; nothing else is ever replanned. It flies the dimensions of the ES
    planner it asks once (`dimensions`), and in 3D holds that plan's elevations too.
    """

    name = "baseline"
    mixed_swarms = True  # the held plan is the paper planner's, each UAV's own speeds

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator,
                 arrival_tolerance: float = 0.25):
        self._once = EOSPPPlanner(settings, budget, rng)
        self.dimensions: tuple[int, ...] = getattr(self._once, "dimensions", (2,))
        self.arrival_tolerance = arrival_tolerance
        self._plan: Plan | None = None
        self._stopped: np.ndarray | None = None

    def plan(self, observation: Observation) -> Plan:
        if self._plan is None:
            self._plan = self._once.plan(observation)
            self._stopped = np.zeros(len(self._plan.levels), dtype=bool)
            first = True
        else:
            first = False
        assert self._stopped is not None
        ids = observation.ids()  # UAVs that dropped out are no longer observed
        gap = np.linalg.norm(observation.positions - observation.targets, axis=1)
        self._stopped[ids] |= gap <= self.arrival_tolerance
        held = self._plan
        levels = np.where(self._stopped, 0, held.levels)[ids]
        headings = held.headings[ids]
        elevations = None if held.elevations is None else held.elevations[ids]
        speeds = observation.speed_table()[np.arange(len(levels)), levels]
        return Plan(
            levels=levels,
            headings=headings,
            speeds=speeds,
            feasible=commanded_violation(observation, speeds, headings, elevations) <= 0.0,
            generations=held.generations if first else 0,
            evaluations=held.evaluations if first else 0,
            message=held.message if first else "held",
            elevations=elevations,
        )
