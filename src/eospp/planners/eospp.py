"""EOSPP: replan every step with the mixed-integer ES (paper §III-B)."""

from __future__ import annotations

import numpy as np

from eospp.es import Budget, ESResult, MixedIntegerES
from eospp.planners.base import Observation, Plan
from eospp.problem import StepProblem
from eospp.scenario import PlannerSettings


class EOSPPPlanner:
    """Solve the one-step problem of §III-A within the budget at every step."""

    name = "eospp"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        self.settings = settings
        self.budget = budget
        self.rng = rng
        self._es: MixedIntegerES | None = None

    def problem(self, observation: Observation) -> StepProblem:
        """The step's constrained problem, built from what the planner observes."""
        s = self.settings
        lim = observation.limits
        return StepProblem.build(
            observation.positions,
            observation.targets,
            speed_levels=np.asarray(lim.speed_levels),
            tau=lim.tau,
            d_uav=lim.d_uav,
            bounds=observation.bounds,
            obstacle_centers=observation.obstacle_centers,
            obstacle_radii=observation.obstacle_radii,
            obstacle_velocities=observation.obstacle_velocities,
            obstacle_clearance=observation.obstacle_clearance,
            collision_check=s.collision_check,
            penalty_weight=s.penalty_weight,
            delta=s.delta,
        )

    def optimize(self, problem: StepProblem) -> ESResult:
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        return self._es.minimize(problem, self.budget, self.rng)

    def plan(self, observation: Observation) -> Plan:
        problem = self.problem(observation)
        result = self.optimize(problem)
        return Plan(
            levels=result.levels,
            headings=result.headings,
            speeds=problem.speed_levels[result.levels],
            feasible=result.feasible,
            generations=result.nit,
            evaluations=result.nfev,
            message=result.message,
        )
