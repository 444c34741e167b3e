"""The `fast` preset of EOSPP: replan every step with cooperative coevolution over UAVs.

Same observe → plan → execute loop, same one-step problem and hard constraints as the paper
planner (`eospp.planners.eospp`), a different optimizer (`eospp.coevolution`): per-UAV
selection by exact local contributions, warm-started from the previous step's controls.
Built for tiny budgets and large swarms; the paper planner stays the reference.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp import fallback as safe
from eospp.coevolution import CoevolutionOptimizer
from eospp.es import Budget
from eospp.planners.base import Observation, Plan
from eospp.planners.eospp import EOSPPPlanner, _valid_controls
from eospp.scenario import PlannerSettings


class FastPlanner:
    """EOSPP with the coevolution optimizer; warm starts carry over from step to step."""

    name = "eospp-fast"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        self.settings = settings
        self.budget = budget
        self.rng = rng
        self.optimizer = CoevolutionOptimizer()
        self._warm: tuple | None = None  # levels, headings, sigma, stall, escape

    problem = EOSPPPlanner.problem  # the same step problem, built the same way

    def plan(self, observation: Observation) -> Plan:
        clock = self.budget.clock()
        t0 = clock()
        problem = self.problem(observation)
        budget, deadline = self.budget, None
        if budget.seconds is not None:  # the budget covers the whole call
            deadline = t0 + budget.seconds
            budget = dataclasses.replace(budget, seconds=max(deadline - clock(), 1e-9))
            if budget.cpu_time:
                deadline = None  # the fallback's deadline is wall clock
        warm = self._warm if self._warm is not None and len(self._warm[0]) == problem.size \
            else (None,) * 5
        result = self.optimizer.minimize(problem, budget, self.rng, *warm)
        levels, headings, feasible = result.levels, result.headings, result.feasible
        message, evaluations = result.message or "", result.nfev
        if not feasible and self.settings.fallback:
            fb = safe.choose(problem, levels, headings, deadline)
            levels, headings, feasible = fb.levels, fb.headings, fb.feasible
            evaluations += fb.evaluations
            message = f"{message}; fallback: {fb.source}"
        levels, headings = _valid_controls(levels, headings, len(problem.speed_levels))
        self._warm = (levels, headings, result.sigma, result.stall, result.escape)
        return Plan(
            levels=levels,
            headings=headings,
            speeds=problem.speed_levels[levels],
            feasible=bool(feasible),
            generations=result.nit,
            evaluations=evaluations,
            message=message,
        )
