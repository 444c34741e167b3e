"""The `guided` preset, the default `eospp` planner: never stuck, first to arrive.

Same observe → plan → execute loop, same one-step problem, hard constraints, fallback and
command contract as the paper planner (`eospp.planners.eospp`); what a candidate is ranked
by, where the search starts and which optimiser runs change:

1. **Global guidance.** The distance to the target becomes the cost-to-go around the static
   obstacles known so far (`eospp.problem.guidance.GuidanceField`, a geodesic distance), so
   no arrangement of obstacles is a local minimum. The field is built from the observed
   obstacles with zero velocity (clearance discs, inflated by δ/2 so a path keeps off the
   hard boundary) and rebuilt only when they change (limited sensing brings new ones) or
   the targets do; per-target shortest paths are solved lazily, so only targets that some
   UAV cannot see pay for them. A UAV that has dropped out hovers for good: it is a static
   disc (radius d_uav) like any other. Per step the field is queried once per UAV, for its
   cost-to-go and first-leg heading, which give the local model `Guide` (anchor a few
   metres along the first leg); candidates are never queried one by one, which keeps
   1,000 UAVs in a forest within budget.
2. **Multi-step prediction** (`eospp.problem.horizon`, `[planner] horizon`, default 5
   steps): each candidate is scored by its first control followed by a guided rollout, with
   moving obstacles predicted along their observed velocity; predicted conflicts of later
   steps with obstacles cost, the hard constraints stay those of the first step. In a drift
   (the disturbance observer's estimate) the seeds crab against it, a UAV keeps station by
   aiming at its target less the drift, and one with time to spare paces itself to arrive
   with the swarm's last (`paced_levels`) instead of keeping station, turning, meanwhile.
3. **Deadlock resolution**: a UAV whose cost-to-go has not dropped for `STALL_STEPS` steps
   takes a temporary sub-goal to one side of its guidance direction (the fast preset's
   escape timers, `eospp.optimizers.coevolution.advance_escapes`, reused).
3b. **Head-on encounters: the roundabout rule** (`yield_right`): a UAV closing head-on on
   another (within `YIELD_RANGE` d_uav, each inside the other's `YIELD_CONE` around its
   straight line to its target, nearer than that target) yields to its right: its guidance
   heading, the seeds along it and its anchor (`ANCHOR_AHEAD` along it, not final) turn
   `YIELD_ANGLE` clockwise for the step. Both of a pair yield, so they pass left side to
   left side and a ring crossing at its centre becomes a roundabout instead of a jam; both
   optimisers see it (the coevolution aims at the same anchors). The hard constraints are
   untouched (docs/decisions.md: circle-16 147 → 105 steps, circle-64 400 → 247).
4. **The obvious candidates are always in the initial population**: hover, every UAV
   straight along its guidance direction at each speed level, every UAV at the level that
   lands closest to its target (a UAV that has arrived stays), and the previous step's
   best.
5. **Makespan-first assignment** (when the scenario leaves it to the planner, `[swarm]
   assignment = "auto"`): the world assigns with `assign` (`ASSIGNMENT`: CAPT's least sum
   of squared ways, on straight lines) at the start, on dropouts and at each leg; whenever
   the set of targets is new, the first plan re-solves it on guidance distances; on every
   step two UAVs exchange targets when that shortens the longer of their two ways by more
   than `SWAP_HYSTERESIS_STEPS` top-speed steps, and a UAV that swapped keeps its target
   until the set of targets changes again (so swaps never oscillate: at most N changes per
   target set). The plan carries the change (`Plan.assignment`); docs/decisions.md.
6. **One default for every size**: the joint ES with the horizon for swarms of up to
   `ES_UP_TO` UAVs; above, the per-UAV coevolution of the fast preset (warm-started, its
   own stall escapes, and the right of way to the UAV with farther to go, `RIGHT_OF_WAY`),
   on the guided anchors instead of the targets, one step deep (the
   rollout's pair terms grow with N x horizon x candidates; docs/decisions.md).
7. **Under acceleration limits** (`[dynamics]`) the horizon predicts with the
   plant (`HorizonProblem.plant_rollout`: from each UAV's current velocity, braking to stop
   on its target) and ranks by the stopping points' cost-to-go; the hard constraints stay
   the step problem's braking check, so the safety argument of docs/dynamics.md holds
   unchanged. Two more seeds (`plant_candidates`); no discs at settled UAVs' targets; a UAV
   whose speed is changing is not stalled. Above `ES_UP_TO` the coevolution runs as
   without limits (its per-UAV terms predict eq. 1; its result is judged by the step
   problem's braking check, and the fallback is plant-aware).

0. **Anytime: the cheap layer first.** After the set-up and before any search, every
   step has a plan made in bounded time (`_cheap`): every UAV along its guidance heading
   at its own level (the obvious candidates' row below; in 3D straight at its anchor), the
   UAV with less to go turned aside or slowed in every predicted conflict until none is
   left (`fallback.give_way`), judged by the step problem's hard constraints. The optimiser
   refines it with what is left of the deadline, and its answer stands unless it is
   infeasible, found by no generation, or hovers all while the cheap plan moves some UAV
   (`_anytime`): then the cheap plan is flown. Under a time limit the coevolution also
   takes the cheap plan as a seed against its warm start. So a budget too short for any
   generation, a loaded machine or set-up that used the step never freezes the swarm
   (docs/decisions.md).

8. **Set-up within the deadline** (a time budget; with a counted one every piece runs
   when due, as before). A step's set-up has pieces that can wait: the assignment's field
   (rebuilt when the static obstacles or the target set change), its targets' shortest
   paths, the re-solve of a new target set on them, the planning field's rebuild (targets
   moved by the filling, a UAV settled, an obstacle seen) with its targets' shortest
   paths. Two more never wait: the swap pass stops after the round after which another
   as long would not leave the rest of the step (at least one round), and the filling
   expands the clusters of a new target set within the deadline less the ES's share, the
   rest on later steps. A re-solve deferred `DEFER_LIMIT` steps gives way to the world's
   straight-line assignment, improved by the swaps every step. Each other piece runs only
   if the time left on the step's deadline, less its predicted cost, still holds the rest
   of the step: before `reassign`, building the step's problem, the fallback's reserve and
   the ES's share; inside `optimize` (whose deadline is already net of the reserve), the
   ES's share: the set-up after the pieces (the field's queries, the horizon, the seeds),
   the ES's start and one generation. Those floors are what the last step measured
   (`SETUP_FLOOR` of the budget before the first). Otherwise the step plans with what it
   has (the last field, one kept in sorted order only if it holds the step's target points,
   or straight lines; the world's assignment; the real targets) and
   the piece is tried again on the next step, its prediction shrunk by `DEFER_DECAY` a
   step, never below the warm-up model's (so a measurement a preemption inflated does not
   keep it out for good, and a field the model says no step holds is never built: its
   stale field or straight lines stand, and the cheap layer flies). A field's
   shortest paths are solved as many targets as fit a step when not all do, so a field
   too large for one step is ready after a few (spread over steps); it replaces the last
   one only once every target is solved.
   **Predicted costs**: a field's graph costs `build` s per disc², a target's shortest
   paths `solve` s per disc², both first timed at warm-up on a wall of CALIBRATION_DISCS
   discs (the least of three runs, on the budget's clock) and re-measured whenever the
   planner builds or solves; the re-solve and the swap pass cost what they took last
   time, before that their warm-up time for PAIRS_UAVS UAVs scaled by N² (the re-solve's
   cost matrix) or N. The assignment field and the planning field share one
   graph (`GuidanceField.build(like=)`) whenever they have the same discs (no UAV has
   settled), and the planning field takes over the assignment field's solved targets.
   **Why a stale field is safe**: the field only ranks candidates and seeds the search;
   the hard constraints (separation, clearance, workspace, braking) are the step
   problem's, built fresh every step from the observation, and the fallback judges on it
   too. A stale or missing field can make a step slower, never unsafe.

In 3D the horizon is 2D: a 3D step is one step deep, each UAV aiming at its
target or, where a building stands between, at an anchor along a horizontal path around the
buildings' footprints (1. on the cylinders, `anchors_3d`), a stalled UAV at a sub-goal to
one side (3., the same timers), solved by the coevolution with its elevation gene at every
size (6., warm-started with the elevations flown): without a horizon the joint ES has
nothing over it in 3D, and measured it was slower (3d-city, 60 generations a step: about
400 steps with the joint ES, 282-290 with the coevolution; 3d-calm 53 with either, its
bound).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from eospp import portable
from eospp.geometry.heading import angles_of, wrap_heading
from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.coevolution import (
    CoevolutionConfig,
    CoevolutionOptimizer,
    CoevolutionState,
    advance_escapes,
)
from eospp.optimizers.es import MixedIntegerES, Population
from eospp.optimizers.result import OptimizeResult
from eospp.planners import fallback as safe
from eospp.planners.eospp import FALLBACK_BUILDS, EOSPPPlanner
from eospp.planners.filling import Filling
from eospp.planners.filling import clusters as filling_clusters
from eospp.planners.settings import PlannerSettings
from eospp.problem.assignment import DENSE_UP_TO, AssignmentRule, assign, improve_by_swaps
from eospp.problem.guidance import GuidanceField
from eospp.problem.horizon import Guide, HorizonProblem, arrival_speed
from eospp.problem.step import StepProblem

ES_UP_TO = 32  # UAVs: the joint ES with the horizon up to here, the coevolution above
ANCHOR_AHEAD = 4.0  # m, how far along the first leg of its path a blocked UAV's anchor is
VISIBLE = 1e-6  # m: a cost-to-go within this of the straight distance means "in sight"
STALL_STEPS = 8  # steps without PROGRESS before a UAV takes a sub-goal to one side
PROGRESS = 0.05  # m per step of cost-to-go: less counts as no progress
ASSIGNMENT = AssignmentRule.SQUARED  # at the start: CAPT's least sum of squared ways,
# then the swaps below (scale-100: 39 steps, the bound; the bottleneck rule with min-sum or
# squared ties: 40; docs/decisions.md)
SWAP_HYSTERESIS_STEPS = 2.0  # a swap must shorten the longer way by this many s_max τ
SETTLED_SLACK = 0.5  # × the inflation, off a settled UAV's disc in the field: a lane between two
# settled UAVs 2 (d_uav + inflation) apart stays open (crossing's 4 m target grid)
PACE_MARGIN = 2.0  # steps: in a drift a UAV paces itself to arrive this long before the last
SETUP_FLOOR = 0.5  # of a time budget: what set-up leaves the rest of a step before the first
# step has measured it
CALIBRATION_DISCS = 24  # discs of the field timed at warm-up (the per-disc cost model)
PAIRS_UAVS = 9  # UAVs of the swaps and the re-solve timed at warm-up
DEFER_DECAY = 0.9  # a deferred piece's prediction shrinks by this a step (a measurement that
# a preemption inflated on a wall clock must not keep a piece out for good)
DEFER_LIMIT = 25  # steps: a re-solve deferred this often gives way to its degraded form
# (the world's straight-line assignment, improved by the swaps every step)
YIELD_RANGE = 6.0  # × d_uav: a UAV closing head-on on another this near yields to its right
YIELD_CONE = portable.cos(np.pi / 3)  # head-on: each is within 60° of the other's way to its target
YIELD_ANGLE = np.pi / 4  # rad, clockwise off the guidance heading while it yields (π/6, π/3:
# circle-16 117 and 107 steps, against 105)
ESCAPE = CoevolutionConfig(stall_steps=STALL_STEPS, escape_steps=10,
                           escape_angle=np.pi / 3, escape_reach=4.0)
RIGHT_OF_WAY = 5.0  # × the pair penalty: above ES_UP_TO a UAV pays this for standing in
# the straight step of a neighbour with farther to go (docs/performance.md)
COEVOLUTION = CoevolutionConfig(right_of_way=RIGHT_OF_WAY)


class GuidedPlanner(EOSPPPlanner):
    """EOSPP with guidance, a horizon and deadlock resolution; see the module docstring."""

    name = "eospp-guided"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng)
        self._field: GuidanceField | None = None
        self._coevolution = CoevolutionOptimizer(COEVOLUTION)
        self._warm: tuple[np.ndarray, np.ndarray, CoevolutionState | None] | None = None
        self._warm_elevations: np.ndarray | None = None  # (N,) rad, 3D: the last flown
        self._cost: np.ndarray | None = None  # (N,) m, cost-to-go at the last step
        self._stall: np.ndarray | None = None
        self._escape: np.ndarray | None = None
        self._drift: np.ndarray | None = None  # (2,) m/s, the observer's, this step
        self._heading: np.ndarray | None = None  # (N,) rad, the last heading flown
        self._speed: np.ndarray | None = None  # (N,) m/s, with dynamics: the last speed flown
        self._targets: np.ndarray | None = None  # (N, 2) m, the target set, sorted
        self._assign_field: GuidanceField | None = None  # around the static obstacles
        self._kept: np.ndarray | None = None  # (N,) bool by sorted target: its UAV swapped
        self._filling = Filling()  # tight target formations: expand, then contract
        self._lengths: np.ndarray | None = None  # (N, L) m, each UAV's step at each level
        self._shift: np.ndarray | None = None  # (2,) m, the drift's displacement this step
        _warm_up_guidance()
        # Deadline-aware set-up (module docstring, "Set-up within the deadline"): the cost
        # model on the budget's clock, and what the last step needed after each stage.
        self._unit = dict(_UNITS.get(budget.clock(), _UNITS[time.perf_counter]))
        self._calibrated = dict(self._unit)  # the warm-up model: no deferral shrinks below it
        self._seconds: dict[str, float] = {}  # s, the last "swaps" pass, "resolve"
        self._resolve = False  # the target set's re-solve on guidance distances is due
        self._deferred: dict[str, int] = {}  # steps each piece was deferred, this target set
        self._floor_plan: float | None = None  # s, after reassign: the rest of the step
        self._floor_es: float | None = None  # s, after optimize's set-up: the ES's share
        self._marks: dict[str, float] = {}  # clock readings of this step's stages
        self._pending: GuidanceField | None = None  # a planning field solved over steps
        self._last_result: OptimizeResult | None = None  # the last step's optimiser result

    # -- assignment ------------------------------------------------------------------

    @staticmethod
    def assign(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """The world's assignment under "auto" (start, dropouts, legs), on straight lines:
        positions (N, D) m, targets (K, D) m -> (N,) int. The first plan re-solves it on
        guidance distances."""
        return assign(ASSIGNMENT, positions, targets)

    def _plan(self, observation: Observation, deadline: Deadline | None = None) -> Plan:
        # The swaps are part of the step: the deadline starts before them (about 29 ms a
        # step at 1,000 UAVs), so the ES gets what they leave and the plan is still on time.
        deadline = self.budget.deadline() if deadline is None else deadline
        # a mixed swarm keeps the world's assignment by time (the swaps compare distances)
        order = (self.reassign(observation, deadline)
                 if observation.reassign and not observation.mixed else None)
        self._marks = {"planned": deadline.clock()}
        if order is None:
            plan = super()._plan(observation, deadline)
        else:
            swapped = dataclasses.replace(observation, targets=observation.targets[order])
            plan = dataclasses.replace(super()._plan(swapped, deadline), assignment=order)
        self._measure_floors(deadline)
        return plan

    # -- set-up within the deadline ----------------------------------------------------

    def _fits(self, deadline: Deadline, seconds: float, floor: float | None) -> bool:
        """Whether a piece of set-up predicted to take `seconds` still leaves `floor` (s,
        the rest of the step as last measured; None: SETUP_FLOOR of the budget) before
        `deadline`. Always, without a time limit."""
        if deadline.end == math.inf:
            return True
        if floor is None:
            floor = SETUP_FLOOR * float(self.budget.seconds or 0.0)
        return deadline.remaining() - seconds >= floor

    def _build_field(self, deadline: Deadline, targets: np.ndarray, centers: np.ndarray,
                     radii: np.ndarray, bounds: np.ndarray, inflation: float,
                     like: GuidanceField | None) -> GuidanceField:
        """`GuidanceField.build` (lazy), timed: a build of its own graph (no `like`, which
        the caller picked by `_sharing`) re-measures the model's seconds per disc²."""
        started = deadline.clock()
        f = GuidanceField.build(targets, centers, radii, bounds, inflation=inflation,
                                eager=False, like=like)
        if like is None and len(centers):
            self._unit["build"] = (deadline.clock() - started) / len(centers) ** 2
        return f

    def _predicted(self, piece: str, n: int) -> float:
        """Predicted s of a piece that is not a field's ("swaps", "resolve") for n UAVs:
        what it took last time; before that, its time at warm-up for PAIRS_UAVS UAVs,
        scaled by n (swaps: neighbours) or n² (the re-solve's cost matrix)."""
        if piece in self._seconds:
            return self._seconds[piece]
        ratio = max(n, PAIRS_UAVS) / PAIRS_UAVS
        return self._unit[piece] * (ratio ** 2 if piece == "resolve" else ratio)

    def _defer(self, piece: str, n: int = 0) -> None:
        """A piece did not fit this step: shrink its prediction by DEFER_DECAY, never below
        the warm-up model's (what a measurement a preemption inflated decays back to). A
        piece the model itself says no step can hold stays out: the decay alone let
        3d-scale-1000's re-solve of 1,000 x 1,000 times run at step 40, 681 ms in a 0.2 s
        step."""
        if piece == "build":
            self._unit["build"] = max(DEFER_DECAY * self._unit["build"],
                                      self._calibrated["build"])
        else:
            ratio = max(n, PAIRS_UAVS) / PAIRS_UAVS
            model = self._calibrated[piece] * (ratio ** 2 if piece == "resolve" else ratio)
            self._seconds[piece] = max(DEFER_DECAY * self._predicted(piece, n), model)
        self._deferred[piece] = self._deferred.get(piece, 0) + 1

    def _build_seconds(self, centers: np.ndarray) -> float:
        """Predicted s for a field's own graph on these discs."""
        return self._unit["build"] * len(centers) ** 2

    def _solve_within(self, field: GuidanceField, deadline: Deadline, floor: float | None
                      ) -> bool:
        """Solve as many of the field's unsolved targets as fit before `floor` (s left, as
        in `_fits`); True when none is left."""
        todo = field.unsolved()
        per = self._unit["solve"] * max(field.n_discs, 1) ** 2
        if deadline.end < math.inf and per > 0.0:
            if floor is None:
                floor = SETUP_FLOOR * float(self.budget.seconds or 0.0)
            todo = todo[: max(int((deadline.remaining() - floor) // per), 0)]
        self._solve(field, deadline, todo)
        return field.unsolved().size == 0

    def _solve(self, field: GuidanceField, deadline: Deadline, todo: np.ndarray) -> None:
        """Solve targets `todo` (K,) int of the field now, timed: re-measures the model's
        seconds per target and disc²."""
        if not todo.size:
            return
        started = deadline.clock()
        field.solve(todo)
        self._unit["solve"] = (deadline.clock() - started) / (todo.size
                                                              * max(field.n_discs, 1) ** 2)

    def _solve_seconds(self, field: GuidanceField) -> float:
        """Predicted s to solve the field's unsolved targets."""
        return self._unit["solve"] * max(field.n_discs, 1) ** 2 * field.unsolved().size

    def _measure_floors(self, deadline: Deadline) -> None:
        """What this step needed after its set-up, for the next step's decisions: from the
        end of optimize's set-up, the ES's start and first generation (its share); from
        the end of reassign, building the step's problem, the fallback's reserve and that."""
        marks = self._marks
        if deadline.end == math.inf or "setup" not in marks or "es" not in marks:
            return
        result = self._last_result
        generation = 0.0 if result is None else result.wall_time / (result.nit + 1)
        self._floor_es = (marks["es"] - marks["setup"]) + 2.0 * generation
        build = marks["optimize"] - marks["planned"]
        self._floor_plan = build + max(FALLBACK_BUILDS * build, self._fallback_seconds) \
            + self._floor_es

    # -- assignment ------------------------------------------------------------------

    def reassign(self, observation: Observation, deadline: Deadline | None = None
                 ) -> np.ndarray | None:
        """A better assignment of the observed targets, or None to keep them: (N,) int,
        observed UAV i takes observation.targets[result[i]]. A new target set (the first
        step, a dropout, a leg) is solved afresh by `ASSIGNMENT` on guidance distances
        (with static obstacles, up to DENSE_UP_TO UAVs), in 3D under `max_vertical_speed`
        on the ways' times (`way`: a climb at the limit counts as its time at top speed);
        else the world's straight-line assignment by the same rule stands. Then, on every
        step, pairs exchange targets as `improve_by_swaps` finds (the longer of the two ways
        shorter by more than `SWAP_HYSTERESIS_STEPS` top-speed steps), except UAVs that
        swapped before.
        deadline: the step's; what does not fit is deferred to a later step (None: the
        world's assignment stands this step; module docstring)."""
        deadline = Deadline.never() if deadline is None else deadline
        floor = self._floor_plan
        pos, tgt = observation.positions, observation.targets
        held = np.lexsort(tgt.T[::-1])  # held[k]: the UAV whose target is k-th in order
        targets = tgt[held]
        current = np.empty(len(held), dtype=np.intp)
        current[held] = np.arange(len(held))
        ready, field = self._assignment_field(observation, targets, deadline)
        if not ready:
            return None
        n = len(pos)
        lim = observation.limits
        top = float(max(lim.speed_levels))
        climb = lim.max_vertical_speed if observation.dimension == 3 else None

        def way(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            """m: the straight ways of UAVs i to sorted targets k; in 3D under a vertical
            limit at least the climb or descent there, in metres at top speed (time x s_max:
            a steep way takes longer than its length says)."""
            rel = pos[i] - targets[k]
            length = np.linalg.norm(rel, axis=-1)
            return length if climb is None else np.maximum(length,
                                                           np.abs(rel[..., 2]) * top / climb)

        if self._targets is None or not np.array_equal(self._targets, targets):
            self._targets, self._kept = targets, np.zeros(len(targets), dtype=bool)
            self._deferred.pop("resolve", None)
            self._resolve = (field is not None or climb is not None) and n <= DENSE_UP_TO
        if field is not None and deadline.end < math.inf and field.unsolved().size:
            # the targets' shortest paths first (the re-solve and the swaps query them),
            # spread over the steps until the rest fits
            if not self._fits(deadline, self._solve_seconds(field), floor):
                self._solve_within(field, deadline, floor)
                return None
            self._solve(field, deadline, field.unsolved())
        swaps = self._predicted("swaps", n)
        base = current
        if self._resolve:
            if not self._fits(deadline, self._predicted("resolve", n) + swaps, floor):
                self._defer("resolve", n)
                if self._deferred.get("resolve", 0) >= DEFER_LIMIT:
                    self._resolve = False  # degraded: the world's assignment and the swaps
                return None
            started = deadline.clock()
            cost = (_guidance_costs(field, pos, targets) if field is not None
                    else way(*np.indices((n, len(targets)))))
            base = assign(ASSIGNMENT, pos, targets, cost=cost)
            self._kept[:] = False
            self._resolve = False
            self._seconds["resolve"] = deadline.clock() - started
        # the swap pass is never deferred: under a time limit it stops after the round
        # after which another like it would not leave the rest of the step (`floor`)
        stop = None
        if deadline.end < math.inf:
            rest = SETUP_FLOOR * float(self.budget.seconds or 0.0) if floor is None else floor
            stop = _rounds_within(Deadline(deadline.clock, deadline.end - rest))
        started = deadline.clock()
        kept = self._kept[base]  # (N,) bool by UAV: it swapped before, its target stays

        def straight(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            return np.where(kept[i] & (k != base[i]), np.inf, way(i, k))

        def around(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            far = kept[i] & (k != base[i])
            way = np.full(len(i), np.inf)
            way[~far] = field.cost_to_go_one(pos[i[~far]], k[~far])
            return way

        hysteresis = SWAP_HYSTERESIS_STEPS * top * lim.tau
        chosen = improve_by_swaps(pos, targets, base, hysteresis=hysteresis,
                                  cost=straight if field is None else around,
                                  bound=None if field is None else straight, stop=stop)
        self._kept[chosen[chosen != base]] = True
        self._seconds["swaps"] = deadline.clock() - started
        if np.array_equal(chosen, current):
            return None
        return held[chosen]

    def _assignment_field(self, observation: Observation, targets: np.ndarray,
                          deadline: Deadline) -> tuple[bool, GuidanceField | None]:
        """The guidance field to the sorted targets around the observed static obstacles
        (as `field`'s, without arrived UAVs), rebuilt when they change; None without
        static obstacles (straight lines) or outside 2D. First: False when a rebuild was
        due and did not fit in the deadline (deferred)."""
        static = ~np.any(observation.obstacle_velocities != 0.0, axis=1)
        if observation.dimension != 2 or not static.any():
            return True, None
        centers = observation.obstacle_centers[static]
        radii = (observation.obstacle_radii + observation.obstacle_clearance)[static]
        f = self._assign_field
        if (f is not None and np.array_equal(f.targets, targets)
                and not f.changed(centers, radii)):
            return True, f
        inflation = 0.5 * self.settings.delta
        like = _sharing(centers, radii, observation.bounds, inflation, f, self._field)
        if like is None and not self._fits(deadline, self._build_seconds(centers),
                                           self._floor_plan):
            self._defer("build")
            return False, None
        try:
            f = self._build_field(deadline, targets, centers, radii, observation.bounds,
                                  inflation, like)
        except ValueError:
            f = None
        self._assign_field = f
        return True, f

    def problem(self, observation: Observation, drift: np.ndarray | None = None,
                max_pairs: int | None = None, aim_drift: np.ndarray | None = None
                ) -> StepProblem:
        if drift is None:  # the step's own problem: remember the drift for the horizon
            self._drift = (self._observer.estimate(observation)
                           if self.settings.disturbance_observer else None)
            lim = observation.limits
            self._lengths = observation.speed_table() * lim.tau  # (N, L) m, each UAV's steps
            flat = observation.dimension == 2
            # The crab headings and the pacing are 2D; in 3D (no horizon to predict the
            # drift) the step itself is posed in the drifting frame instead, so what the ES
            # finds feasible keeps the margins in the wind too.
            self._shift = None if self._drift is None or not flat else lim.tau * self._drift
            if not flat and self._drift is not None:
                drift = self._drift
        return super().problem(observation, drift, max_pairs, aim_drift)

    # -- guidance --------------------------------------------------------------------

    def field(self, problem: StepProblem, deadline: Deadline | None = None
              ) -> GuidanceField | None:
        """The guidance field for the step's targets and static obstacles (rebuilt only
        when those change); None when it cannot be built (a target outside the bounds).
        deadline: the ES's; a rebuild that does not fit keeps the last field (above
        ES_UP_TO only if it holds the same target points; else straight lines: None) for
        this step and is built, and its targets solved, over later ones."""
        static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        centers = problem.obstacle_centers[static]
        radii = (problem.obstacle_radii + problem.obstacle_clearance)[static]
        inflation = 0.5 * problem.delta
        if problem.size <= ES_UP_TO and problem.dynamics is None:
            # UAVs that have arrived hover at their targets: discs of radius d_uav there
            # (plus half the inflation: no lane so narrow that only its centre line keeps
            # d_uav, none closed between targets 4 m apart), so the others route around
            # them; the field changes only when one arrives or leaves. Not under acceleration
            # limits: UAVs settle over several steps there (overshoot, braking), the discs
            # came and went, and each time the costs-to-go of the UAVs nearby jumped by
            # metres (a 2 x 2 grid to targets 2 m apart took twice its bound, 1.1 x without
            # them); the horizon's conflicts keep them apart.
            reach = float(problem.speed_levels.max()) * problem.tau
            settled = np.hypot(*(problem.targets - problem.positions).T) <= reach
            centers = np.vstack([centers, problem.targets[settled]])
            radii = np.concatenate([radii, np.full(int(settled.sum()),
                                                   problem.d_uav - SETTLED_SLACK * inflation)])
            targets = problem.targets
        else:
            # Without settled discs the field depends on the set of targets only: it is kept
            # in their sorted order, so a swap of targets between UAVs (every few steps at
            # 1,000 UAVs) does not rebuild it and solve its lazy Dijkstras again (that took
            # 0.3-0.45 s CPU a time on scale-1000-obstacles); `guide` queries it by index.
            targets = problem.targets[np.lexsort(problem.targets.T[::-1])]
        deadline = Deadline.never() if deadline is None else deadline
        f = self._field
        if _built_for(f, targets, centers, radii):
            return f
        # the last field, while a rebuild waits (`guide` queries it by UAV, or by target
        # point when it holds this step's in another order); a sorted one (above ES_UP_TO)
        # only if it holds this step's target points: for another target set its k-th
        # target is no UAV's (straight lines then, None)
        sorted_field = targets is not problem.targets
        stale = f if f is not None and len(f.targets) == problem.size and (
            not sorted_field or _target_index(f.targets, problem.targets) is not None) \
            else None
        new = self._pending if _built_for(self._pending, targets, centers, radii) else None
        if new is None:
            like = _sharing(centers, radii, problem.bounds, inflation, f, self._assign_field,
                            self._pending)
            if like is None and not self._fits(deadline, self._build_seconds(centers),
                                               self._floor_es):
                self._defer("build")
                return stale
            try:
                new = self._build_field(deadline, targets, centers, radii,
                                        problem.bounds, inflation, like)
            except ValueError:
                self._field = self._pending = None
                return None
        if deadline.end < math.inf:  # its targets' shortest paths now, or over the next steps
            if self._fits(deadline, self._solve_seconds(new), self._floor_es):
                self._solve(new, deadline, new.unsolved())
            elif not self._solve_within(new, deadline, self._floor_es):
                self._pending = new
                return stale
        self._field, self._pending = new, None
        return new

    def guide(self, problem: StepProblem, formation: np.ndarray | None = None,
              deadline: Deadline | None = None) -> tuple[Guide, np.ndarray, np.ndarray]:
        """The step's local cost-to-go model, and each UAV's cost-to-go (N,) m and guidance
        heading (N,) rad; escaping UAVs steer for their sub-goal instead. formation: (N,)
        bool, UAVs guided by the straight distance (`eospp.planners.filling`). deadline:
        the ES's, for the field's rebuild (`field`)."""
        pos, tgt = problem.positions, problem.targets
        straight = np.hypot(*(tgt - pos).T)
        direct = portable.arctan2(tgt[:, 1] - pos[:, 1], tgt[:, 0] - pos[:, 0])
        # a swarm all in formation needs no field (and its moving targets would rebuild it)
        f = None if formation is not None and formation.all() else self.field(problem,
                                                                             deadline)
        self._marks["setup"] = (deadline or Deadline.never()).clock()
        if f is None:
            cost, heading = straight, direct
        else:
            index = None if np.array_equal(f.targets, tgt) else _target_index(f.targets, tgt)
            if index is not None:  # sorted (above ES_UP_TO), or a stale field after a swap
                cost, heading = f.cost_and_direction_one(pos, index)
            else:  # this step's field, or a stale one for an older target set (`field`)
                cost, heading = f.cost_and_direction(pos)
            if formation is not None:
                cost, heading = np.where(formation, straight, cost), np.where(formation,
                                                                              direct, heading)
        visible = cost <= straight + VISIBLE
        ahead = np.minimum(ANCHOR_AHEAD, cost)
        unit = np.column_stack([portable.cos(heading), portable.sin(heading)])
        anchors = np.where(visible[:, None], tgt, pos + ahead[:, None] * unit)
        offsets = np.where(visible, 0.0, cost - ahead)
        final = visible.copy()
        turn = yield_right(pos, tgt, problem.d_uav)
        if turn.any():
            y = np.flatnonzero(turn)
            heading = heading.copy()
            heading[y] = heading[y] - YIELD_ANGLE
            side = np.column_stack([portable.cos(heading[y]), portable.sin(heading[y])])
            anchors[y] = pos[y] + ahead[y, None] * side
            offsets[y] = cost[y] - ahead[y]
            final[y] = False
        escape = self._escapes(problem, cost)
        if escape.any():
            e = np.flatnonzero(escape)
            side = heading[e] + np.sign(escape[e]) * ESCAPE.escape_angle
            heading = heading.copy()
            heading[e] = side
            anchors[e] = pos[e] + ESCAPE.escape_reach * np.column_stack([portable.cos(side),
                                                                        portable.sin(side)])
            offsets[e] = cost[e]
            final[e] = False
        return Guide(anchors, offsets, final), cost, wrap_heading(heading)

    def _escapes(self, problem: StepProblem, cost: np.ndarray) -> np.ndarray:
        """Advance the stall counters from the progress of the cost-to-go; (N,) int escape
        timers (signed by side, 0: none)."""
        n = problem.size
        if self._cost is None or len(self._cost) != n:
            stuck, self._stall, self._escape = None, None, None
        else:
            stuck = self._cost - cost < PROGRESS
            if problem.dynamics is not None:
                stuck &= ~self._changing_speed(problem)
        self._cost = cost
        self._stall, self._escape = advance_escapes(problem, ESCAPE, stuck, self._stall,
                                                    self._escape, self.rng)
        return self._escape

    def _changing_speed(self, problem: StepProblem) -> np.ndarray:
        """(N,) bool, under acceleration limits: the UAVs whose speed changed by more than
        half of a τ over the last step. One braking (an overshoot, a gust) or speeding up
        makes no progress for a few steps without being stuck: no escape for it."""
        assert problem.dynamics is not None
        speed = np.zeros(problem.size) if problem.velocities is None else np.hypot(
            *problem.velocities.T)
        last = self._speed
        self._speed = speed
        if last is None or len(last) != len(speed):
            return np.zeros(problem.size, dtype=bool)
        return np.abs(speed - last) > 0.5 * problem.dynamics.change(problem.tau)

    # -- the optimiser ---------------------------------------------------------------

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        if problem.dimension == 3:  # see `_optimize_3d`
            return self._optimize_3d(problem, deadline)
        self._marks["optimize"] = deadline.clock()
        formation = None
        if problem.dynamics is None:  # tight target formations: expand, then contract
            targets, formation = self._filling_step(problem, deadline)
            if targets is not problem.targets:
                problem = dataclasses.replace(problem, targets=targets)
        guide, cost, heading = self.guide(problem, formation, deadline)
        # The coevolution's per-UAV contributions know one speed table and d_uav only: a
        # mixed swarm of any size runs the joint ES with the horizon. With acceleration
        # limits the coevolution still runs above ES_UP_TO: its contributions
        # predict eq. (1), but on the guided anchors and with the step problem's exact
        # (braking) check of its result it flew show-sequence in 410 steps against 427 with
        # the joint ES on the plant-aware horizon, at a third of the time per step.
        pace = None if self._shift is None or problem.dynamics is not None else paced_levels(
            problem, guide, cost, heading, self._shift)  # (the plant paces itself by braking)
        seeds_l, seeds_h = obvious_candidates(problem, guide, heading, self._drift, pace)
        cheap = self._cheap(problem, seeds_l[1], seeds_h[1], cost, deadline)
        if deadline.passed():
            self._marks["es"] = deadline.clock()
            return cheap
        if problem.size > ES_UP_TO and not _mixed(problem):
            self._marks["es"] = deadline.clock()
            return _anytime(self._coevolve(dataclasses.replace(problem, targets=guide.anchors),
                                           deadline, cost, cheap), cheap)
        previous = self._heading if self._heading is not None and len(
            self._heading) == problem.size else None
        horizon = HorizonProblem(problem, guide, steps=self.settings.horizon,
                                 drift=self._drift, previous=previous, pace=pace)
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        initial = self._seeded(problem, guide, heading, pace)
        self._marks["es"] = deadline.clock()
        return _anytime(self._es.minimize(horizon, self.budget, self.rng, initial=initial,
                                          deadline=deadline), cheap)

    def _no_time_left(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        # the cheap layer still runs (its set-up pieces defer, the ES does not start)
        return self.optimize(problem, deadline)

    def _cheap(self, problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
               cost: np.ndarray, deadline: Deadline, elevations: np.ndarray | None = None
               ) -> OptimizeResult:
        """The cheap layer (module docstring, 0.): every UAV's step along its guidance
        (levels, headings (N,); 3D: elevations (N,) rad), the UAV with less to go (cost:
        (N,) m) turned aside or slowed in every predicted conflict (`fallback.give_way`),
        judged by the step problem's hard constraints."""
        levels, headings = safe.give_way(problem, levels, headings, cost, deadline,
                                         elevations)
        e = None if elevations is None else elevations[None, :]
        verdict = problem.evaluate(levels[None, :], headings[None, :], e)
        return OptimizeResult(levels, headings, float(verdict.log_fitness[0]),
                              float(verdict.violation[0]), 0, 1, 0.0, "cheap layer",
                              elevations=elevations)

    def _filling_step(self, problem: StepProblem, deadline: Deadline
                      ) -> tuple[np.ndarray, np.ndarray | None]:
        """`Filling.step` within the deadline less the ES's share (`_floor_es`): the
        clusters of a new target set are expanded as far as that leaves time, the rest on
        later steps (their UAVs fly to their real targets meanwhile)."""
        if deadline.end == math.inf:
            return self._filling.step(problem)
        floor = self._floor_es
        if floor is None:
            floor = SETUP_FLOOR * float(self.budget.seconds or 0.0)
        return self._filling.step(problem, Deadline(deadline.clock, deadline.end - floor))

    def _optimize_3d(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """A 3D step: the field and the horizon are 2D, so the step problem with each UAV
        aiming at its 3D anchor (`anchors_3d`), or while escaping a stall (3., the 2D
        timers) at a sub-goal ESCAPE.escape_angle to one side of it, solved by the
        coevolution (its 3D terms) at every size."""
        targets, _ = self._filling_step(problem, deadline)  # a tight block: expand, then
        # contract
        if targets is not problem.targets:
            problem = dataclasses.replace(problem, targets=targets)
        anchors, cost = self.anchors_3d(problem)
        escape = self._escapes(problem, cost)
        if escape.any():  # a sub-goal to one side, as in 2D (3.): turned about the vertical
            e = np.flatnonzero(escape)
            rel = anchors[e] - problem.positions[e]
            size = np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
            side = portable.arctan2(rel[:, 1], rel[:, 0]) + np.sign(escape[e]) * ESCAPE.escape_angle
            flat = np.hypot(rel[:, 0], rel[:, 1]) / size
            anchors = anchors.copy()
            anchors[e] = problem.positions[e] + ESCAPE.escape_reach * np.column_stack(
                [flat * portable.cos(side), flat * portable.sin(side), rel[:, 2] / size])
        aimed = dataclasses.replace(problem, targets=anchors)
        way = anchors - problem.positions
        heading, elevation = angles_of(way)
        steps = _level_table(problem) * problem.tau  # (N, L) m
        landing = np.argmin(np.abs(np.linalg.norm(way, axis=1)[:, None] - steps), axis=1)
        cheap = self._cheap(problem, landing.astype(np.int64), heading, cost, deadline,
                            elevation)
        if deadline.passed():
            return cheap
        return _anytime(self._coevolve(aimed, deadline, cost, cheap), cheap)  # (no right of way
        # in 3D yet)

    def anchors_3d(self, problem: StepProblem) -> tuple[np.ndarray, np.ndarray]:
        """What each UAV aims at in a 3D step, (N, 3) float, m, and its cost-to-go (N,) m
        (the horizontal path length and the climb, combined as the sides of a right
        triangle; the straight distance without buildings). The target itself when no
        building stands between; else a point ANCHOR_AHEAD along the first leg of the
        horizontal path around the buildings (a 2D `GuidanceField` of the cylinders'
        footprints, radius plus clearance, rebuilt only when the targets change), at the
        height the straight climb or descent to the target reaches there. Conservative:
        it routes around a building even where the UAV could fly over it."""
        targets = problem.targets
        centers = problem.cylinder_centers
        straight_3d = np.linalg.norm(targets - problem.positions, axis=1)
        if centers is None or not len(centers):
            return targets, straight_3d
        assert problem.cylinder_radii is not None
        radii = problem.cylinder_radii + problem.cylinder_clearance
        f = self._field
        if (f is None or len(f.targets) != problem.size
                or not np.array_equal(f.targets, targets[:, :2]) or f.changed(centers, radii)):
            try:
                f = GuidanceField.build(targets[:, :2], centers, radii, problem.bounds[:2],
                                        inflation=0.5 * problem.delta, eager=False)
            except ValueError:  # a target inside a footprint: no field, straight lines
                f = None
            self._field = f
        if f is None:
            return targets, straight_3d
        pos = problem.positions
        cost, heading = f.cost_and_direction(pos[:, :2])
        straight = np.hypot(*(targets[:, :2] - pos[:, :2]).T)
        around = np.isfinite(cost) & (cost > straight + VISIBLE)
        ahead = np.minimum(ANCHOR_AHEAD, cost)
        rise = np.divide(ahead, cost, out=np.zeros_like(cost), where=around)
        anchors = np.column_stack([pos[:, :2] + ahead[:, None] * np.column_stack(
            [portable.cos(heading), portable.sin(heading)]),
        pos[:, 2] + rise * (targets[:, 2] - pos[:, 2])])
        cost = np.where(around, np.hypot(cost, targets[:, 2] - pos[:, 2]), straight_3d)
        return np.where(around[:, None], anchors, targets), cost

    def _coevolve(self, problem: StepProblem, deadline: Deadline, cost: np.ndarray,
                  cheap: OptimizeResult | None = None) -> OptimizeResult:
        """The coevolution on the anchors; cost: (N,) m, each UAV's cost-to-go, its right
        of way (the farther to go, the more precedence: `RIGHT_OF_WAY`). cheap: the cheap
        layer's plan, which under a time limit competes with the warm start (a sweep cut
        short by the deadline then refines it; a counted budget runs as before)."""
        seed = None if cheap is None or deadline.end == math.inf else (
            cheap.levels, cheap.headings, cheap.elevations)
        warm = self._warm
        if warm is not None and len(warm[0]) == problem.size and warm[2] is not None:
            levels, headings, state = warm
            return self._coevolution.minimize(problem, self.budget, self.rng, levels,
                                              headings, state.sigma, state.stall,
                                              state.escape, deadline=deadline,
                                              warm_elevations=self._warm_elevations,
                                              priority=cost, seed=seed)
        return self._coevolution.minimize(problem, self.budget, self.rng, deadline=deadline,
                                          priority=cost, seed=seed)

    def _seeded(self, problem: StepProblem, guide: Guide, heading: np.ndarray,
                pace: np.ndarray | None = None) -> Population:
        """The ES's initial population: the obvious candidates first, then uniform ones."""
        es = self._es
        population = es.initial_population(problem.size, self.rng)
        seeds_l, seeds_h = obvious_candidates(problem, guide, heading, self._drift, pace)
        if problem.dynamics is not None:
            plant_l, plant_h = plant_candidates(problem, guide, heading)
            seeds_l, seeds_h = np.vstack([plant_l, seeds_l]), np.vstack([plant_h, seeds_h])
        warm = self._warm
        if warm is not None and len(warm[0]) == problem.size:
            seeds_l = np.vstack([seeds_l, warm[0][None, :]])
            seeds_h = np.vstack([seeds_h, warm[1][None, :]])
        k = min(len(seeds_l), len(population))
        population.levels[:k] = seeds_l[:k]
        population.headings[:k] = seeds_h[:k]
        return population

    def _commanded(self, result: OptimizeResult | None, levels: np.ndarray,
                   headings: np.ndarray, elevations: np.ndarray | None = None) -> None:
        self._last_result = result
        state = result.state if result is not None and isinstance(
            result.state, CoevolutionState) else None
        self._warm = (levels, headings, state)
        self._warm_elevations = elevations
        # the heading a UAV last flew (a hovering UAV's heading is arbitrary): what the
        # horizon's turning cost is measured from
        last = self._heading
        moving = levels > 0
        if self._shift is not None:
            # in a drift, the ground track's heading (what the UAV flies, and what the
            # horizon's turning cost is measured against)
            ground = self._lengths[np.arange(len(levels)), levels][:, None] * np.column_stack(
                [portable.cos(headings), portable.sin(headings)]) + self._shift[None, :]
            moving = np.hypot(*ground.T) > 1e-9
            headings = portable.arctan2(ground[:, 1], ground[:, 0])
        self._heading = headings.copy() if last is None or len(last) != len(headings) \
            else np.where(moving, headings, last)


def _rounds_within(deadline: Deadline) -> Callable[[], bool]:
    """A `stop` for rounds of work: asked after each round, True when another round as long
    as the last would end past `deadline` (the first round is timed from this call)."""
    marks = [deadline.clock()]

    def stop() -> bool:
        now = deadline.clock()
        last, marks[0] = now - marks[0], now
        return deadline.end - now < last

    return stop


def _anytime(result: OptimizeResult, cheap: OptimizeResult) -> OptimizeResult:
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


def _guidance_costs(field: GuidanceField | None, positions: np.ndarray, targets: np.ndarray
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


def yield_right(positions: np.ndarray, targets: np.ndarray, d_uav: float) -> np.ndarray:
    """(N,) bool: the UAVs that yield to their right this step (the roundabout rule).

    UAV i yields when another UAV j is within YIELD_RANGE d_uav and they close head-on:
    each lies within the YIELD_CONE of the other's straight line to its target, nearer
    than that target (a UAV that has arrived is in no one's way). Both of a head-on pair
    yield, so they pass left side to left side, and a ring of UAVs crossing at its centre
    turns into a roundabout instead of a jam. The straight lines, not the guidance
    headings, tell head-on: next to an obstacle the guidance heading points along its rim
    (or out of its inflated disc), and UAVs that fly the same way through a forest would
    seem to close on each other. positions, targets: (N, 2) m."""
    n = len(positions)
    if n < 2:
        return np.zeros(n, dtype=bool)
    pairs = cKDTree(positions).query_pairs(YIELD_RANGE * d_uav, output_type="ndarray")
    if not len(pairs):
        return np.zeros(n, dtype=bool)
    i, j = pairs[:, 0], pairs[:, 1]
    rel = positions[j] - positions[i]  # (K, 2) m, from i to j
    gap = np.maximum(np.hypot(*rel.T), 1e-12)
    way = targets - positions  # (N, 2) m
    far = np.maximum(np.hypot(*way.T), 1e-12)  # (N,) m
    ahead_i = np.einsum("kd,kd->k", way[i], rel) / (far[i] * gap)  # cos of j off i's way
    ahead_j = -np.einsum("kd,kd->k", way[j], rel) / (far[j] * gap)
    head_on = ((ahead_i > YIELD_CONE) & (ahead_j > YIELD_CONE) & (gap < far[i])
               & (gap < far[j]))
    out = np.zeros(n, dtype=bool)
    out[i[head_on]] = out[j[head_on]] = True
    return out


def obvious_candidates(problem: StepProblem, guide: Guide, heading: np.ndarray,
                       drift: np.ndarray | None = None, pace: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Whole-swarm candidates no search should have to find: (K, N) levels and headings.

    Hover; every UAV along its guidance heading at each speed level; every UAV at its own
    best level along it (the level whose step lands closest to the target when the target
    is in sight and within a step, else the top level): a UAV that has arrived stays.
    heading: (N,) rad, the guidance heading of each UAV. drift: (2,) float, m/s, the
    disturbance observer's estimate (None: calm): each heading is then the one whose
    ground track, drift added, runs along the guidance heading fastest (`crab_headings`),
    and a UAV near its target aims at the target less the drift, so it keeps station
    instead of being blown off it between two steps. pace: (N,) int, the highest level
    each UAV needs (`paced_levels`), None: the top level.
    """
    n = problem.size
    table = _level_table(problem) * problem.tau  # (N, L) m, each UAV's step per level
    top = table.shape[1] - 1
    shift = np.zeros(2) if drift is None else problem.tau * np.asarray(drift, dtype=float)
    aim = guide.anchors - problem.positions - shift  # (N, 2) m, the commanded step to land
    gap = np.hypot(*aim.T)
    landing = np.argmin(np.abs(gap[:, None] - table), axis=1)
    near = guide.final & (gap < table[:, top])
    own = np.where(near, landing, top).astype(np.int64)
    if pace is not None:
        own = np.minimum(own, pace)
    rows = np.arange(n)
    levels = [np.zeros(n, dtype=np.int64), own]
    for level in range(1, top + 1):
        levels.append(np.minimum(np.full(n, level, dtype=np.int64), own))
    levels = np.array(levels)
    if drift is None:
        return levels, np.repeat(heading[None, :], len(levels), axis=0)
    landing_heading = portable.arctan2(aim[:, 1], aim[:, 0])
    headings = np.array([np.where(near & (row == own), landing_heading,
                                  crab_headings(heading, table[rows, row], shift))
                         for row in levels])
    return levels, wrap_heading(headings)


def paced_levels(problem: StepProblem, guide: Guide, cost: np.ndarray, heading: np.ndarray,
                 shift: np.ndarray) -> np.ndarray:
    """(N,) int: in a drift, the lowest level with which each UAV still arrives PACE_MARGIN
    steps before the swarm's last (the top level for the last ones and for a UAV within a
    step of its target).

    Why: in a drift a UAV that has arrived keeps station with a new heading every step
    (the drift takes it off, it flies back), while one on its way flies a straight crab;
    arriving with the swarm instead of early is as fast and far smoother. Each UAV's time
    to go is its cost-to-go over its fastest ground progress along its guidance heading
    (s_top crabbing against the drift). cost: (N,) m; heading: (N,) rad; shift: (2,) m,
    the drift's displacement over a step.
    """
    lengths = _level_table(problem) * problem.tau  # (N, L) m, each UAV's own steps
    top = lengths.shape[1] - 1
    g = np.column_stack([portable.cos(heading), portable.sin(heading)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    progress = along[:, None] + np.sqrt(np.maximum(lengths ** 2 - cross2[:, None],
                                                   0.0))  # (N, L) m a step along the track
    progress[:, 0] = along  # hover: the drift alone
    fastest = np.maximum(progress[:, top], 1e-9)
    steps = cost / fastest  # (N,) time to go
    allowed = steps.max() - PACE_MARGIN
    if allowed <= 0.0:
        return np.full(problem.size, top, dtype=np.int64)
    need = cost / allowed  # m a step to arrive by then
    enough = progress >= need[:, None]
    enough[:, 0] = False  # hover never paces: it is blown off the track
    enough[:, top] = True
    pace = np.argmax(enough, axis=1).astype(np.int64)
    near = np.hypot(*(guide.anchors - problem.positions).T) <= lengths[:, top]
    return np.where(near | ~guide.final, top, pace)


def crab_headings(track: np.ndarray, step: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """(N,) rad: the heading whose step, with the drift added, runs along `track` fastest.

    track: (N,) rad, the wanted ground direction ĝ; step: (N,) m, the step's length s;
    shift: (2,) m, the drift's displacement w over the step. s h = λ ĝ − w with |h| = 1 gives
    λ = w·ĝ + sqrt(s² − |w|² + (w·ĝ)²); when the cross-drift exceeds s no heading holds the
    track and the one straight against the cross-drift is taken. A zero step keeps `track`.
    """
    g = np.column_stack([portable.cos(track), portable.sin(track)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    room = step * step - cross2
    lam = along + np.sqrt(np.maximum(room, 0.0))
    command = lam[:, None] * g - shift[None, :]
    out = portable.arctan2(command[:, 1], command[:, 0])
    return np.where(step > 0.0, out, track)


def _level_table(problem: StepProblem) -> np.ndarray:
    """(N, L) float, m/s: each UAV's speed at each level (a mixed swarm's own rows)."""
    every = np.broadcast_to(np.arange(len(problem.speed_levels))[:, None],
                            (len(problem.speed_levels), problem.size))
    return problem.speeds(every).T


def _mixed(problem: StepProblem) -> bool:
    """The step's UAVs differ in speed levels or radius (a mixed swarm)."""
    return problem.speed_table is not None or problem.uav_radii is not None


def plant_candidates(problem: StepProblem, guide: Guide, heading: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Whole-swarm candidates under acceleration limits: (2, N) levels and headings.

    Every UAV along its guidance heading at the level nearest the speed from which it can
    still stop on its target (`arrival_speed`; the top level when its anchor is not its
    target): the plant-aware rollout's own first step. And every UAV holding its current
    velocity (the level nearest its speed, its heading; hover when at rest).
    heading: (N,) rad, the guidance heading of each UAV.
    """
    dyn = problem.dynamics
    assert dyn is not None
    speeds = _level_table(problem)  # (N, L) m/s, each UAV's own levels
    gap = np.hypot(*(guide.anchors - problem.positions).T)
    want = np.where(guide.final, arrival_speed(gap, dyn, problem.tau), speeds[:, -1])
    arrive = np.argmin(np.abs(want[:, None] - speeds), axis=1)
    velocity = np.zeros((problem.size, 2)) if problem.velocities is None else problem.velocities
    current = np.hypot(*velocity.T)
    keep = np.argmin(np.abs(current[:, None] - speeds), axis=1)
    own = np.where(current > 0.0, portable.arctan2(velocity[:, 1], velocity[:, 0]), heading)
    return (np.array([arrive, keep], dtype=np.int64),
            np.array([heading, wrap_heading(own)]))


def _target_index(held: np.ndarray, targets: np.ndarray) -> np.ndarray | None:
    """(N,) int: for each UAV's target (N, 2) m, the index of the same point among a
    field's targets `held` (N, 2) m (any order); None when they are not the same points."""
    if len(held) != len(targets):
        return None
    mine, theirs = np.lexsort(targets.T[::-1]), np.lexsort(held.T[::-1])
    if not np.array_equal(held[theirs], targets[mine]):
        return None
    index = np.empty(len(targets), dtype=np.int64)
    index[mine] = theirs
    return index


def _built_for(field: GuidanceField | None, targets: np.ndarray, centers: np.ndarray,
               radii: np.ndarray) -> bool:
    """Whether `field` is the one for these targets (N, 2) m and discs (M, 2), (M,) m."""
    return (field is not None and len(field.targets) == len(targets)
            and np.array_equal(field.targets, targets) and not field.changed(centers, radii))


def _sharing(centers: np.ndarray, radii: np.ndarray, bounds: np.ndarray, inflation: float,
             *fields: GuidanceField | None) -> GuidanceField | None:
    """The first of `fields` whose shared graph a field on these obstacles takes over
    (`GuidanceField.build(like=)`): the assignment field and the planning field share one
    whenever no UAV has settled."""
    return next((f for f in fields if f is not None
                 and f.shares_graph(centers, radii, bounds, inflation)), None)


_WARM = False
_UNITS: dict = {}  # clock -> {"build": s per disc², "solve": s per target and disc²}


def _warm_up_guidance() -> None:
    """Build and query a tiny field once per process, so the first real step pays no
    compilation or cache loading of the guidance kernels (nor of the filling's scipy
    calls); then time a field of CALIBRATION_DISCS discs on both budget clocks: the cost
    model's first units (`_UNITS`)."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    f = GuidanceField.build([[9.0, 5.0]], [[5.0, 5.0]], [1.0], [[0.0, 10.0], [0.0, 10.0]],
                            inflation=0.5, eager=False)
    f.cost_and_direction(np.array([[1.0, 5.0]]))
    f = GuidanceField.build([[9.0, 5.0]], [[5.0, 5.0]], [1.0], [[0.0, 10.0], [0.0, 10.0]],
                            inflation=0.5, eager=False, like=f)
    f.solve(f.unsolved())
    f.solve_all()
    filling_clusters(StepProblem.build(
        np.array([[1.0, 1.0], [3.0, 1.0]]), np.array([[1.0, 3.0], [1.5, 3.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 10.0], [0.0, 10.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2))))
    # PAIRS_UAVS UAVs in a grid below a wall of discs with a gap, like narrow-gap's, their
    # targets above it: the field, its targets' shortest paths, the re-solve, a swap pass
    side = round(math.sqrt(PAIRS_UAVS))
    grid = 3.0 * np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)
    positions, targets = grid + np.array([27.0, 7.0]), grid + np.array([27.0, 47.0])
    m = CALIBRATION_DISCS
    centers = np.column_stack([np.linspace(1.0, 59.0, m), np.full(m, 30.0)])
    centers = centers[np.abs(centers[:, 0] - 30.0) > 3.0]

    def straight(i: np.ndarray, k: np.ndarray) -> np.ndarray:
        return np.linalg.norm(positions[i] - targets[k], axis=1)

    clocks = (time.perf_counter, time.process_time)
    times = []
    for _ in range(3):  # the least of three: caches warm as in a run, no preemption
        marks = [[c() for c in clocks]]
        f = GuidanceField.build(targets, centers, np.full(len(centers), 2.0),
                                [[0.0, 60.0], [0.0, 60.0]], inflation=0.25, eager=False)
        marks.append([c() for c in clocks])
        f.solve_all()
        marks.append([c() for c in clocks])
        base = assign(ASSIGNMENT, positions, targets,
                      cost=_guidance_costs(f, positions, targets))
        marks.append([c() for c in clocks])
        improve_by_swaps(positions, targets, base, hysteresis=0.8, bound=straight,
                         cost=functools.partial(_cost_of, f, positions))
        marks.append([c() for c in clocks])
        times.append(np.diff(np.array(marks), axis=0))  # (pieces, clocks) s
    least = np.min(times, axis=0)
    m2 = len(centers) ** 2
    for j, c in enumerate(clocks):
        build, solve, resolve, swaps = least[:, j]
        _UNITS[c] = {"build": float(build / m2), "solve": float(solve / (len(targets) * m2)),
                     "resolve": float(resolve), "swaps": float(swaps)}


def _cost_of(field: GuidanceField, positions: np.ndarray, i: np.ndarray, k: np.ndarray
             ) -> np.ndarray:
    """(M,) m: the field's cost-to-go of UAVs i to targets k (a swap pass's cost)."""
    return field.cost_to_go_one(positions[i], k)
