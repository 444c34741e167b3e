"""The `fast` preset of EOSPP: replan every step with cooperative coevolution over UAVs.

Same observe → plan → execute loop, same one-step problem and hard constraints as the paper
planner (`eospp.planners.eospp`), a different optimizer (`eospp.optimizers.coevolution`): per-UAV
selection by exact local contributions, warm-started from the previous step's controls.
Built for tiny budgets and large swarms; the paper planner stays the reference.
"""

from __future__ import annotations

import numpy as np

from eospp.observation import Observation
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.coevolution import CoevolutionOptimizer, CoevolutionState
from eospp.optimizers.result import OptimizeResult
from eospp.planners.eospp import EOSPPPlanner, PaperStages
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.brake3d import braking_joint_3d
from eospp.problem.step import StepProblem


class FastStages(PaperStages):
    """The paper's stages with the coevolution as the optimiser; warm starts carry over
    from step to step. In 3D the coevolution has the elevation gene. Under dynamics a calm
    3D step (no drift observed) is the coevolution's too, its result judged by the step
    problem's braking check (the fallback's if it fails); under dynamics otherwise and for
    a mixed swarm the optimiser is the paper's joint ES (`PaperStages.optimize`; a 3D
    step under dynamics in a drift seeded as the guided preset's, `stages.brake3d`)."""

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng)
        self.optimizer = CoevolutionOptimizer()
        self._warm: tuple[np.ndarray, np.ndarray, CoevolutionState] | None = None
        self._warm_elevations: np.ndarray | None = None  # (N,) rad, 3D: the last flown
        self._drifting = False  # the step's observer saw a drift (set by `frame`)
        self._braking = False  # a 3D step under acceleration limits (set by `frame`)

    def frame(self, observation: Observation, drift: np.ndarray | None) -> np.ndarray | None:
        """A 3D step under acceleration limits is posed in the drifting frame (as the
        guided preset's 3D steps), so that what its braking check finds feasible keeps the
        margins in a steady wind; every other step in the world's frame (the paper's).
        `optimize` follows the same decision."""
        self._drifting = drift is not None
        # The braking check of a 3D step (`stages.brake3d`) has no 2D counterpart: a 2D
        # step under dynamics is the joint ES's, whose horizon allows for the drift.
        self._braking = observation.dimension == 3 and observation.limits.dynamics is not None
        return drift if self._braking else None

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        # its local contributions predict eq. (1) with one speed table and d_uav only:
        # under dynamics and for a mixed swarm the paper's joint ES, except a 3D step
        # under dynamics of one speed table, judged by the braking check
        if self._braking and problem.speed_table is None:
            if problem.uav_radii is None and not self._drifting:  # calm: the coevolution
                return self._coevolve(problem, deadline)
            return braking_joint_3d(self._joint_es(problem), problem, None, self.budget,
                                    self.rng, deadline)
        if problem.dynamics is not None \
                or problem.speed_table is not None or problem.uav_radii is not None:
            return super().optimize(problem, deadline)
        return self._coevolve(problem, deadline)

    def _coevolve(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """The coevolution on `problem`, warm-started from the last step's controls."""
        if self._warm is not None and len(self._warm[0]) == problem.size:
            levels, headings, state = self._warm
            return self.optimizer.minimize(problem, self.budget, self.rng, levels, headings,
                                           state.sigma, state.stall, state.escape,
                                           deadline=deadline,
                                           warm_elevations=self._warm_elevations)
        return self.optimizer.minimize(problem, self.budget, self.rng, deadline=deadline)

    def commanded(self, result: OptimizeResult | None, levels: np.ndarray,
                  headings: np.ndarray, elevations: np.ndarray | None = None) -> None:
        state = None if result is None else result.state
        self._warm = None if state is None else (levels, headings, state)
        self._warm_elevations = elevations


class FastPlanner(EOSPPPlanner):
    """The eospp planner running the fast preset's stages (`FastStages`)."""

    name = "eospp-fast"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng, FastStages(settings, budget, rng))
