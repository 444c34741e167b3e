"""The set-up schedule: the one owner of a step's set-up cost model and of what each piece
may take of the step's deadline.

A guided step's set-up has pieces that can wait: the assignment's field, its targets'
shortest paths, the re-solve of a new target set, the planning field's rebuild with its
targets' shortest paths. The pieces that grow with the input are cut part-way: a field's
graph (O(M³) in its M discs, `build_field`) and its targets' shortest paths (one Dijkstra
a target, `solve_within`) run in slices with the clock read between, and what the
deadline leaves goes on at a later step while the last field (or straight lines) steers;
each gets at least PROGRESS of the budget a step, so a step whose rest alone takes more
than the budget (a slow machine, 1,000 UAVs on 2 ms) still advances them. A piece that
cannot be cut (the re-solve, one scipy call) is asked whether its predicted seconds still
leave the rest of the step (`fits`) and reports what it took (`took`); one that does not
fit is deferred (`defer`) and tried on the next step, its prediction shrunk by
DEFER_DECAY a step, never below the warm-up model's (so a measurement a preemption
inflated does not keep it out for good, and a piece the model says no step holds is never
run).

**The rest of the step** (the floors) is what the last step measured
(`measure_floors`): after the assignment, building the step's problem, the fallback's
reserve and the ES's share; after the search's set-up (the field's queries, the horizon,
the seeds), the ES's start and one generation. Before the first step has measured them,
SETUP_FLOOR of the budget.

**Predicted costs**: a field's graph costs `build` s per disc², a target's shortest paths
`solve` s per disc², both first timed at warm-up (`eospp.planners.calibration`) and
re-measured whenever the planner builds or solves; the re-solve and the swap pass cost what
they took last time, before that their warm-up time for PAIRS_UAVS UAVs scaled by N² (the
re-solve's cost matrix) or N. With a counted budget (no time limit) every piece fits.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.planners.eospp import FALLBACK_BUILDS
from eospp.problem.guidance import GraphBuild, GuidanceField

SETUP_FLOOR = 0.5  # of a time budget: what set-up leaves the rest of a step before the first
# step has measured it
PAIRS_UAVS = 9  # UAVs of the swaps and the re-solve timed at warm-up
SOLVE_SLICE = 0.002  # s of shortest-path solves between two readings of the clock
DEFER_DECAY = 0.9  # a deferred piece's prediction shrinks by this a step (a measurement that
# a preemption inflated on a wall clock must not keep a piece out for good)
PROGRESS = 0.25  # of a time budget: what a piece cut part-way may take of a step whatever
# the floors (a step whose rest alone is longer than the budget still advances it)
GRAPHS = 2  # fields' graphs built over steps at once (the assignment's and the planning one's)


class SetupSchedule:
    """The cost model of a planner's set-up pieces on the budget's clock, and the floors
    the last step measured. One per planner; its stages ask it and report to it.

    unit: {"build": s per disc², "solve": s per target and disc², "resolve": s, "swaps":
    s}, the model as last measured; calibrated: the warm-up model no deferral shrinks
    below; seconds: {"swaps", "resolve"} s, what the piece took last time; deferred: steps
    each piece was deferred (the assignment resets it per target set); floor_plan,
    floor_es: s, the rest of the step after the assignment and after the search's set-up
    (None: not measured yet); marks: this step's clock readings at each stage."""

    def __init__(self, budget: Budget, units: dict[str, float]):
        self.budget = budget
        self.unit = dict(units)
        self.calibrated = dict(self.unit)
        self.seconds: dict[str, float] = {}
        self.deferred: dict[str, int] = {}
        self.floor_plan: float | None = None
        self.floor_es: float | None = None
        self.marks: dict[str, float] = {}
        # (the deadline's end, the clock reading) of its first `advancing` call
        self.progress: tuple[float, float] | None = None
        self.graphs: list[GraphBuild] = []  # fields' graphs being built over steps
        self.graph_seconds: dict[int, float] = {}  # s each of those took so far, by id

    # -- asking -----------------------------------------------------------------------

    def rest(self, floor: float | None) -> float:
        """s the rest of the step needs: `floor` as measured, SETUP_FLOOR of the budget
        before it is."""
        return SETUP_FLOOR * float(self.budget.seconds or 0.0) if floor is None else floor

    def fits(self, deadline: Deadline, seconds: float, floor: float | None) -> bool:
        """Whether a piece of set-up predicted to take `seconds` still leaves `floor` (s,
        the rest of the step as last measured; None: SETUP_FLOOR of the budget) before
        `deadline`. Always, without a time limit."""
        if deadline.end == math.inf:
            return True
        return deadline.remaining() - seconds >= self.rest(floor)

    def within(self, deadline: Deadline, floor: float | None) -> Deadline:
        """`deadline` less the rest of the step (`floor`, as in `fits`): the deadline of a
        piece that is never deferred but cut short (the filling, the swap pass)."""
        return Deadline(deadline.clock, deadline.end - self.rest(floor))

    def advancing(self, deadline: Deadline, floor: float | None) -> Deadline:
        """`within`, but never less than PROGRESS of the budget from the first such call
        on a deadline of this end (`progress`: the pieces given the same deadline share
        one floor, and a reading from another step's deadline is never reused), nor past
        `deadline`: the deadline of a field's graph and shortest paths, which so advance
        every step even where the rest alone takes more than the budget (a slower
        machine), by the step's deadline."""
        end = self.within(deadline, floor).end
        if deadline.end < math.inf and self.budget.seconds:
            if self.progress is None or self.progress[0] != deadline.end:
                self.progress = (deadline.end, deadline.clock())
            start = self.progress[1]
            end = max(end, min(deadline.end, start + PROGRESS * float(self.budget.seconds)))
        return Deadline(deadline.clock, end)

    def predicted(self, piece: str, n: int) -> float:
        """Predicted s of a piece that is not a field's ("swaps", "resolve") for n UAVs:
        what it took last time; before that, its time at warm-up for PAIRS_UAVS UAVs,
        scaled by n (swaps: neighbours) or n² (the re-solve's cost matrix)."""
        if piece in self.seconds:
            return self.seconds[piece]
        ratio = max(n, PAIRS_UAVS) / PAIRS_UAVS
        return self.unit[piece] * (ratio ** 2 if piece == "resolve" else ratio)

    # -- reporting --------------------------------------------------------------------

    def took(self, piece: str, seconds: float) -> None:
        """A piece ("swaps", "resolve") ran and took `seconds` s: its next prediction."""
        self.seconds[piece] = seconds

    def defer(self, piece: str, n: int = 0) -> None:
        """A piece did not fit this step: shrink its prediction by DEFER_DECAY, never below
        the warm-up model's (what a measurement a preemption inflated decays back to). A
        piece the model itself says no step can hold stays out: the decay alone let
        3d-scale-1000's re-solve of 1,000 x 1,000 times run at step 40, 681 ms in a 0.2 s
        step."""
        ratio = max(n, PAIRS_UAVS) / PAIRS_UAVS
        model = self.calibrated[piece] * (ratio ** 2 if piece == "resolve" else ratio)
        self.seconds[piece] = max(DEFER_DECAY * self.predicted(piece, n), model)
        self.deferred[piece] = self.deferred.get(piece, 0) + 1

    def mark(self, stage: str, deadline: Deadline | None) -> None:
        """The clock reading at which this step reached `stage` ("planned": after the
        assignment, "optimize", "setup": after the field, "es": the search starts)."""
        self.marks[stage] = (deadline or Deadline.never()).clock()

    # -- the timed pieces ---------------------------------------------------------------

    def build_field(self, deadline: Deadline, targets: np.ndarray, centers: np.ndarray,
                    radii: np.ndarray, bounds: np.ndarray, inflation: float,
                    like: GuidanceField | None, floor: float | None = None
                    ) -> GuidanceField | None:
        """`GuidanceField.build` (lazy) on these discs, or None while its own graph (no
        `like` to take one over) is still being built: under a time limit the graph's
        units run in slices (`GraphBuild`, by the model's seconds per disc² and what the
        slices took) up to `advancing(deadline, floor)`, and go on at the next call on the
        same discs (from whichever stage asks: the assignment's field and the planning
        field share one graph), the caller's last field or straight lines steering
        meanwhile. Re-measures the model's seconds per disc². Raises ValueError as the
        build does (a target outside the bounds)."""
        if like is not None and like.shares_graph(centers, radii, bounds, inflation):
            return GuidanceField.build(targets, centers, radii, bounds, inflation=inflation,
                                       eager=False, like=like)
        started = deadline.clock()
        graph = next((g for g in self.graphs if g.same((centers, radii, bounds, inflation))),
                     None)
        if graph is None:
            graph = GraphBuild(centers, radii, bounds, inflation)
            self.graphs = [*self.graphs[max(len(self.graphs) - GRAPHS + 1, 0):], graph]
            self.graph_seconds = {id(g): self.graph_seconds.get(id(g), 0.0)
                                  for g in self.graphs}  # an evicted graph's go
        discs = max(len(centers), 1) ** 2
        if deadline.end == math.inf:
            graph.advance(graph.remaining)
        else:
            per = self.unit["build"] * discs / max(graph.units, 1)  # s a unit, predicted
            self._sliced(graph.remaining, per, graph.advance, self.advancing(deadline, floor))
        self.graph_seconds[id(graph)] += deadline.clock() - started
        if not graph.done:
            return None
        self.graphs.remove(graph)
        f = GuidanceField.build(targets, centers, radii, bounds, inflation=inflation,
                                eager=False, graph=graph)
        seconds = self.graph_seconds.pop(id(graph))  # s, over every call that built it
        if len(centers):
            self.unit["build"] = seconds / discs
        return f

    def _sliced(self, count: int, per: float, run: Callable[[int], object],
                within: Deadline) -> int:
        """Run up to `count` units of a piece through `run(k)`: as many as fit `within` by
        `per` (s a unit, predicted), in slices of SOLVE_SLICE s with the clock read after
        each, the next slice only while it fits by the larger of `per` and what this
        call's slices took (the first slice of a cost nobody knows is one unit); without a
        time limit all at once. Returns the units run."""
        if within.end == math.inf:
            run(count)
            return count
        if per > 0.0:  # what the model says fits at all
            count = min(count, max(int(within.remaining() // per), 0))
        started, done = within.clock(), 0
        while done < count:
            took = (within.clock() - started) / done if done else 0.0  # s a unit
            each = max(per, took)
            size = max(1, int(SOLVE_SLICE // each)) if each > 0.0 else max(1, done)
            left = within.remaining()
            if each > 0.0:
                size = min(size, int(left // each))
            if size < 1 or left <= 0.0:
                break
            size = min(size, count - done)
            run(size)
            done += size
        return done

    def solve_within(self, field: GuidanceField, deadline: Deadline, floor: float | None
                     ) -> bool:
        """Solve as many of the field's unsolved targets as fit before `floor` (s left, as
        in `fits`) by the model's prediction, in slices of SOLVE_SLICE s with the clock read
        after each; a slice starts only while it also fits by what this call's slices took
        (the first slice of a cost the model does not know is one target). A solve slower
        than predicted (a slower or busier machine) so stops part-way, by the deadline but
        for one slice whatever N, and goes on at the next call. Re-measures the model's
        seconds per target and disc² (a slice a preemption inflated measures too much:
        when none fits, the prediction shrinks by DEFER_DECAY, never below the warm-up
        model's). True when none is left."""
        todo = field.unsolved()
        if not todo.size:
            return True
        discs = max(field.n_discs, 1) ** 2
        started, done = deadline.clock(), [0]

        def solve(k: int) -> None:
            field.solve(todo[done[0]:done[0] + k])
            done[0] += k

        self._sliced(todo.size, self.unit["solve"] * discs, solve,
                     self.advancing(deadline, floor))
        if done[0]:
            self.unit["solve"] = (deadline.clock() - started) / (done[0] * discs)
        else:  # none fitted: as a deferred piece's, the prediction shrinks (`defer`)
            self.unit["solve"] = max(DEFER_DECAY * self.unit["solve"],
                                     self.calibrated["solve"])
        return field.unsolved().size == 0

    def measure_floors(self, deadline: Deadline, result: OptimizeResult | None,
                       fallback_seconds: float) -> None:
        """What this step needed after its set-up, for the next step's decisions: from the
        end of the search's set-up, the ES's start and first generation (its share); from
        the end of the assignment, building the step's problem, the fallback's reserve
        (`fallback_seconds`, what its fixed part took last) and that. result: the step's
        optimiser result (None: none ran)."""
        marks = self.marks
        if deadline.end == math.inf or "setup" not in marks or "es" not in marks:
            return
        generation = 0.0 if result is None else result.wall_time / (result.nit + 1)
        self.floor_es = (marks["es"] - marks["setup"]) + 2.0 * generation
        build = marks["optimize"] - marks["planned"]
        self.floor_plan = build + max(FALLBACK_BUILDS * build, fallback_seconds) \
            + self.floor_es


def rounds_within(deadline: Deadline) -> Callable[[], bool]:
    """A `stop` for rounds of work: asked after each round, True when another round as long
    as the last would end past `deadline` (the first round is timed from this call)."""
    marks = [deadline.clock()]

    def stop() -> bool:
        now = deadline.clock()
        last, marks[0] = now - marks[0], now
        return deadline.end - now < last

    return stop
