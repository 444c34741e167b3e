"""The `guided` preset, the default `eospp` planner: never stuck, first to arrive.

Same observe → plan → execute loop, same one-step problem, hard constraints, fallback and
command contract as the paper planner (`eospp.planners.eospp`); what a candidate is ranked
by, where the search starts and which optimiser runs change. A step runs these stages, each
with its state passed in and returned (`eospp.planners.stages`):

    assign   (stages/assign.py)  who flies to which target: re-solve a new target set on
                                 guidance distances, swaps every step     -> AssignState
    straight (stages/straight.py) from 2,000 UAVs: who flies a provably separated
                                 synchronised straight line; the stages below plan only
                                 the rest, the straight-liners nearby their moving
                                 obstacles (`search_rest`)                -> StraightState
    fill     (filling.py)        tight target formations: in order, or expand, then
                                 contract (no swap puts a cluster in order out of it;
                                 one stuck in order lets its UAVs swap again)
    guide    (stages/guide.py)   the guidance field (cached, shared with the assignment's),
                                 cost-to-go, headings, anchors, the roundabout rule
                                                                          -> GuideState
    escape   (stages/escape.py)  a stalled UAV's sub-goal to one side     -> EscapeState
    escalate (stages/escalate.py) a stalled swarm's escalation in levels (2D and 3D),
                                 up to one UAV at a time (2D)             -> EscalateState
    seed     (stages/seed.py)    the obvious candidates, paced in a drift
    search   (stages/search.py)  the cheap layer, then the joint ES on the horizon (up to
                                 `Search.es_up_to` UAVs, any mixed swarm, seeded with
                                 the cheap layer's plan) or the coevolution on the
                                 anchors                                  -> SearchState
    polish   (stages/polish.py)  after the joint ES, unescalated: one UAV at a time, its
                                 obvious or cheap control where that lowers the horizon's
                                 objective
    safety   (eospp.py, fallback.py)  the fixed safe set when the search ends infeasible

and one set-up schedule (`eospp.planners.schedule`) owns the cost model of the pieces that
can wait and the floors the last step measured: the stages ask it whether a piece fits
the step's deadline and report what it took. With a counted budget every piece runs when
due.

**Multi-step prediction** (`eospp.problem.horizon`, `[planner] horizon`, default 5 steps):
each candidate is scored by its first control followed by a guided rollout, with moving
obstacles predicted along their observed velocity; predicted conflicts of later steps with
obstacles cost, the hard constraints stay those of the first step. In a drift (the
disturbance observer's estimate) the seeds crab against it, a UAV keeps station by aiming at
its target less the drift, and one with time to spare paces itself to arrive with the
swarm's last (`paced_levels`) instead of keeping station, turning, meanwhile.

**Under acceleration limits** (`[dynamics]`) the horizon predicts with the plant
(`HorizonProblem.plant_rollout`: from each UAV's current velocity, braking to stop on its
target) and ranks by the stopping points' cost-to-go; the hard constraints stay the step
problem's braking check, so the safety argument of docs/dynamics.md holds unchanged. Two
more seeds (`plant_candidates`); no discs at settled UAVs' targets (UAVs settle over several
steps there, and each time a disc came or went the costs-to-go nearby jumped by metres); a
UAV whose speed is changing is not stalled. Above `es_up_to` the coevolution runs as
without limits (its per-UAV terms predict eq. 1, its result is judged by the step
problem's braking check: show-sequence in 410 steps against 427 with the joint ES on the
plant-aware horizon, at a third of the time per step).

**In 3D** the horizon is 2D: a 3D step is one step deep, each UAV aiming at its target or,
where a building stands between, at an anchor along a horizontal path around the buildings'
footprints (`Guidance.anchors_3d`) or, where flying over the buildings on its straight way
is sooner, along that line at their crossing height (`stages/climb.py`), a stalled UAV at a
sub-goal to one side (the same timers), solved by the coevolution with its elevation gene at
every size (warm-started with the elevations flown): without a horizon the joint ES has
nothing over it in 3D, and measured it is slower (3d-city, 60 generations a step: about 400
steps with the joint ES, 282-290 with the coevolution; 3d-calm 53 with either, its bound).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from eospp.geometry.heading import angles_of
from eospp.observation import Observation
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.coevolution import CoevolutionOptimizer
from eospp.optimizers.es import MixedIntegerES
from eospp.optimizers.result import OptimizeResult
from eospp.planners.calibration import units
from eospp.planners.eospp import EOSPPPlanner, warm_up
from eospp.planners.filling import Filling, FillState, keeps_order, stuck
from eospp.planners.keys import stage
from eospp.planners.schedule import SetupSchedule
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.assign import Assign, AssignState, world_assignment
from eospp.planners.stages.brake3d import braking_joint_3d
from eospp.planners.stages.escalate import EscalateState, Escalation, Level
from eospp.planners.stages.escape import Escapes, EscapeState
from eospp.planners.stages.guide import Guidance, GuideState
from eospp.planners.stages.polish import polish, search_deadline
from eospp.planners.stages.roundabout import KeptTurn
from eospp.planners.stages.search import Search, SearchState, cheap_layer
from eospp.planners.stages.seed import level_table, obvious_candidates, paced_levels, seeded
from eospp.planners.stages.straight import Lines, Straight, StraightState
from eospp.problem.guidance import GuidanceField
from eospp.problem.horizon import Guide, HorizonProblem
from eospp.problem.step import StepProblem, TooManyPairs


@dataclass(frozen=True)
class StepFrame:
    """The frame a guided step is posed in: the disturbance observer's drift (2,) or (3,)
    m/s (None: calm), its displacement over the step (2,) m (2D only: the seeds crab and
    pace against it), and each UAV's step at each level (N, L) m."""

    drift: np.ndarray | None = None
    shift: np.ndarray | None = None
    lengths: np.ndarray | None = None


class GuidedStages:
    """The guided preset's stages, run by `EOSPPPlanner` each step (the interface of
    `eospp.planners.eospp.PaperStages`); see the module docstring."""

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator,
                 assigner: Assign | None = None, guidance: Guidance | None = None,
                 escapes: Escapes | None = None, search: Search | None = None,
                 escalation: Escalation | None = None, straight: Straight | None = None):
        self.settings = settings
        self.budget = budget
        self.rng = rng
        # a stage not handed in: its parameters as the [planner] table sets them
        self.assigner = assigner or stage(Assign, settings)
        self.guidance = guidance or stage(Guidance, settings)
        self.escapes = escapes or stage(Escapes, settings)
        self.search = search or stage(Search, settings)
        self.escalation = escalation or stage(Escalation, settings)
        self.straight = straight or stage(Straight, settings)
        self.schedule = SetupSchedule(budget, units(budget.clock()))
        self.filling = Filling()  # tight target formations: expand, then contract
        self._es: MixedIntegerES | None = None
        self._coevolution = CoevolutionOptimizer(self.search.coevolution)
        # each stage's state, handed in and taken back every step
        self.assign_state = AssignState()
        self.guide_state = GuideState()
        self.escape_state = EscapeState()
        self.search_state = SearchState()
        self.escalate_state = EscalateState()
        self.straight_state = StraightState()
        self.fill_state = FillState()
        self.lines: Lines | None = None  # this step's straight-liners (None: stood down)
        # other UAVs the roundabout rule counts, positions and targets (M, 2) m: a
        # decentralised UAV's neighbours (eospp.comms.decentralised); None: none
        self.peers: tuple[np.ndarray, np.ndarray] | None = None
        self.kept_turn: KeptTurn | None = None  # the roundabout turns kept on board
        # (eospp.planners.stages.roundabout); None: the rule's alone
        self._last_result: OptimizeResult | None = None  # the last step's optimiser result
        self.step_frame = StepFrame()  # this step's drift, set by `frame`
        self.way_out_steps = settings.way_out_steps  # a way out of moving obstacles' paths
        self.judges_drift = True  # a 2D step's constraints predict the drift (`frame`)

    def reassign(self, observation: Observation, deadline: Deadline | None = None
                 ) -> np.ndarray | None:
        """The assign stage (`Assign.step`): a better assignment of the observed targets,
        or None to keep them: (N,) int, observed UAV i takes observation.targets[result[i]].
        deadline: the step's (None: no time limit). At the sequential level of the
        escalation the targets stay as they are (its argument needs them fixed)."""
        if self.escalate_state.level == Level.SEQUENTIAL:
            return None
        flying = self.straight_state.flying  # no swap breaks a line
        before = self.assign_state
        order, self.assign_state = self.assigner.step(
            observation, self.assign_state, Deadline.never() if deadline is None else deadline,
            self.schedule, 0.5 * self.settings.delta, self.guide_state.field,
            flying if flying is not None and len(flying) == len(observation.targets) else None,
            stuck(self.fill_state, observation.positions, observation.limits.d_uav))
        if order is not None and not keeps_order(self.fill_state, observation.positions,
                                                 observation.targets[order],
                                                 observation.limits.d_uav):
            # no swap that puts a cluster filling in order out of order; refused, it locks
            # no UAV and a due re-solve stays due (taken once the order allows it)
            self.assign_state = dataclasses.replace(before, field=self.assign_state.field)
            return None
        return order

    def prepare(self, observation: Observation, problem: Callable[[], StepProblem]) -> None:
        """Before the first step, untimed: in 3D among buildings, the field round their
        footprints for the observed targets (`Guidance.anchors_3d`), so the first step
        does not build it inside its deadline (100 ms at 400 buildings); a later change of
        targets keeps its tangent graph. The straight stage's first lines, likewise. A
        crowd too dense to pose (`TooManyPairs`) prepares nothing: its step hovers."""
        try:
            if len(observation.positions) >= self.straight.from_size:
                built = problem()
                if self.straight.engages(built, None):
                    self.straight_state = self.straight.lines(built, self.budget.deadline(),
                                                              self.schedule)
            if observation.cylinder_centers is not None and len(observation.cylinder_centers):
                _, _, self.guide_state = self.guidance.anchors_3d(problem(), self.guide_state)
        except TooManyPairs:
            return

    def begin(self, deadline: Deadline) -> None:
        self.lines = None
        self.schedule.marks = {}
        self.schedule.mark("planned", deadline)

    def end(self, deadline: Deadline, fallback_seconds: float) -> None:
        self.schedule.measure_floors(deadline, self._last_result, fallback_seconds)

    def frame(self, observation: Observation, drift: np.ndarray | None) -> np.ndarray | None:
        """Remember the step's drift for the horizon and the seeds; in 3D pose the step in
        the drifting frame (in 2D its hard constraints predict the drift instead,
        `judges_drift`)."""
        lim = observation.limits
        flat = observation.dimension == 2
        # The crab headings and the pacing are 2D; in 3D (no horizon to predict the drift)
        # the step itself is posed in the drifting frame instead, so what the ES finds
        # feasible keeps the margins in the wind too. A 2D step stays in the world's frame
        # (the field, the seeds and the horizon read it), its constraints those of the
        # drifting frame (docs/decisions.md).
        self.step_frame = StepFrame(
            drift=drift, shift=None if drift is None or not flat else lim.tau * drift,
            lengths=observation.speed_table() * lim.tau)
        return drift if not flat else None

    def field(self, problem: StepProblem, deadline: Deadline | None = None
              ) -> GuidanceField | None:
        """The guide stage's field for the step (`Guidance.field`): settled UAVs are discs
        up to `es_up_to` UAVs without acceleration limits."""
        settled = problem.size <= self.search.es_up_to and problem.dynamics is None
        f, self.guide_state = self.guidance.field(
            problem, self.guide_state, Deadline.never() if deadline is None else deadline,
            self.schedule, settled, self.assign_state.field)
        return f

    def guide(self, problem: StepProblem, formation: np.ndarray | None = None,
              deadline: Deadline | None = None) -> tuple[Guide, np.ndarray, np.ndarray]:
        """The guide and escape stages: the step's local cost-to-go model, each UAV's
        cost-to-go (N,) m and guidance heading (N,) rad; escaping UAVs steer for their
        sub-goal instead. formation: (N,) bool, UAVs guided by the straight distance
        (`eospp.planners.filling`). deadline: the search's, for the field's rebuild."""
        deadline = Deadline.never() if deadline is None else deadline
        # a swarm all in formation needs no field (and its moving targets would rebuild it)
        field = None if formation is not None and formation.all() else self.field(problem,
                                                                                 deadline)
        self.schedule.mark("setup", deadline)
        guide, cost, heading = self.guidance.step(problem, field, formation, self.peers,
                                                  self.kept_turn)
        escape, self.escape_state = self.escapes.step(problem, cost, self.escape_state,
                                                      self.rng)
        guide, heading = self.escapes.turn(problem, guide, cost, heading, escape)
        return guide, cost, heading

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """The straight stage, then the other stages on the UAVs it leaves to the search
        (`search_rest`)."""
        self.lines, self.straight_state = self.straight.step(
            problem, self.straight_state, self.step_frame.drift, deadline, self.schedule)
        if self.lines is None:
            return self.search_rest(problem, deadline)
        searched = self.lines.searched(problem) if len(self.lines.rest) else None
        return self.lines.merged(problem, None if searched is None
                                 else self.search_rest(searched, deadline))

    def search_rest(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """Fill, guide, escape, seed and search on `problem` (the UAVs left to the
        search, with the straight-liners as moving obstacles)."""
        if problem.dimension == 3:  # see `_optimize_3d`
            return self._optimize_3d(problem, deadline)
        self.schedule.mark("optimize", deadline)
        formation = None
        if problem.dynamics is None:  # tight target formations: expand, then contract
            targets, formation = self._filling_step(problem, deadline)
            if targets is not problem.targets:
                problem = dataclasses.replace(problem, targets=targets)
        guide, cost, heading = self.guide(problem, formation, deadline)
        self.escalate_state = self.escalation.watch(problem, cost, self.escalate_state)
        self.assign_state, self.escape_state = self.escalation.entered(
            problem, cost, self.escalate_state, self.assign_state, self.escape_state,
            self.escapes.escape_steps, self.rng)
        drift, shift = self.step_frame.drift, self.step_frame.shift
        pace = None if shift is None or problem.dynamics is not None else paced_levels(
            problem, guide, cost, heading, shift)  # (the plant paces itself by braking)
        seeds_l, seeds_h = obvious_candidates(problem, guide, heading, drift, pace)
        cheap = cheap_layer(problem, seeds_l[1], seeds_h[1], cost, deadline)
        escalated, self.escalate_state = self.escalation.step(
            problem, cost, seeds_l[1], seeds_h[1], cheap, self.escalate_state, deadline)
        if deadline.passed() or escalated is not None:
            self.schedule.mark("es", deadline)
            return cheap if escalated is None else escalated
        mixed = problem.speed_table is not None or problem.uav_radii is not None
        if problem.size > self.search.es_up_to and not mixed:
            self.schedule.mark("es", deadline)
            return self.search.coevolve(
                self._coevolution, dataclasses.replace(problem, targets=guide.anchors),
                self.search_state, self.budget, self.rng, deadline, cost, cheap)
        horizon = HorizonProblem(problem, guide, steps=self.settings.horizon,
                                 drift=drift,
                                 previous=self.search_state.previous(problem.size), pace=pace)
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        initial = seeded(self._es, problem, guide, heading, self.rng, drift, pace,
                         self.search_state.warm(problem.size),
                         (cheap.levels, cheap.headings) if cheap.feasible else None)
        self.schedule.mark("es", deadline)
        if self.escalate_state.level != Level.NORMAL or problem.way_out is not None:
            # no polish for an escalated swarm (its obvious controls are the ones the stall
            # came from: a head-on deadlock took 626 steps polished, 13 escalations,
            # against 444 and 5), nor among moving obstacles: single-UAV changes run to
            # the edge of the feasible set, and the way out (`eospp.problem.way_out`)
            # leaves the other UAVs out (polished, crowd-14 from step 40 kept 0.471 m)
            return self.search.joint(self._es, horizon, initial, self.budget, self.rng,
                                     deadline, cheap)
        found = self.search.joint(self._es, horizon, initial, self.budget, self.rng,
                                  search_deadline(deadline), cheap)
        return polish(horizon, found, np.vstack([seeds_l[1], cheap.levels]),
                      np.vstack([seeds_h[1], cheap.headings]), deadline)

    def no_time_left(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        # the cheap layer still runs (its set-up pieces defer, the ES does not start)
        return self.optimize(problem, deadline)

    def _filling_step(self, problem: StepProblem, deadline: Deadline
                      ) -> tuple[np.ndarray, np.ndarray | None]:
        """`Filling.step` within the deadline less the ES's share (the schedule's
        `floor_es`): the clusters of a new target set are expanded as far as that leaves
        time, the rest on later steps (their UAVs fly to their real targets meanwhile). A 3D
        step in the drifting frame hands the filling the frame's shift."""
        drift = self.step_frame.drift
        shift = None if problem.dimension == 2 or drift is None else problem.tau * drift
        within = None if deadline.end == np.inf else self.schedule.within(
            deadline, self.schedule.floor_es)
        targets, formation, self.fill_state = self.filling.step(problem, self.fill_state,
                                                                within, shift)
        return targets, formation

    def _optimize_3d(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """A 3D step: the field and the horizon are 2D, so the step problem with each UAV
        aiming at its 3D anchor (`Guidance.anchors_3d`), or while escaping a stall at a
        sub-goal to one side of it (across, where its way is steep), solved by the
        coevolution (its 3D terms) at every size; a stalled swarm's escalation level plans
        instead where it is one that plans (`Escalation.step`). Under acceleration limits
        too, its result judged by the step problem's braking check (as in 2D above
        `es_up_to`; the cheap layer's plan if it fails),
        except in a drift (the observer's wind): there the joint ES from the stopping seeds
        (`stages.brake3d`), whose plans kept d_obs on 3d-city in the wind where the
        coevolution's came to 0.963 m in 11 steps."""
        targets, _ = self._filling_step(problem, deadline)  # a tight block: expand, then
        # contract
        if targets is not problem.targets:
            problem = dataclasses.replace(problem, targets=targets)
        anchors, cost, self.guide_state = self.guidance.anchors_3d(problem, self.guide_state,
                                                                   deadline, self.schedule)
        escape, self.escape_state = self.escapes.step(problem, cost, self.escape_state,
                                                      self.rng)
        anchors, self.escape_state = self.escapes.turn_3d(problem, anchors, escape,
                                                          self.escape_state)
        self.escalate_state = self.escalation.watch(problem, cost, self.escalate_state)
        self.assign_state, self.escape_state = self.escalation.entered(
            problem, cost, self.escalate_state, self.assign_state, self.escape_state,
            self.escapes.escape_steps, self.rng)
        aimed = dataclasses.replace(problem, targets=anchors)
        way = anchors - problem.positions
        heading, elevation = angles_of(way)
        steps = level_table(problem) * problem.tau  # (N, L) m
        landing = np.argmin(np.abs(np.linalg.norm(way, axis=1)[:, None] - steps),
                            axis=1).astype(np.int64)
        cheap = cheap_layer(problem, landing.copy(), heading.copy(), cost, deadline,
                            elevation.copy())
        escalated, self.escalate_state = self.escalation.step(
            problem, cost, landing, heading, cheap, self.escalate_state, deadline, elevation)
        if deadline.passed() or escalated is not None:
            return cheap if escalated is None else escalated
        if aimed.dynamics is not None and self.step_frame.drift is not None:  # (docstring)
            return braking_joint_3d(MixedIntegerES(self.settings.es, n_levels=len(
                aimed.speed_levels)), aimed, cheap, self.budget, self.rng, deadline)
        # (no right of way in 3D yet)
        return self.search.coevolve(self._coevolution, aimed, self.search_state, self.budget,
                                    self.rng, deadline, cost, cheap)

    def commanded(self, result: OptimizeResult | None, levels: np.ndarray,
                  headings: np.ndarray, elevations: np.ndarray | None = None) -> None:
        self._last_result = result
        if self.lines is not None:  # the search's state is of the UAVs it planned
            rest = self.lines.rest
            levels, headings = levels[rest], headings[rest]
            elevations = None if elevations is None else elevations[rest]
        self.search_state = Search.commanded(self.search_state, result, levels, headings,
                                             elevations, self.step_frame.lengths,
                                             self.step_frame.shift)


class GuidedPlanner(EOSPPPlanner):
    """The eospp planner running the guided preset's stages (`GuidedStages`)."""

    name = "eospp-guided"
    assign = staticmethod(world_assignment)  # the world's assignment under "auto"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator,
                 stages: GuidedStages | None = None):
        warm_up()  # the paper's warm-up before the guided one's timing
        super().__init__(settings, budget, rng,
                         GuidedStages(settings, budget, rng) if stages is None else stages)

    def escalation_statistics(self) -> dict[str, object]:
        """The run's stalls and escalations (`EscalateState.statistics`), which the world's
        loop records."""
        stages = self.stages
        assert isinstance(stages, GuidedStages)
        return stages.escalate_state.statistics()
