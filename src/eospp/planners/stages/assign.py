"""The assign stage: who flies to which target, makespan first.

When the scenario leaves the assignment to the planner (`[swarm] assignment = "auto"`) the
world assigns with `world_assignment` (`ASSIGNMENT`: CAPT's least sum of squared ways, on
straight lines) at the start, on dropouts and at each leg; whenever the set of targets is
new, the first plan re-solves it on guidance distances; on every step two UAVs exchange
targets when that shortens the longer of their two ways by more than
`swap_hysteresis_steps` top-speed steps, and a UAV that swapped keeps its target until the
set of targets changes again (so swaps never oscillate: at most N changes per target set).

Within a time budget (`eospp.planners.schedule`): the assignment's field and its targets'
shortest paths wait when they do not fit, the re-solve waits up to `defer_limit` steps and
then gives way to the world's straight-line assignment, improved by the swaps every step;
the swap pass is never deferred, it stops after the round after which another as long would
not leave the rest of the step.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

from eospp.observation import Observation
from eospp.optimizers.budget import Deadline
from eospp.planners.params import check, param
from eospp.planners.schedule import SetupSchedule, rounds_within
from eospp.planners.stages.guide import sharing
from eospp.problem.assignment import DENSE_UP_TO, AssignmentRule, assign, improve_by_swaps
from eospp.problem.guidance import GuidanceField

ASSIGNMENT = AssignmentRule.SQUARED  # at the start: CAPT's least sum of squared ways,
# then the swaps (scale-100: 39 steps, the bound; the bottleneck rule with min-sum or
# squared ties: 40; docs/decisions.md)


def world_assignment(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The world's assignment under "auto" (start, dropouts, legs), on straight lines:
    positions (N, D) m, targets (K, D) m -> (N,) int."""
    return assign(ASSIGNMENT, positions, targets)


@dataclass(frozen=True)
class AssignState:
    """What the assign stage carries from step to step.

    targets: (N, D) m, the target set in sorted order (None before the first step); kept:
    (N,) bool by sorted target, its UAV swapped (its target stays for this target set);
    resolve: the target set's re-solve on guidance distances is due; field: the guidance
    field to the sorted targets around the static obstacles (None: straight lines)."""

    targets: np.ndarray | None = None
    kept: np.ndarray | None = None
    resolve: bool = False
    field: GuidanceField | None = None


@dataclass(frozen=True)
class Assign:
    """The assign stage's parameters."""

    swap_hysteresis_steps: float = param(2.0, 0.0, None, "a swap must shorten the longer "
                                         "way by this many top-speed steps s_max τ")
    defer_limit: int = param(25, 1, None, "steps a re-solve may wait before it gives way to "
                             "the world's assignment and the swaps")

    def __post_init__(self) -> None:
        check(self)

    def step(self, observation: Observation, state: AssignState, deadline: Deadline,
             schedule: SetupSchedule, inflation: float, planning: GuidanceField | None,
             fixed: np.ndarray | None = None, released: np.ndarray | None = None
             ) -> tuple[np.ndarray | None, AssignState]:
        """A better assignment of the observed targets, or None to keep them: (N,) int,
        observed UAV i takes observation.targets[result[i]]; and the stage's next state.

        A new target set (the first step, a dropout, a leg) is solved afresh by
        `ASSIGNMENT` on guidance distances (with static obstacles, up to DENSE_UP_TO UAVs),
        in 3D under `max_vertical_speed` on the ways' times (`way`: a climb at the limit
        counts as its time at top speed); else the world's straight-line assignment by the
        same rule stands. Then, on every step, pairs exchange targets as `improve_by_swaps`
        finds, except UAVs that swapped before. deadline: the step's; what does not fit is
        deferred to a later step (the world's assignment stands this step). inflation: m,
        of the field's discs; planning: the planning field, whose graph the assignment
        field shares when their discs are the same. fixed: (N,) bool by observed UAV, the
        UAVs no swap may move this step (the straight stage's lines; None: none). released:
        (N,) bool by observed UAV, UAVs that swapped before and may swap again this step (a
        tight cluster filling in order that makes no progress, `filling.stuck`; None:
        none)."""
        floor = schedule.floor_plan
        pos, tgt = observation.positions, observation.targets
        held = np.lexsort(tgt.T[::-1])  # held[k]: the UAV whose target is k-th in order
        targets = tgt[held]
        current = np.empty(len(held), dtype=np.intp)
        current[held] = np.arange(len(held))
        ready, field = self._field(observation, targets, deadline, schedule, inflation,
                                   state.field, planning)
        state = dataclasses.replace(state, field=field) if ready else state
        if not ready:
            return None, state
        n = len(pos)
        lim = observation.limits
        top = float(max(lim.speed_levels))
        climb = lim.max_vertical_speed  # m/s, None in 2D (no vertical to limit)

        def way(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            """m: the straight ways of UAVs i to sorted targets k; in 3D under a vertical
            limit at least the climb or descent there, in metres at top speed (time x s_max:
            a steep way takes longer than its length says)."""
            rel = pos[i] - targets[k]
            length = np.linalg.norm(rel, axis=-1)
            return length if climb is None else np.maximum(length,
                                                           np.abs(rel[..., 2]) * top / climb)

        if state.targets is None or not np.array_equal(state.targets, targets):
            schedule.deferred.pop("resolve", None)
            state = dataclasses.replace(
                state, targets=targets, kept=np.zeros(len(targets), dtype=bool),
                resolve=(field is not None or climb is not None) and n <= DENSE_UP_TO)
        assert state.kept is not None
        # the targets' shortest paths first (the re-solve and the swaps query them), spread
        # over the steps until all are solved, cut between slices
        if (field is not None and deadline.end < math.inf
                and not schedule.solve_within(field, deadline, floor)):
            return None, state
        swaps = schedule.predicted("swaps", n)
        base = current
        kept_before = state.kept
        if state.resolve:
            if not schedule.fits(deadline, schedule.predicted("resolve", n) + swaps, floor):
                schedule.defer("resolve", n)
                if schedule.deferred.get("resolve", 0) >= self.defer_limit:
                    # degraded: the world's assignment and the swaps
                    state = dataclasses.replace(state, resolve=False)
                return None, state
            started = deadline.clock()
            cost = (guidance_costs(field, pos, targets) if field is not None
                    else way(*np.indices((n, len(targets)))))
            base = assign(ASSIGNMENT, pos, targets, cost=cost)
            kept_before = np.zeros_like(state.kept)
            schedule.took("resolve", deadline.clock() - started)
        # the swap pass is never deferred: under a time limit it stops after the round
        # after which another like it would not leave the rest of the step (`floor`)
        stop = None if deadline.end == math.inf else rounds_within(
            schedule.within(deadline, floor))
        started = deadline.clock()
        kept = kept_before[base]  # (N,) bool by UAV: it swapped before, its target stays
        if released is not None:
            kept = kept & ~released
        if fixed is not None:
            kept = kept | fixed
            if kept.all():  # no UAV may swap: no swap pass
                state = dataclasses.replace(state, kept=kept_before.copy(), resolve=False)
                return (None if np.array_equal(base, current) else held[base]), state

        def straight(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            return np.where(kept[i] & (k != base[i]), np.inf, way(i, k))

        def around(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            assert field is not None  # the swaps' cost around obstacles: a field exists
            far = kept[i] & (k != base[i])
            way = np.full(len(i), np.inf)
            way[~far] = field.cost_to_go_one(pos[i[~far]], k[~far])
            return way

        hysteresis = self.swap_hysteresis_steps * top * lim.tau
        chosen = improve_by_swaps(pos, targets, base, hysteresis=hysteresis,
                                  cost=straight if field is None else around,
                                  bound=None if field is None else straight, stop=stop)
        kept_after = kept_before.copy()
        kept_after[chosen[chosen != base]] = True
        state = dataclasses.replace(state, kept=kept_after, resolve=False)
        schedule.took("swaps", deadline.clock() - started)
        if np.array_equal(chosen, current):
            return None, state
        return held[chosen], state

    @staticmethod
    def _field(observation: Observation, targets: np.ndarray, deadline: Deadline,
               schedule: SetupSchedule, inflation: float, last: GuidanceField | None,
               planning: GuidanceField | None) -> tuple[bool, GuidanceField | None]:
        """The guidance field to the sorted targets around the observed static obstacles
        (as the planning field's, without arrived UAVs), rebuilt when they change from
        `last`; None without static obstacles (straight lines) or outside 2D. First: False
        while a rebuild's graph is still being built over steps (`SetupSchedule.build_field`)."""
        static = ~np.any(observation.obstacle_velocities != 0.0, axis=1)
        if observation.dimension != 2 or not static.any():
            return True, None
        centers = observation.obstacle_centers[static]
        radii = (observation.obstacle_radii + observation.obstacle_clearance)[static]
        f = last
        if (f is not None and np.array_equal(f.targets, targets)
                and not f.changed(centers, radii)):
            return True, f
        like = sharing(centers, radii, observation.bounds, inflation, f, planning)
        try:
            f = schedule.build_field(deadline, targets, centers, radii, observation.bounds,
                                     inflation, like, schedule.floor_plan)
        except ValueError:
            return True, None
        return f is not None, f


def guidance_costs(field: GuidanceField | None, positions: np.ndarray, targets: np.ndarray
                   ) -> np.ndarray:
    """(N, K) m: the way of every UAV to every target, straight (no field) or around the
    static obstacles. Only pairs at most U apart in a straight line are queried, U the
    longest guidance way of the straight-line assignment (for the bottleneck rule no pair
    farther apart can be in a better assignment, as in `makespan_way`); the others keep a
    dummy so large that neither rule takes one where that assignment shows none is needed:
    exact for the bottleneck rule, the squared rule restricted to those pairs."""
    euclid = cdist(positions, targets)
    if field is None:
        return euclid
    first = assign(ASSIGNMENT, positions, targets, cost=euclid)
    upper = float(field.cost_to_go_one(positions, first).max())
    cost = np.full(euclid.shape, (upper + 1.0) * (len(positions) + 1.0))
    i, k = np.nonzero(euclid <= upper * (1.0 + 1e-9))
    cost[i, k] = field.cost_to_go_one(positions[i], k)
    return cost


def swap_costs(field: GuidanceField, positions: np.ndarray):
    """The swap pass's cost on a field: (i, k) -> (M,) m, the cost-to-go of UAVs i
    (positions (N, 2) m) to targets k."""
    return functools.partial(_cost_of, field, positions)


def _cost_of(field: GuidanceField, positions: np.ndarray, i: np.ndarray, k: np.ndarray
             ) -> np.ndarray:
    """(M,) m: the field's cost-to-go of UAVs i to targets k (a swap pass's cost)."""
    return field.cost_to_go_one(positions[i], k)
