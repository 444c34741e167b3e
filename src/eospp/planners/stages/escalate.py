"""The escalate stage: stall detection for the swarm as a whole, and escalation in levels.

The escape stage (`stages/escape.py`) frees a single UAV that makes no progress. A swarm can
stall with every UAV moving: drifting back and forth under a wall, two groups pressing into
one door from both sides. This stage watches the swarm's summed remaining geodesic distance
(the guide stage's cost-to-go): when its least value for the step's targets has not
dropped by `progress` for `stall_steps` steps while some UAV has not arrived (a change of
targets, a swap or the filling's contraction, starts the count again), or when no UAV
has moved for `frozen_steps` steps while some have not arrived (then at the sub-goal level
at least), the swarm is stalled and the step escalates, one level every `level_steps` steps
that still bring no progress:

    1 priority    strict priorities by remaining geodesic distance: the cheap layer's plan
                  (`search.cheap_layer`: each UAV along its guidance, the one with less to
                  go turned aside, slowed or held in every predicted conflict), no search
    2 one way     passage in turn: the UAV with farthest to go leads; every UAV whose
                  guidance heading points against the leader's holds, the others fly the
                  cheap layer, so a bottleneck is crossed in one direction at a time
    3 sub-goal    every UAV not arrived takes the escape stage's sub-goal to one side
    4 reassign    the assignment is re-solved on guidance distances from where the UAVs
                  are (only where the planner chooses the targets; else nothing changes)
    5 sequential  one UAV at a time along its geodesic around the others, which hold
                  (`sequential_plan`); kept until every UAV has arrived

Progress (the least value dropping by `progress`) returns the swarm to level 0 from levels
1-4, and the next stall enters one level above the one that brought it (at level 1 again
once the targets change: `resume`), so a stall that comes back climbs instead of replaying
the levels that did not resolve it. Level 5 is the fallback order of docs/decisions.md
("A fallback order that terminates") and is kept to the end, which is what its argument
needs. Level 5 is 2D only and up to `sequential_up_to` UAVs (above, or in 3D, level 4 goes
back to 1, and so does the next stall). In 3D the
cost-to-go is the 3D guidance's (round the buildings' footprints or over them), level 1
is the 3D cheap layer's plan, level 2 holds the UAVs whose 3D step points against the
leader's, and level 3's sub-goals are the escape stage's 3D ones (`Escapes.turn_3d`:
across, level, where the way is steep). The state counts stalls and escalations for the
run's metrics.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from eospp import portable
from eospp.geometry.distance import min_distance_over_step
from eospp.geometry.heading import velocity
from eospp.optimizers.budget import Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.planners import fallback as safe
from eospp.planners.params import check, param
from eospp.planners.stages.assign import AssignState
from eospp.planners.stages.escape import EscapeState
from eospp.problem.guidance import GuidanceField
from eospp.problem.step import StepProblem


class Level(IntEnum):
    """The escalation levels, in the order a stalled swarm climbs them."""

    NORMAL = 0
    PRIORITY = 1
    ONE_WAY = 2
    SUBGOAL = 3
    REASSIGN = 4
    SEQUENTIAL = 5


@dataclass(frozen=True)
class EscalateState:
    """What the escalate stage carries from step to step.

    best: m, the least summed cost-to-go seen since the last stall (inf: none yet); since:
    steps since it last dropped by `progress`; level: the current `Level`; at_level: steps
    at it; entered: the level changed this step; mover: at level 5 the UAV that moves (-1:
    none chosen); lead: the UAV whose way is being cleared while no UAV has a way; field:
    the mover's field round the held UAVs (None: not built); held: (N - 1, 2) m, the
    positions it was built round; stalls, escalations: counts over the run;
    by_level: (6,) int, steps flown at each level; size: N the counters are for; targets:
    (N, 2) m, the step's targets the least value is of (None: not known yet); resume: the
    level the next stall enters (one above the level that last brought progress); still:
    steps in a row in which no UAV moved; last: (N, D) m, the positions it is counted
    from (None: none yet)."""

    best: float = math.inf
    since: int = 0
    level: int = 0
    at_level: int = 0
    entered: bool = False
    mover: int = -1
    lead: int = -1
    field: GuidanceField | None = None
    held: np.ndarray | None = None
    stalls: int = 0
    escalations: int = 0
    by_level: tuple[int, ...] = (0, 0, 0, 0, 0, 0)
    size: int = 0
    targets: np.ndarray | None = None
    resume: int = Level.PRIORITY
    still: int = 0
    last: np.ndarray | None = None

    def statistics(self) -> dict[str, object]:
        """The counts a run reports (`--json`, metrics.json): stalls, escalations and the
        steps flown at each level."""
        return {"stalls": self.stalls, "escalations": self.escalations,
                "steps_at_level": {level.name.lower(): self.by_level[level]
                                   for level in Level}}


@dataclass(frozen=True)
class Escalation:
    """The escalate stage's parameters."""

    stall_steps: int = param(40, 1, None, "steps without progress of the swarm's summed "
                             "cost-to-go before it escalates", key="escalate_after")
    level_steps: int = param(25, 1, None, "steps at one escalation level without progress "
                             "before the next", key="escalate_level_steps")
    progress: float = param(0.5, 0.0, None, "m of the swarm's summed cost-to-go below its "
                            "least: less counts as no progress", key="escalate_progress")
    sequential_up_to: int = param(64, 0, None, "UAVs: the sequential level up to here")
    hold_margin: float = param(0.2, 0.0, None, "m, on top of d_uav: the discs round held "
                               "UAVs in the mover's field at the sequential level")
    frozen_steps: int = param(10, 1, None, "steps in which no UAV moved while some have "
                              "not arrived: a stall, entered at the sub-goal level at least",
                              key="escalate_frozen_after")

    def __post_init__(self) -> None:
        check(self)

    def watch(self, problem: StepProblem, cost: np.ndarray, state: EscalateState
              ) -> EscalateState:
        """Count the step's progress on the summed cost-to-go (N,) m and climb, keep or
        leave the escalation level; the stage's next state."""
        n = problem.size
        if state.size != n:  # a new swarm (a dropout): its counts go on, its level not
            state = EscalateState(stalls=state.stalls, escalations=state.escalations,
                                  by_level=state.by_level, size=n)
        total = float(np.sum(cost))
        left = bool(np.any(cost > _landed(problem)))
        level, at_level, since, best = state.level, state.at_level + 1, state.since + 1, \
            state.best
        stalls, escalations = state.stalls, state.escalations
        resume = state.resume
        last = problem.positions
        still = state.still + 1 if state.last is not None and np.array_equal(state.last, last) \
            else 0
        if state.targets is None or not np.array_equal(state.targets, problem.targets):
            # a new target set (a swap, the filling's contraction): sums to other targets
            # are no measure of progress, so the count starts again
            best, since, at_level, resume = total, 0, 0, Level.PRIORITY
        elif total < best - self.progress:
            best, since = total, 0
            if Level.NORMAL < level < Level.SEQUENTIAL:  # progress: back to normal
                level, at_level, resume = Level.NORMAL, 0, level + 1
        frozen = still >= self.frozen_steps
        if left and level == Level.NORMAL and (since >= self.stall_steps or frozen):
            # a frozen swarm (no UAV moved) is stalled at once, and priority and one way
            # would fly the plan it froze in (the cheap layer's hover for the blocked UAVs:
            # a tail jam behind a UAV home at its target, up to 91 steps frozen on
            # scale-1000-obstacles at a quarter of the budget): it starts at the sub-goals
            entry = max(resume, Level.SUBGOAL) if frozen else resume
            level, at_level, stalls, escalations = entry, 0, stalls + 1, escalations + 1
        elif left and Level.NORMAL < level < Level.SEQUENTIAL and at_level >= self.level_steps:
            level, at_level, escalations = level + 1, 0, escalations + 1
        if level == Level.SEQUENTIAL and state.level != Level.SEQUENTIAL and (
                n > self.sequential_up_to or problem.dimension != 2):
            level, resume = Level.PRIORITY, Level.PRIORITY
        by_level = list(state.by_level)
        by_level[level] += 1
        return dataclasses.replace(
            state, best=best, since=since, level=int(level), at_level=at_level,
            entered=level != state.level, stalls=stalls, escalations=escalations,
            by_level=tuple(by_level), targets=problem.targets.copy(), resume=int(resume),
            still=still, last=last.copy())

    def entered(self, problem: StepProblem, cost: np.ndarray, state: EscalateState,
                assign: AssignState, escape: EscapeState, escape_steps: int,
                rng: np.random.Generator) -> tuple[AssignState, EscapeState]:
        """The assign and escape states as a level just entered leaves them: at the
        sub-goal level every UAV not arrived and not escaping already gets `escape_steps`
        of a sub-goal to a side drawn from rng; at the reassign level the target set's
        re-solve is due again and every swap lock is lifted."""
        if not state.entered:
            return assign, escape
        if state.level == Level.SUBGOAL and escape.escape is not None \
                and len(escape.escape) == problem.size:
            timers = escape.escape.copy()
            start = np.flatnonzero((cost > _landed(problem)) & (timers == 0))
            timers[start] = escape_steps * rng.choice(np.array([-1, 1]), len(start))
            escape = dataclasses.replace(escape, escape=timers)
        if state.level == Level.REASSIGN and assign.kept is not None:
            assign = dataclasses.replace(assign, resolve=True,
                                         kept=np.zeros_like(assign.kept))
        return assign, escape

    def step(self, problem: StepProblem, cost: np.ndarray, levels: np.ndarray,
             headings: np.ndarray, cheap: OptimizeResult, state: EscalateState,
             deadline: Deadline, elevations: np.ndarray | None = None
             ) -> tuple[OptimizeResult | None, EscalateState]:
        """The step's plan at the current level, or None where the normal stages plan
        (levels 0, 3 and 4); and the stage's next state. cost: (N,) m, each UAV's
        cost-to-go; levels, headings and in 3D elevations: (N,) each UAV's own step along
        its guidance (the cheap layer's inputs); cheap: the cheap layer's plan; deadline:
        the step's (the sequential level tries no further mover once it has passed)."""
        if state.level in (Level.NORMAL, Level.SUBGOAL, Level.REASSIGN):
            return None, state
        if state.level == Level.PRIORITY:
            return dataclasses.replace(cheap, message="escalation: priority"), state
        if state.level == Level.ONE_WAY:
            return _one_way(problem, cost, levels, headings, elevations), state
        assert problem.dimension == 2  # `watch` enters the sequential level in 2D only
        return self.sequential_plan(problem, cost, state, deadline)

    def sequential_plan(self, problem: StepProblem, cost: np.ndarray, state: EscalateState,
                        deadline: Deadline | None = None
                        ) -> tuple[OptimizeResult, EscalateState]:
        """Level 5: one UAV moves, every other holds. The mover is the UAV with farthest to
        go (cost (N,) m) that has a way round the others (`_field`); it keeps moving until
        it is within half its least step of its target, flying its field's first leg at
        the level that lands nearest the target (the top level while it is farther than a
        step), slowed or turned by `fallback.give_way` if a step would still conflict;
        then the next. No UAV with a way: `_push`. deadline: once it has passed no further
        mover is tried (all hold this step; None: no limit)."""
        deadline = Deadline.never() if deadline is None else deadline
        landed = _landed(problem)
        mover, field = state.mover, state.field
        if mover < 0 or mover >= problem.size or cost[mover] <= landed:
            mover, field = -1, None
        others = np.arange(problem.size) != mover
        if mover >= 0 and (field is None or state.held is None
                           or not np.array_equal(state.held, problem.positions[others])
                           or not np.array_equal(field.targets[0], problem.targets[mover])):
            field = self._field(problem, mover)  # the others moved, or its target did
            mover = mover if field is not None else -1
        if mover < 0:
            for i in np.argsort(-cost, kind="stable"):
                if cost[i] <= landed or deadline.passed():
                    break
                field = self._field(problem, int(i))
                if field is not None:
                    mover = int(i)
                    break
        if deadline.passed() and (mover < 0 or field is None):
            return _hold(problem), state
        if mover < 0 or field is None:  # the lead clearing its way stays the lead
            lead = state.lead if 0 <= state.lead < problem.size \
                and cost[state.lead] > landed else int(np.argmax(cost))
            return self._push(problem, cost, lead), dataclasses.replace(
                state, mover=-1, field=None, held=None, lead=lead)
        held = problem.positions[np.arange(problem.size) != mover].copy()
        levels = np.zeros(problem.size, dtype=np.int64)
        headings = np.zeros(problem.size)
        way, heading = field.cost_and_direction(problem.positions[mover][None, :])
        steps = problem.speed_table[mover] if problem.speed_table is not None \
            else problem.speed_levels
        lengths = np.asarray(steps, dtype=float) * problem.tau
        level = int(np.argmin(np.abs(way[0] - lengths[1:]))) + 1 \
            if way[0] < lengths[-1] else len(lengths) - 1
        levels[mover], headings[mover] = level, float(heading[0])
        levels, headings = safe.give_way(problem, levels, headings, cost)
        verdict = problem.evaluate(levels[None, :], headings[None, :])
        plan = OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                              float(verdict.violation[0]), 0, 1, 0.0,
                              f"escalation: sequential, UAV {mover} moves")
        return plan, dataclasses.replace(state, mover=mover, field=field, held=held,
                                         lead=-1)

    def _field(self, problem: StepProblem, i: int) -> GuidanceField | None:
        """UAV i's field to its target round the static obstacles and the other UAVs, each
        a disc of d_uav + `hold_margin` (plus δ/2, the inflation); None when it has no
        way: its target within d_uav of another UAV (it waits for that one to move), its
        position inside another's disc (the field would see through it), no path, or a
        path that, traced (`_way`), comes nearer an obstacle than its clearance or another
        UAV than d_uav."""
        static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        pos, tgt = problem.positions, problem.targets
        others = np.arange(problem.size) != i
        disc = problem.d_uav + self.hold_margin
        if np.any(np.hypot(*(pos[others] - tgt[i]).T) < problem.d_uav) or np.any(
                np.hypot(*(pos[others] - pos[i]).T) < disc + 0.5 * problem.delta):
            return None
        try:
            field = GuidanceField.build(
                tgt[i][None, :], np.vstack([problem.obstacle_centers[static], pos[others]]),
                np.concatenate([(problem.obstacle_radii + problem.obstacle_clearance)[static],
                                np.full(int(others.sum()), disc)]),
                problem.bounds, inflation=0.5 * problem.delta)
        except ValueError:
            return None
        if field.cost_to_go(pos[i][None, :])[0] >= field.unreachable:
            return None
        # the way itself, traced, must keep the hard clearances: from inside a disc's
        # margin band the field's exits include the far side of a wall of discs
        way = _way(field, pos[i], float(problem.speed_levels.max()) * problem.tau)
        a, b = way[:-1], way[1:]
        keep = [(problem.obstacle_centers[static],
                 (problem.obstacle_radii + problem.obstacle_clearance)[static]),
                (pos[others], np.full(int(others.sum()), problem.d_uav))]
        for centers, need in keep:
            if len(centers) and np.any(min_distance_over_step(
                    a[:, None, :] - centers[None, :, :], (b - a)[:, None, :]) < need[None, :]):
                return None
        return field

    def _push(self, problem: StepProblem, cost: np.ndarray, lead: int) -> OptimizeResult:
        """No UAV has a path around the others (the level was entered with UAVs face to
        face in a passage): the lead (the UAV with farthest to go when the push began,
        cost (N,) m) holds, and every UAV standing on its geodesic round the static
        obstacles (within d_uav + `hold_margin` + δ/2 of it) flies along that way, away
        from the lead, the one nearest its end first (`fallback.give_way`); the rest hold.
        The way is cleared until some UAV has a path round the others (a passage that
        opens onto free space before the lead's target)."""
        landed = _landed(problem)
        levels = np.zeros(problem.size, dtype=np.int64)
        headings = np.zeros(problem.size)
        static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        if cost[lead] > landed:
            try:
                field = GuidanceField.build(
                    problem.targets[lead][None, :], problem.obstacle_centers[static],
                    (problem.obstacle_radii + problem.obstacle_clearance)[static],
                    problem.bounds, inflation=0.5 * problem.delta)
            except ValueError:
                field = None
            if field is not None:
                way = _way(field, problem.positions[lead], float(problem.speed_levels.max())
                           * problem.tau)
                reach = problem.d_uav + self.hold_margin + 0.5 * problem.delta
                apart = np.hypot(*(problem.positions[:, None, :] - way[None, :, :])
                                 .transpose(2, 0, 1))  # (N, W) m, each UAV to each point
                train = (apart.min(axis=1) < reach) & (np.arange(problem.size) != lead)
                ahead, heading = field.cost_and_direction_one(
                    problem.positions, np.zeros(problem.size, dtype=np.int64))
                # along the way itself, from its point nearest the UAV: the field's own
                # direction there can point across the passage (inside a wall's margin
                # band it leaves by the band's edge), into the lead it was to clear
                start = np.minimum(apart.argmin(axis=1), len(way) - 2).clip(0)
                leg = way[np.minimum(start + 1, len(way) - 1)] - way[start]
                along = portable.arctan2(leg[:, 1], leg[:, 0])
                heading = np.where(np.any(leg != 0.0, axis=1), along, heading)
                levels[train] = len(problem.speed_levels) - 1
                headings[train] = heading[train]
                levels, headings = safe.give_way(problem, levels, headings, -ahead)
        verdict = problem.evaluate(levels[None, :], headings[None, :])
        return OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                              float(verdict.violation[0]), 0, 1, 0.0,
                              f"escalation: sequential, UAV {lead} pushes its way clear")


def _landed(problem: StepProblem) -> float:
    """m: a UAV this near its target has arrived for the stage (half its least step)."""
    levels = np.asarray(problem.speed_levels, dtype=float)
    least = levels[levels > 0].min() if np.any(levels > 0) else 0.0
    return 0.5 * float(least) * problem.tau


def _hold(problem: StepProblem) -> OptimizeResult:
    """Every UAV holds (the sequential level out of time before a mover was found)."""
    levels, headings = np.zeros(problem.size, dtype=np.int64), np.zeros(problem.size)
    verdict = problem.evaluate(levels[None, :], headings[None, :])
    return OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                          float(verdict.violation[0]), 0, 1, 0.0,
                          "escalation: sequential, out of time: all hold")


def _way(field: GuidanceField, start: np.ndarray, spacing: float) -> np.ndarray:
    """(K, 2) m: points `spacing` apart along the field's geodesic from start (2,) m to
    its one target, descending its direction (at most 4 x the way's length / spacing)."""
    points = [np.asarray(start, dtype=float)]
    total = float(field.cost_to_go(points[0][None, :])[0])
    target = field.targets[0]
    for _ in range(int(4 * total / spacing) + 1):
        p = points[-1]
        left, heading = field.cost_and_direction(p[None, :])
        if left[0] <= spacing:
            break
        points.append(p + spacing * np.array([portable.cos(heading[0]),
                                              portable.sin(heading[0])]))
    points.append(target)
    return np.array(points)


def _one_way(problem: StepProblem, cost: np.ndarray, levels: np.ndarray,
             headings: np.ndarray, elevations: np.ndarray | None = None) -> OptimizeResult:
    """Level 2: the UAV with farthest to go leads; UAVs whose guidance direction (headings
    (N,) rad, in 3D with elevations (N,) rad) points against the leader's (a negative dot
    product) hold, the rest fly their own step (levels (N,) int), repaired by
    `fallback.give_way` with priority to the farther to go (cost (N,) m)."""
    lead = int(np.argmax(cost))
    if elevations is None:
        against = portable.cos(headings - headings[lead]) < 0.0
    else:
        way = velocity(np.ones(problem.size), headings, elevations)  # (N, 3) unit
        against = way @ way[lead] < 0.0
    levels = np.where(against, 0, levels).astype(np.int64)
    levels, headings = safe.give_way(problem, levels, headings, cost, elevations=elevations)
    e = None if elevations is None else elevations[None, :]
    verdict = problem.evaluate(levels[None, :], headings[None, :], e)
    return OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                          float(verdict.violation[0]), 0, 1, 0.0, "escalation: one way",
                          elevations=elevations)
