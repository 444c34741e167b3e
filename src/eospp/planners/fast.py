"""The `fast` preset of EOSPP: replan every step with cooperative coevolution over UAVs.

Same observe → plan → execute loop, same one-step problem and hard constraints as the paper
planner (`eospp.planners.eospp`), a different optimizer (`eospp.coevolution`): per-UAV
selection by exact local contributions, warm-started from the previous step's controls.
Built for tiny budgets and large swarms; the paper planner stays the reference.
"""

from __future__ import annotations

import numpy as np

from eospp.coevolution import CoevolutionOptimizer, CoevolutionResult
from eospp.es import Budget
from eospp.planners.eospp import EOSPPPlanner
from eospp.problem import StepProblem
from eospp.scenario import PlannerSettings


class FastPlanner(EOSPPPlanner):
    """EOSPP with the coevolution optimizer; warm starts carry over from step to step.

    Everything around the optimizer (the step's problem, the deadline, the fallback, the
    command contract) is the paper planner's.
    """

    name = "eospp-fast"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng)
        self.optimizer = CoevolutionOptimizer()
        self._warm: tuple | None = None  # levels, headings, sigma, stall, escape

    def optimize(self, problem: StepProblem, budget: Budget | None = None
                 ) -> CoevolutionResult:
        warm = self._warm if self._warm is not None and len(self._warm[0]) == problem.size \
            else (None,) * 5
        return self.optimizer.minimize(problem, budget or self.budget, self.rng, *warm)

    def _commanded(self, result: CoevolutionResult, levels: np.ndarray,
                   headings: np.ndarray) -> None:
        self._warm = (levels, headings, result.sigma, result.stall, result.escape)
