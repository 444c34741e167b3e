"""EOSPP: replan every step with the mixed-integer ES (paper §III-B).

The command contract (ours, on top of the paper): `plan` always returns finite controls,
levels in range and headings in [0, 2π). When the ES ends a step without a feasible
candidate, the fixed safe set of `eospp.planners.fallback` (hover, straight towards the target,
straight away from the nearest threat) is tried and repaired, and the best by Deb's rules
is returned; the step is marked infeasible only if that is infeasible too. The fallback
predicts with the drift the disturbance observer measured over the last step
(`eospp.planners.disturbance`; `[planner] disturbance_observer`), since inside a margin it is the
unobserved wind that pushes a UAV on. A step the ES solved feasibly is returned exactly as
the ES found it, so with `fallback = false` or on every feasible step the planner is the
paper's. A wall-clock budget covers the whole call: building the step's problem, the ES
and the fallback.

In 3D (an observation with three rows of bounds) the step problem has elevations, spheres,
cylinders and `max_vertical_speed`; the ES has its third gene and the fallback its 3D
directions; the Plan carries the elevations as flown (`StepProblem.flown_elevations`, the
clip that keeps |s sin φ| <= v_z,max), so what was checked is what is commanded.
Acceleration limits hold in 2D and 3D (`eospp.problem.dynamics`: in 3D an ellipsoid of
horizontal and vertical limits).
"""

from __future__ import annotations

import dataclasses
import gc
import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from eospp.geometry.heading import level_elevations, wrap_heading
from eospp.observation import SEPARATION_MARGIN, Observation, Plan
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.es import MixedIntegerES
from eospp.optimizers.result import OptimizeResult
from eospp.planners import fallback as safe
from eospp.planners.base import step_arguments_3d
from eospp.planners.disturbance import DisturbanceObserver
from eospp.planners.settings import PlannerSettings
from eospp.problem.dynamics import achieved_velocity, stopping_distance
from eospp.problem.step import MAX_PAIRS_PER_UAV, StepProblem, TooManyPairs, packing_pairs

FALLBACK_BUILDS = 3.0  # the fallback's fixed set costs about this many problem builds
GENERATION_SLACK = 0.5  # of the last step's mean ES generation, kept off the ES's deadline:
# the ES starts a generation when the last one's time is left, and on a loaded machine the
# next can take longer (caches cold after a preemption; measured up to +30 % at N = 9)
DEADLINE_UAVS = 2_000  # the largest swarm whose steps were measured to end within B + 10 ms
# of a 20 ms budget (benchmarks/plan_deadline.py, docs/robustness.md)


def deadline_warning(n: int, budget: Budget) -> str | None:
    """One line saying that a time budget is not guaranteed for a swarm of `n` UAVs (None
    when it is, or when the budget is counted)."""
    if budget.seconds is None or n <= DEADLINE_UAVS:
        return None
    return (f"{n} UAVs: steps are only measured to end within the budget plus 10 ms up to "
            f"{DEADLINE_UAVS:,} UAVs; larger swarms may overrun it")


class Stages(Protocol):
    """What `EOSPPPlanner` calls each step, in this order: `reassign` → `frame` (in
    `problem`) → `begin` → `optimize` (or `no_time_left`) → `commanded` → `end`; and
    `prepare` once, before the first step. A preset is the stages it runs
    (`eospp.planners.presets`); `PaperStages` documents each call. `way_out_steps`: how far
    the step problem looks for a way out of moving obstacles' paths after the step
    (`StepProblem.build`; 0: not at all). `judges_drift`: a step `frame` leaves in the
    world's frame has its hard constraints predict the observer's drift
    (`StepProblem.constraint_drift`)."""

    way_out_steps: int
    judges_drift: bool

    def prepare(self, observation: Observation, problem: Callable[[], StepProblem]) -> None:
        ...

    def reassign(self, observation: Observation, deadline: Deadline) -> np.ndarray | None:
        ...

    def frame(self, observation: Observation, drift: np.ndarray | None) -> np.ndarray | None:
        ...

    def begin(self, deadline: Deadline) -> None:
        ...

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        ...

    def no_time_left(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        ...

    def commanded(self, result: OptimizeResult | None, levels: np.ndarray,
                  headings: np.ndarray, elevations: np.ndarray | None = None) -> None:
        ...

    def end(self, deadline: Deadline, fallback_seconds: float) -> None:
        ...


class PaperStages:
    """The paper's stages (`Stages`): no assignment of its own, the step problem in the
    world's frame, the mixed-integer ES on it (docs/model.md, The ES)."""

    way_out_steps = 0  # the paper's constraints: the step's alone
    judges_drift = False  # and eq. (1)'s prediction in them

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        self.settings = settings
        self.budget = budget
        self.rng = rng
        self._es: MixedIntegerES | None = None

    def prepare(self, observation: Observation, problem: Callable[[], StepProblem]) -> None:
        """Before the first step, untimed: nothing to build ahead (problem: the first
        step's problem, built on demand)."""

    def reassign(self, observation: Observation, deadline: Deadline) -> np.ndarray | None:
        """A better assignment of the observed targets ((N,) int: UAV i takes
        observation.targets[result[i]]), or None: the world's stands."""
        return None

    def frame(self, observation: Observation, drift: np.ndarray | None) -> np.ndarray | None:
        """The drift (2,) or (3,) m/s to pose the step's own problem in (None: the world's
        frame), given the disturbance observer's estimate `drift`."""
        return None

    def begin(self, deadline: Deadline) -> None:
        """The assignment is done: the step's problem is built next."""

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """The optimiser's best controls for the step, within the budget and `deadline`."""
        return self._joint_es(problem).minimize(problem, self.budget, self.rng,
                                                deadline=deadline)

    def _joint_es(self, problem: StepProblem) -> MixedIntegerES:
        """The paper's joint ES for the problem's speed levels, kept from step to step."""
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        return self._es

    def no_time_left(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """The optimiser's answer when building the step left it no time: none (an
        infeasible hover, so that the fallback's fixed set decides)."""
        n = problem.size
        return OptimizeResult(np.zeros(n, dtype=np.int64), np.zeros(n), math.inf, math.inf,
                              0, 0, 0.0, "seconds (no time left for the ES)")

    def commanded(self, result: OptimizeResult | None, levels: np.ndarray,
                  headings: np.ndarray, elevations: np.ndarray | None = None) -> None:
        """Called with the controls a step hands on (result None: no optimiser ran;
        elevations: (N,) rad as flown, 3D only); the paper's stages keep nothing."""

    def end(self, deadline: Deadline, fallback_seconds: float) -> None:
        """The step's plan is made (`fallback_seconds`: s, what the fallback's fixed part
        took last)."""


class EOSPPPlanner:
    """Solve the one-step problem of §III-A within the budget at every step.

    One planner for every preset: a step is the observation through `stages`
    (`PaperStages` by default; `eospp.planners.presets` assembles the others), the step
    problem built here, and the fallback; the class attributes say what it flies."""

    name = "eospp"
    mixed_swarms = True  # plans with each UAV's speed levels and each pair's separation
    dimensions = (2, 3)

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator,
                 stages: Stages | None = None):
        self.settings = settings
        self.budget = budget
        self.rng = rng
        self._observer = DisturbanceObserver()
        self._fallback_seconds = 0.0  # s, the last fallback's fixed part on a time budget
        self._generation_seconds = 0.0  # s, the last step's mean ES generation (time budget)
        warm_up()
        self.stages: Stages = PaperStages(settings, budget, rng) if stages is None \
            else stages
        self._prepared = False  # `prepare` has run its stages' part

    def problem(self, observation: Observation, drift: np.ndarray | None = None,
                max_pairs: int | None = None, aim_drift: np.ndarray | None = None
                ) -> StepProblem:
        """The step's constrained problem, built from what the planner observes.

        drift: (2,) float, m/s, a uniform drift added to every UAV's predicted motion,
        p̂ = p + τ (v + drift). Posed in the frame that drifts with the UAVs: targets and
        bounds shift by −τ drift, obstacles move at their velocity − drift (UAV pairs are
        unchanged), which is exactly that prediction. None: the step's own problem, in the
        frame its stages pose it in (`frame`; the paper's: eq. (1)). max_pairs: see
        `StepProblem.build` (raises `TooManyPairs`). aim_drift: with `[dynamics]`, the drift
        the objective allows for (`StepProblem.drift`; none in a drifting frame, which
        allows for it already).
        """
        judged = None  # the drift the constraints of a step in the world's frame predict
        if drift is None:
            observed = self.drift(observation)
            drift = self.stages.frame(observation, observed)
            if drift is None and self.stages.judges_drift:
                judged = observed
        s = self.settings
        lim = observation.limits
        targets, bounds = observation.targets, observation.bounds
        velocities = observation.obstacle_velocities
        cylinder_velocity = moving = None
        if drift is not None:  # (other UAVs' discs drift as the UAVs do)
            shift = lim.tau * np.asarray(drift, dtype=float)
            targets, bounds = targets - shift, bounds - shift[:, None]
            moving = np.any(velocities != 0.0, axis=1)
            solid = slice(None) if observation.obstacle_uavs is None \
                else ~np.asarray(observation.obstacle_uavs, dtype=bool)
            velocities = np.array(velocities, dtype=float)
            velocities[solid] -= drift
            cylinder_velocity = -np.asarray(drift, dtype=float)
        vertical = step_arguments_3d(observation, moving=True,
                                     cylinder_velocity=cylinder_velocity)
        return StepProblem.build(
            observation.positions,
            targets,
            speed_levels=np.asarray(lim.speed_levels),
            tau=lim.tau,
            d_uav=lim.d_uav,
            bounds=bounds,
            obstacle_centers=observation.obstacle_centers,
            obstacle_radii=observation.obstacle_radii,
            obstacle_velocities=velocities,
            obstacle_clearance=observation.obstacle_clearance,
            collision_check=s.collision_check,
            penalty_weight=s.penalty_weight,
            delta=s.delta,
            max_pairs=max_pairs,
            velocities=observation.velocities,
            dynamics=lim.dynamics,
            drift=aim_drift if drift is None else None,
            constraint_drift=judged,
            obstacle_uavs=observation.obstacle_uavs,
            obstacle_moving=moving,
            **_classes(observation),
            **vertical,
            way_out_steps=self.stages.way_out_steps,
        )

    def prepare(self, observation: Observation) -> None:
        """Load what planning in the observation's dimension needs (a 3D run's kernels),
        so the first timed step pays nothing for it; the world calls it before its first
        step, and `plan` itself the first time a caller did not; and lets the stages
        build ahead what the first step would otherwise build inside its deadline."""
        warm_up(observation.dimension)
        if not self._prepared:
            self._prepared = True
            # a crowd whose pair list would outgrow the packing bound raises TooManyPairs
            # here as in a step (its first step hovers, "crowded"), and builds nothing ahead
            self.stages.prepare(observation, lambda: self.problem(
                observation, max_pairs=_max_pairs(observation, self.settings.delta)))

    def plan(self, observation: Observation) -> Plan:
        self.prepare(observation)
        # No garbage-collection pause inside a deadline: collect after the step instead.
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._plan(observation)
        finally:
            if collecting:
                gc.enable()

    def _plan(self, observation: Observation, deadline: Deadline | None = None) -> Plan:
        """One step through the stages: reassign → frame (in `problem`) → optimize →
        the fallback (`_step`) → commanded. The deadline counts from entry: the
        assignment, building the problem, the optimiser and the fallback share it, on the
        budget's own clock (the swaps took about 29 ms a step at 1,000 UAVs)."""
        deadline = self.budget.deadline() if deadline is None else deadline
        # a mixed swarm keeps the world's assignment by time (the swaps compare distances)
        order = (self.stages.reassign(observation, deadline)
                 if observation.reassign and not observation.mixed else None)
        self.stages.begin(deadline)
        if order is None:
            plan = self._step(observation, deadline)
        else:
            swapped = dataclasses.replace(observation, targets=observation.targets[order])
            plan = dataclasses.replace(self._step(swapped, deadline), assignment=order)
        self.stages.end(deadline, self._fallback_seconds)
        return plan

    def _step(self, observation: Observation, deadline: Deadline) -> Plan:
        """The step's problem, the optimiser on it and the fallback, within `deadline`."""
        drift = self.drift(observation)
        started = deadline.clock()
        max_pairs = _max_pairs(observation, self.settings.delta)
        try:
            # With acceleration limits the objective allows for the drift: the planner's
            # memory of its own velocity would otherwise hold a UAV off its target in a
            # steady wind.
            problem = self.problem(observation, max_pairs=max_pairs, aim_drift=drift)
        except TooManyPairs as crowd:
            return self._hover(observation, f"crowded: {crowd}; hover")
        # The fallback's fixed set costs about FALLBACK_BUILDS times building the problem
        # (two more checks built, a few whole-swarm candidates evaluated), or what its fixed
        # part took last step: keep that much of a time budget free for it, so that it too
        # ends by the deadline.
        # The ES's deadline also keeps GENERATION_SLACK of a generation off the end.
        reserve = max(FALLBACK_BUILDS * (deadline.clock() - started), self._fallback_seconds) \
            if self.settings.fallback else 0.0
        es_deadline = Deadline(deadline.clock, deadline.end - reserve
                               - GENERATION_SLACK * self._generation_seconds)
        if self.settings.fallback and es_deadline.passed():
            # Building the step left nothing for the ES once the fallback's share is kept
            # (a very large swarm): go straight to the fixed safe set, hover among it.
            result = self.stages.no_time_left(problem, es_deadline)
        else:
            result = self.stages.optimize(problem, es_deadline)
        if deadline.end < math.inf and result.nit:
            self._generation_seconds = result.wall_time / (result.nit + 1)
        levels, headings = result.levels, result.headings
        elevations = level_elevations(result.elevations, problem.size, problem.dimension)
        feasible, message, evaluations = result.feasible, result.message or "", result.nfev
        speeds = result.speeds  # continuous speeds the stages set (None: the levels')
        if not feasible and self.settings.fallback:
            speeds = None
            fallback_started = deadline.clock()
            judged = problem if drift is None else self.problem(observation, drift, max_pairs)
            fb = safe.choose(judged, levels, headings, deadline, elevations, drift)
            fixed_only = fb.evaluations == fb.fixed  # the ES answer and the fixed set
            if deadline.end < math.inf and fixed_only:  # repair rounds use what is left
                self._fallback_seconds = deadline.clock() - fallback_started
            levels, headings, feasible = fb.levels, fb.headings, fb.feasible
            elevations = fb.elevations
            evaluations += fb.evaluations
            message = f"{message}; fallback: {fb.source}"
        levels, headings = _valid_controls(levels, headings, len(problem.speed_levels))
        if elevations is not None:  # as flown and checked: clipped by max_vertical_speed
            elevations = problem.flown_elevations(levels, np.where(
                np.isfinite(elevations), elevations, 0.0))
        self.stages.commanded(result, levels, headings, elevations)
        plan = Plan(
            levels=levels,
            headings=headings,
            speeds=problem.speeds(levels) if speeds is None else speeds,
            feasible=bool(feasible),
            generations=result.nit,
            evaluations=evaluations,
            message=message,
            elevations=elevations,
        )
        # The drift is what moved the UAVs beyond what the plant flew for the command.
        flown = plan.velocities if problem.dynamics is None else \
            problem.achieved_velocities(levels, headings, elevations)
        self._observer.record(observation, flown)
        return plan

    def _hover(self, observation: Observation, message: str) -> Plan:
        """Every UAV hovers: the answer when the step is too crowded to build in budget.

        Feasible only if hover keeps every hard constraint of the step, judged on the pairs
        and obstacles within reach of a UAV that does not move (d_uav, clearance); UAVs
        that many pairs closer than d_uav already violate separation."""
        lim = observation.limits
        n = len(observation.positions)
        levels, headings = np.zeros(n, dtype=np.int64), np.zeros(n)
        try:
            still = StepProblem.build(
                observation.positions, observation.targets, speed_levels=np.zeros(1),
                tau=lim.tau, d_uav=lim.d_uav, bounds=observation.bounds,
                obstacle_centers=observation.obstacle_centers,
                obstacle_radii=observation.obstacle_radii,
                obstacle_velocities=observation.obstacle_velocities,
                obstacle_clearance=observation.obstacle_clearance,
                collision_check=self.settings.collision_check, delta=0.0,
                max_pairs=_max_pairs(observation, 0.0), velocities=observation.velocities,
                dynamics=lim.dynamics, uav_radii=observation.uav_radii,
                separation_margin=SEPARATION_MARGIN, **step_arguments_3d(observation))
            feasible = bool(still.evaluate(levels[None, :], headings[None, :]).feasible[0])
        except TooManyPairs:
            still, feasible = None, False
        self.stages.commanded(None, levels, headings)
        plan = Plan(levels=levels, headings=headings, speeds=np.zeros(n), feasible=feasible,
                    generations=0, evaluations=1, message=message,
                    elevations=level_elevations(None, n, observation.dimension))
        # with acceleration limits hover is a brake: the plant flies what the map gives
        flown = plan.velocities if still is None or still.dynamics is None else \
            still.achieved_velocities(levels, headings)
        self._observer.record(observation, flown)
        return plan

    def drift(self, observation: Observation) -> np.ndarray | None:
        """The drift (D,) m/s its disturbance observer estimates at this observation
        (None: none measured, or the observer is off)."""
        return self._observer.estimate(observation) \
            if self.settings.disturbance_observer else None

    def flown(self, observation: Observation, plan: Plan) -> None:
        """What flew instead of the plan this step returned (a wrapper changed it:
        `planners.hold`), for the drift the disturbance observer estimates next step."""
        velocities = plan.velocities_in(observation.dimension)
        if observation.limits.dynamics is not None:
            assert observation.velocities is not None  # zeros when not given
            velocities = achieved_velocity(observation.velocities, velocities,
                                           observation.limits.dynamics,
                                           observation.limits.tau)
        self._observer.record(observation, velocities)


def _classes(observation: Observation) -> dict:
    """`StepProblem.build`'s mixed-swarm arguments: each UAV's speed levels and radius
    (none for a single class, whose problem is then the paper's, bit for bit)."""
    if not observation.mixed:
        return {}
    table = None if observation.uav_speed_levels is None else observation.speed_table()
    return {"speed_table": table, "uav_radii": observation.uav_radii,
            "separation_margin": SEPARATION_MARGIN}


def _max_pairs(observation: Observation, delta: float) -> int:
    """The pair list a step may build: MAX_PAIRS_PER_UAV per UAV; with acceleration limits
    the pair radius grows by the braking distance, so at least the most pairs a swarm that
    keeps d_uav can have within it (`packing_pairs`): only a swarm already in violation is
    "crowded"."""
    n = len(observation.positions)
    lim = observation.limits
    if lim.dynamics is None:
        return MAX_PAIRS_PER_UAV * n
    reach = lim.s_max * lim.tau + float(stopping_distance(lim.s_max, lim.dynamics, lim.tau))
    return max(MAX_PAIRS_PER_UAV * n, packing_pairs(n, lim.d_uav + delta + 2.0 * reach,
                                                    lim.d_uav))


def _valid_controls(levels: np.ndarray, headings: np.ndarray, n_levels: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Levels as ints in {0, …, L−1}, headings finite in [0, 2π) (hover if not finite)."""
    levels = np.asarray(levels, dtype=np.int64)
    headings = np.asarray(headings, dtype=float)
    bad = ~np.isfinite(headings) | (levels < 0) | (levels >= n_levels)
    if bad.any():  # cannot happen for a valid observation; never hand on a bad command
        levels = np.where(bad, 0, levels)
        headings = np.where(bad, 0.0, headings)
    return levels, wrap_heading(headings)


_WARM: set[int] = set()  # the dimensions warmed up in this process


def warm_up(dimension: int = 2) -> None:
    """Run one tiny step of that dimension once per process, so the first real step pays no
    first-call costs (compiled kernels, lazy imports, numpy and scipy code paths touched for
    the first time). A 2D run never warms (on a fresh install: compiles) the 3D kernels."""
    if dimension in _WARM:
        return
    _WARM.add(dimension)
    es = MixedIntegerES(n_levels=2)
    if dimension == 2:
        problem = StepProblem.build(
            np.array([[1.0, 1.0], [3.0, 1.0]]), np.array([[1.0, 3.0], [3.0, 3.0]]),
            speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
            bounds=np.array([[0.0, 4.0], [0.0, 4.0]]), obstacle_centers=[[2.0, 2.5]],
            obstacle_radii=[0.1], obstacle_velocities=[[0.1, 0.0]])
        es.minimize(problem, Budget(generations=1), np.random.default_rng(0))
        safe.choose(problem, np.zeros(2, dtype=np.int64), np.zeros(2))
        return
    problem = StepProblem.build(  # with a sphere and a building
        np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]]), np.array([[1.0, 3.0, 2.0], [3.0, 3.0, 2.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 4.0], [0.0, 4.0], [0.0, 4.0]]), obstacle_centers=[[2.0, 2.5, 1.0]],
        obstacle_radii=[0.1], obstacle_velocities=[[0.1, 0.0, 0.0]], cylinder_centers=[[2.0, 0.2]],
        cylinder_radii=[0.1], cylinder_z=[[0.0, 3.0]], max_vertical_speed=0.5)
    es.minimize(problem, Budget(generations=1), np.random.default_rng(0))
    safe.choose(problem, np.zeros(2, dtype=np.int64), np.zeros(2), elevations=np.zeros(2))
