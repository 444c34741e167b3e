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
        self._speeds: np.ndarray | None = None  # (N, L) m/s, the levels the plan was made for

    def plan(self, observation: Observation) -> Plan:
        if self._plan is None:
            self._plan = self._once.plan(observation)
            self._stopped = np.zeros(len(self._plan.levels), dtype=bool)
            self._speeds = np.array(observation.speed_table())  # by UAV, as the plan
            first = True
        else:
            first = False
        assert self._stopped is not None and self._speeds is not None
        ids = observation.ids()  # UAVs that dropped out are no longer observed
        self._check_held(observation, ids)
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

    def _check_held(self, observation: Observation, ids: np.ndarray) -> None:
        """The held plan's levels index the speed levels of the first step, for its UAVs:
        ValueError when an observation has other UAVs or other speed levels (the plan of
        one flight; a new flight needs a new planner)."""
        assert self._speeds is not None
        n, width = self._speeds.shape
        if len(ids) and (ids.min() < 0 or ids.max() >= n):
            raise ValueError(f"uav_ids: the baseline holds the plan of its first step for "
                             f"{n} UAVs, got UAV {int(ids.max())} (a new flight needs a new "
                             "planner)")
        table = observation.speed_table()
        if table.shape[1] != width or not np.array_equal(table, self._speeds[ids]):
            raise ValueError("limits.speed_levels: the baseline holds the levels planned at its "
                             f"first step for speed levels {self._speeds[ids[:1]].tolist()}, "
                             f"got {table[:1].tolist()} (a new flight needs a new planner)")
