"""The search stage: the cheap layer first, then the optimiser with what is left.

**Anytime: the cheap layer first.** After the set-up and before any search, every step has a
plan made in bounded time (`cheap_layer`): every UAV along its guidance heading at its own
level (in 3D straight at its anchor), the UAV with less to go turned aside or slowed in
every predicted conflict until none is left (`fallback.give_way`), judged by the step
problem's hard constraints. The optimiser refines it with what is left of the deadline, and
its answer stands unless it is infeasible, found by no generation, or hovers all while the
cheap plan moves some UAV (`anytime`): then the cheap plan is flown. Under a time limit the
coevolution also takes the cheap plan as a seed against its warm start.

**One default for every size**: the joint ES with the horizon for swarms of up to `es_up_to`
UAVs (`joint`); above, the per-UAV coevolution of the fast preset (`coevolve`: warm-started,
its own stall escapes, and the right of way to the UAV with farther to go), on the guided
anchors instead of the targets, one step deep (the rollout's pair terms grow with
N x horizon x candidates; docs/decisions.md). A mixed swarm of any size runs the joint ES:
the coevolution's per-UAV contributions know one speed table and d_uav only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from eospp import portable
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.coevolution import (
    CoevolutionConfig,
    CoevolutionOptimizer,
    CoevolutionState,
)
from eospp.optimizers.es import MixedIntegerES, Population
from eospp.optimizers.result import OptimizeResult
from eospp.planners import fallback as safe
from eospp.planners.params import check, param
from eospp.problem.horizon import HorizonProblem
from eospp.problem.step import StepProblem


@dataclass(frozen=True)
class SearchState:
    """What the search carries from step to step: the controls last commanded, levels
    (N,) int and headings (N,) rad, the coevolution's state of that step (None: another
    optimiser ran), the elevations (N,) rad flown (3D), and `heading` (N,) rad, the heading
    each UAV last flew (a hovering UAV keeps its last; in a drift the ground track's), what
    the horizon's turning cost is measured from. None: not known yet."""

    levels: np.ndarray | None = None
    headings: np.ndarray | None = None
    coevolution: CoevolutionState | None = None
    elevations: np.ndarray | None = None
    heading: np.ndarray | None = None

    def warm(self, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The last commanded levels and headings when they are for n UAVs, else None."""
        if self.levels is None or self.headings is None or len(self.levels) != n:
            return None
        return self.levels, self.headings

    def previous(self, n: int) -> np.ndarray | None:
        """The headings last flown when they are for n UAVs, else None."""
        return self.heading if self.heading is not None and len(self.heading) == n else None


@dataclass(frozen=True)
class Search:
    """The search stage's parameters."""

    es_up_to: int = param(32, 0, None, "UAVs: the joint ES with the horizon up to here, "
                          "the coevolution above")
    right_of_way: float = param(5.0, 0.0, None, "x the pair penalty: above es_up_to a UAV "
                                "pays this for standing in the straight step of a neighbour "
                                "with farther to go")

    def __post_init__(self) -> None:
        check(self)

    @property
    def coevolution(self) -> CoevolutionConfig:
        """The coevolution's settings above `es_up_to`."""
        return CoevolutionConfig(right_of_way=self.right_of_way)

    def joint(self, es: MixedIntegerES, horizon: HorizonProblem, initial: Population,
              budget: Budget, rng: np.random.Generator, deadline: Deadline,
              cheap: OptimizeResult) -> OptimizeResult:
        """The joint ES on the horizon's problem from the seeded population, within
        `deadline`, unless the cheap plan leaves the swarm better off (`anytime`)."""
        return anytime(es.minimize(horizon, budget, rng, initial=initial, deadline=deadline),
                       cheap)

    def coevolve(self, optimizer: CoevolutionOptimizer, problem: StepProblem,
                 state: SearchState, budget: Budget, rng: np.random.Generator,
                 deadline: Deadline, cost: np.ndarray, cheap: OptimizeResult
                 ) -> OptimizeResult:
        """The coevolution on the anchors (`problem`'s targets), warm-started from `state`;
        cost: (N,) m, each UAV's cost-to-go, its right of way (the farther to go, the more
        precedence). cheap: the cheap layer's plan, which under a time limit competes with
        the warm start (a sweep cut short by the deadline then refines it; a counted
        budget starts from the warm start alone); its answer stands unless the cheap
        plan's is better (`anytime`)."""
        seed = None if deadline.end == math.inf else (
            cheap.levels, cheap.headings, cheap.elevations)
        warm = state.warm(problem.size)
        if warm is not None and state.coevolution is not None:
            c = state.coevolution
            result = optimizer.minimize(problem, budget, rng, warm[0], warm[1], c.sigma,
                                        c.stall, c.escape, deadline=deadline,
                                        warm_elevations=state.elevations, priority=cost,
                                        seed=seed)
        else:
            result = optimizer.minimize(problem, budget, rng, deadline=deadline,
                                        priority=cost, seed=seed)
        return anytime(result, cheap)

    @staticmethod
    def commanded(state: SearchState, result: OptimizeResult | None, levels: np.ndarray,
                  headings: np.ndarray, elevations: np.ndarray | None,
                  lengths: np.ndarray | None, shift: np.ndarray | None) -> SearchState:
        """The state after a step handed on these controls (levels (N,) int, headings (N,)
        rad, elevations (N,) rad as flown or None; result None: no optimiser ran). In a
        drift (`shift`: (2,) m over the step, `lengths`: (N, L) m, each UAV's step per
        level) the heading last flown is the ground track's."""
        coevolution = result.state if result is not None and isinstance(
            result.state, CoevolutionState) else None
        last = state.heading
        moving = levels > 0
        flown = headings
        if shift is not None:
            assert lengths is not None
            ground = lengths[np.arange(len(levels)), levels][:, None] * np.column_stack(
                [portable.cos(headings), portable.sin(headings)]) + shift[None, :]
            moving = np.hypot(*ground.T) > 1e-9
            flown = portable.arctan2(ground[:, 1], ground[:, 0])
        heading = flown.copy() if last is None or len(last) != len(flown) \
            else np.where(moving, flown, last)
        return SearchState(levels, headings, coevolution, elevations, heading)


def cheap_layer(problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
                cost: np.ndarray, deadline: Deadline, elevations: np.ndarray | None = None
                ) -> OptimizeResult:
    """The cheap layer: every UAV's step along its guidance (levels, headings (N,); 3D:
    elevations (N,) rad), the UAV with less to go (cost: (N,) m) turned aside or slowed in
    every predicted conflict (`fallback.give_way`), judged by the step problem's hard
    constraints."""
    levels, headings = safe.give_way(problem, levels, headings, cost, deadline, elevations)
    e = None if elevations is None else elevations[None, :]
    verdict = problem.evaluate(levels[None, :], headings[None, :], e)
    return OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                          float(verdict.violation[0]), 0, 1, 0.0, "cheap layer",
                          elevations=elevations)


def anytime(result: OptimizeResult, cheap: OptimizeResult) -> OptimizeResult:
    """The optimiser's result, unless it leaves the swarm worse off than the cheap layer's
    plan: infeasible, found by no generation, or all hovering while the cheap plan moves
    some UAV; then the cheap plan (feasible), with the optimiser's counts and state."""
    if not cheap.feasible:
        return result
    if result.feasible and result.nit > 0 and (result.levels.any() or not cheap.levels.any()):
        return result
    return dataclasses.replace(result, levels=cheap.levels, headings=cheap.headings,
                               fun=cheap.fun, violation=cheap.violation,
                               elevations=cheap.elevations,
                               message=f"{result.message}; cheap layer")
