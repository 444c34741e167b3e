"""The `guided` preset, the default `eospp` planner (issue 11): never stuck, first to arrive.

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
7. **Under acceleration limits** (`[dynamics]`, issue 13) the horizon predicts with the
   plant (`HorizonProblem.plant_rollout`: from each UAV's current velocity, braking to stop
   on its target) and ranks by the stopping points' cost-to-go; the hard constraints stay
   the step problem's braking check, so the safety argument of docs/dynamics.md holds
   unchanged. Two more seeds (`plant_candidates`); no discs at settled UAVs' targets; a UAV
   whose speed is changing is not stalled. Above `ES_UP_TO` the coevolution runs as
   without limits (its per-UAV terms predict eq. 1; its result is judged by the step
   problem's braking check, and the fallback is plant-aware).

In 3D (issue 12) the horizon and the coevolution are 2D: a 3D step
is the paper ES on the step problem at every swarm size, each UAV aiming at its target or,
where a building stands between, at an anchor along a horizontal path around the
buildings' footprints (1. on the cylinders, `anchors_3d`), a stalled UAV at a sub-goal to
one side (3., the same timers), its initial population seeded
with hover, every UAV straight at its anchor at each speed level, and at the level that
lands closest to it (4., `seeded_3d`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.distance import cdist

from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.geometry.heading import wrap_heading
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
from eospp.planners.eospp import EOSPPPlanner
from eospp.planners.filling import Filling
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
ESCAPE = CoevolutionConfig(stall_steps=STALL_STEPS, escape_steps=10,
                           escape_angle=np.pi / 3, escape_reach=4.0)
RIGHT_OF_WAY = 5.0  # × the pair penalty: above ES_UP_TO a UAV pays this for standing in
# the straight step of a neighbour with farther to go (docs/performance.md, issue 11)
COEVOLUTION = CoevolutionConfig(right_of_way=RIGHT_OF_WAY)


class GuidedPlanner(EOSPPPlanner):
    """EOSPP with guidance, a horizon and deadlock resolution; see the module docstring."""

    name = "eospp-guided"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng)
        self._field: GuidanceField | None = None
        self._coevolution = CoevolutionOptimizer(COEVOLUTION)
        self._warm: tuple[np.ndarray, np.ndarray, CoevolutionState | None] | None = None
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
        order = (self.reassign(observation) if observation.reassign and not observation.mixed
                 else None)
        if order is None:
            return super()._plan(observation, deadline)
        swapped = dataclasses.replace(observation, targets=observation.targets[order])
        return dataclasses.replace(super()._plan(swapped, deadline), assignment=order)

    def reassign(self, observation: Observation) -> np.ndarray | None:
        """A better assignment of the observed targets, or None to keep them: (N,) int,
        observed UAV i takes observation.targets[result[i]]. A new target set (the first
        step, a dropout, a leg) is solved afresh by `ASSIGNMENT` on guidance distances
        (with static obstacles, up to DENSE_UP_TO UAVs; else the world's straight-line
        assignment by the same rule stands). Then, on every step, pairs exchange targets
        as `improve_by_swaps` finds (the longer of the two ways shorter by more than
        `SWAP_HYSTERESIS_STEPS` top-speed steps), except UAVs that swapped before."""
        pos, tgt = observation.positions, observation.targets
        held = np.lexsort(tgt.T[::-1])  # held[k]: the UAV whose target is k-th in order
        targets = tgt[held]
        current = np.empty(len(held), dtype=np.intp)
        current[held] = np.arange(len(held))
        field = self._assignment_field(observation, targets)
        base = current
        if self._targets is None or not np.array_equal(self._targets, targets):
            self._targets, self._kept = targets, np.zeros(len(targets), dtype=bool)
            if field is not None and len(pos) <= DENSE_UP_TO:
                base = assign(ASSIGNMENT, pos, targets,
                              cost=_guidance_costs(field, pos, targets))
        kept = self._kept[base]  # (N,) bool by UAV: it swapped before, its target stays

        def straight(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            way = np.linalg.norm(pos[i] - targets[k], axis=1)
            return np.where(kept[i] & (k != base[i]), np.inf, way)

        def around(i: np.ndarray, k: np.ndarray) -> np.ndarray:
            far = kept[i] & (k != base[i])
            way = np.full(len(i), np.inf)
            way[~far] = field.cost_to_go_one(pos[i[~far]], k[~far])
            return way

        lim = observation.limits
        hysteresis = SWAP_HYSTERESIS_STEPS * float(max(lim.speed_levels)) * lim.tau
        chosen = improve_by_swaps(pos, targets, base, hysteresis=hysteresis,
                                  cost=straight if field is None else around,
                                  bound=None if field is None else straight)
        self._kept[chosen[chosen != base]] = True
        if np.array_equal(chosen, current):
            return None
        return held[chosen]

    def _assignment_field(self, observation: Observation, targets: np.ndarray
                          ) -> GuidanceField | None:
        """The guidance field to the sorted targets around the observed static obstacles
        (as `field`'s, without arrived UAVs), rebuilt when they change; None without
        static obstacles (straight lines) or outside 2D."""
        static = ~np.any(observation.obstacle_velocities != 0.0, axis=1)
        if observation.dimension != 2 or not static.any():
            return None
        centers = observation.obstacle_centers[static]
        radii = (observation.obstacle_radii + observation.obstacle_clearance)[static]
        f = self._assign_field
        if (f is not None and np.array_equal(f.targets, targets)
                and not f.changed(centers, radii)):
            return f
        try:
            f = GuidanceField.build(targets, centers, radii, observation.bounds,
                                    inflation=0.5 * self.settings.delta, eager=False)
        except ValueError:
            f = None
        self._assign_field = f
        return f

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

    def field(self, problem: StepProblem) -> GuidanceField | None:
        """The guidance field for the step's targets and static obstacles (rebuilt only
        when those change); None when it cannot be built (a target outside the bounds)."""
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
        for f in (self._field, None if targets is problem.targets else self._assign_field):
            # (the assignment's field is this one when it has no settled discs: its
            # Dijkstras, solved for the first plan's assignment, serve the guidance too)
            if (f is not None and len(f.targets) == problem.size
                    and np.array_equal(f.targets, targets) and f.inflation == inflation
                    and not f.changed(centers, radii)):
                self._field = f
                return f
        try:
            f = GuidanceField.build(targets, centers, radii, problem.bounds,
                                    inflation=inflation, eager=False)
        except ValueError:
            f = None
        self._field = f
        return f

    def guide(self, problem: StepProblem, formation: np.ndarray | None = None
              ) -> tuple[Guide, np.ndarray, np.ndarray]:
        """The step's local cost-to-go model, and each UAV's cost-to-go (N,) m and guidance
        heading (N,) rad; escaping UAVs steer for their sub-goal instead. formation: (N,)
        bool, UAVs guided by the straight distance (`eospp.planners.filling`)."""
        pos, tgt = problem.positions, problem.targets
        straight = np.hypot(*(tgt - pos).T)
        direct = np.arctan2(tgt[:, 1] - pos[:, 1], tgt[:, 0] - pos[:, 0])
        # a swarm all in formation needs no field (and its moving targets would rebuild it)
        f = None if formation is not None and formation.all() else self.field(problem)
        if f is None:
            cost, heading = straight, direct
        else:
            if np.array_equal(f.targets, tgt):
                cost, heading = f.cost_and_direction(pos)
            else:  # the field holds the targets sorted (`field`)
                index = np.empty(len(tgt), dtype=np.int64)
                index[np.lexsort(tgt.T[::-1])] = np.arange(len(tgt))
                cost, heading = f.cost_and_direction_one(pos, index)
            if formation is not None:
                cost, heading = np.where(formation, straight, cost), np.where(formation,
                                                                              direct, heading)
        visible = cost <= straight + VISIBLE
        ahead = np.minimum(ANCHOR_AHEAD, cost)
        unit = np.column_stack([np.cos(heading), np.sin(heading)])
        anchors = np.where(visible[:, None], tgt, pos + ahead[:, None] * unit)
        offsets = np.where(visible, 0.0, cost - ahead)
        final = visible.copy()
        escape = self._escapes(problem, cost)
        if escape.any():
            e = np.flatnonzero(escape)
            side = heading[e] + np.sign(escape[e]) * ESCAPE.escape_angle
            heading = heading.copy()
            heading[e] = side
            anchors[e] = pos[e] + ESCAPE.escape_reach * np.column_stack([np.cos(side),
                                                                        np.sin(side)])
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
        if problem.dimension == 3:  # issue 12: see `_optimize_3d`
            return self._optimize_3d(problem, deadline)
        if problem.dynamics is None:  # tight target formations: expand, then contract
            targets, formation = self._filling.step(problem)
            if targets is not problem.targets:
                problem = dataclasses.replace(problem, targets=targets)
        else:
            formation = None
        guide, cost, heading = self.guide(problem, formation)
        # The coevolution's per-UAV contributions know one speed table and d_uav only: a
        # mixed swarm of any size runs the joint ES with the horizon. With acceleration
        # limits (issue 13) the coevolution still runs above ES_UP_TO: its contributions
        # predict eq. (1), but on the guided anchors and with the step problem's exact
        # (braking) check of its result it flew show-sequence in 410 steps against 427 with
        # the joint ES on the plant-aware horizon, at a third of the time per step.
        if problem.size > ES_UP_TO and not _mixed(problem):
            return self._coevolve(dataclasses.replace(problem, targets=guide.anchors),
                                  deadline, cost)
        previous = self._heading if self._heading is not None and len(
            self._heading) == problem.size else None
        pace = None if self._shift is None or problem.dynamics is not None else paced_levels(
            problem, guide, cost, heading, self._shift)  # (the plant paces itself by braking)
        horizon = HorizonProblem(problem, guide, steps=self.settings.horizon,
                                 drift=self._drift, previous=previous, pace=pace)
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        initial = self._seeded(problem, guide, heading, pace)
        return self._es.minimize(horizon, self.budget, self.rng, initial=initial,
                                 deadline=deadline)

    def _optimize_3d(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        """A 3D step: the field and the horizon are 2D, so the paper ES on the step problem
        with each UAV aiming at its 3D anchor (`anchors_3d`), or while escaping a stall
        (3., the 2D timers) at a sub-goal ESCAPE.escape_angle to one side of it, its initial
        population seeded with hover and straight-at-the-anchor candidates (`seeded_3d`),
        at every size."""
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        targets, _ = self._filling.step(problem)  # a tight block: expand, then contract
        if targets is not problem.targets:
            problem = dataclasses.replace(problem, targets=targets)
        anchors, cost = self.anchors_3d(problem)
        escape = self._escapes(problem, cost)
        if escape.any():  # a sub-goal to one side, as in 2D (3.): turned about the vertical
            e = np.flatnonzero(escape)
            rel = anchors[e] - problem.positions[e]
            size = np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
            side = np.arctan2(rel[:, 1], rel[:, 0]) + np.sign(escape[e]) * ESCAPE.escape_angle
            flat = np.hypot(rel[:, 0], rel[:, 1]) / size
            anchors = anchors.copy()
            anchors[e] = problem.positions[e] + ESCAPE.escape_reach * np.column_stack(
                [flat * np.cos(side), flat * np.sin(side), rel[:, 2] / size])
        aimed = dataclasses.replace(problem, targets=anchors)
        return self._es.minimize(aimed, self.budget, self.rng, deadline=deadline,
                                 initial=seeded_3d(self._es, aimed, self.rng))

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
            [np.cos(heading), np.sin(heading)]), pos[:, 2] + rise * (targets[:, 2] - pos[:, 2])])
        cost = np.where(around, np.hypot(cost, targets[:, 2] - pos[:, 2]), straight_3d)
        return np.where(around[:, None], anchors, targets), cost

    def _coevolve(self, problem: StepProblem, deadline: Deadline, cost: np.ndarray
                  ) -> OptimizeResult:
        """The coevolution on the anchors; cost: (N,) m, each UAV's cost-to-go, its right
        of way (the farther to go, the more precedence: `RIGHT_OF_WAY`)."""
        warm = self._warm
        if warm is not None and len(warm[0]) == problem.size and warm[2] is not None:
            levels, headings, state = warm
            return self._coevolution.minimize(problem, self.budget, self.rng, levels,
                                              headings, state.sigma, state.stall,
                                              state.escape, deadline=deadline, priority=cost)
        return self._coevolution.minimize(problem, self.budget, self.rng, deadline=deadline,
                                          priority=cost)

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
                   headings: np.ndarray) -> None:
        state = result.state if result is not None and isinstance(
            result.state, CoevolutionState) else None
        self._warm = (levels, headings, state)
        # the heading a UAV last flew (a hovering UAV's heading is arbitrary): what the
        # horizon's turning cost is measured from
        last = self._heading
        moving = levels > 0
        if self._shift is not None:
            # in a drift, the ground track's heading (what the UAV flies, and what the
            # horizon's turning cost is measured against)
            ground = self._lengths[np.arange(len(levels)), levels][:, None] * np.column_stack(
                [np.cos(headings), np.sin(headings)]) + self._shift[None, :]
            moving = np.hypot(*ground.T) > 1e-9
            headings = np.arctan2(ground[:, 1], ground[:, 0])
        self._heading = headings.copy() if last is None or len(last) != len(headings) \
            else np.where(moving, headings, last)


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
    landing_heading = np.arctan2(aim[:, 1], aim[:, 0])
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
    g = np.column_stack([np.cos(heading), np.sin(heading)])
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
    g = np.column_stack([np.cos(track), np.sin(track)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    room = step * step - cross2
    lam = along + np.sqrt(np.maximum(room, 0.0))
    command = lam[:, None] * g - shift[None, :]
    out = np.arctan2(command[:, 1], command[:, 0])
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
    own = np.where(current > 0.0, np.arctan2(velocity[:, 1], velocity[:, 0]), heading)
    return (np.array([arrive, keep], dtype=np.int64),
            np.array([heading, wrap_heading(own)]))


def seeded_3d(es: MixedIntegerES, problem: StepProblem, rng: np.random.Generator
              ) -> Population:
    """A 3D step's initial population: hover, the own-level straight candidate with its
    conflicting UAVs hovering (`hover_conflicts`), the rest of `straight_candidates`, then
    uniform ones. Without the repaired one, a large swarm's straight candidate is infeasible
    as soon as one pair conflicts, and the ES's best mixes it with hover: a fraction of the
    swarm hovers every step (measured: 1,000 UAVs at a third of their speed)."""
    population = es.initial_population(problem.size, rng, dimension=3)
    levels, headings, elevations = straight_candidates(problem)
    own = hover_conflicts(problem, levels[1], headings[1], elevations[1])
    levels = np.vstack([levels[:1], own[None, :], levels[1:]])
    headings = np.vstack([headings[:1], headings[1:2], headings[1:]])
    elevations = np.vstack([elevations[:1], elevations[1:2], elevations[1:]])
    k = min(len(levels), len(population))
    population.levels[:k] = levels[:k]
    population.headings[:k] = headings[:k]
    assert population.elevations is not None
    population.elevations[:k] = elevations[:k]
    return population


HOVER_ROUNDS = 6  # rounds of `hover_conflicts`: a mover stopped by a UAV that now hovers


def hover_conflicts(problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
                    elevations: np.ndarray) -> np.ndarray:
    """(N,) int: the levels of one 3D candidate (N,) each with every UAV that takes part in
    a violated term (a UAV pair, a sphere, a cylinder, the workspace) set to hover, for a
    few rounds (a UAV moving into one that now hovers stops too). Measured per term with
    the geometry functions, on the step problem's own pair lists."""
    pos = problem.positions
    levels = levels.copy()
    i, j = problem.pair_i, problem.pair_j
    u, o = problem.near_uav, problem.near_obstacle
    cu = problem.near_cylinder_uav if problem.near_cylinder_uav is not None else i[:0]
    c = problem.near_cylinder if problem.near_cylinder is not None else i[:0]
    for _ in range(HOVER_ROUNDS):
        move = problem.tau * problem.commanded_velocities(levels, headings, elevations)
        bad = np.zeros(problem.size, dtype=bool)
        end = pos + move
        bad |= ((end < problem.bounds[:, 0]) | (end > problem.bounds[:, 1])).any(axis=1)
        if len(i):
            gap = min_distance_over_step(pos[i] - pos[j], move[i] - move[j])
            hit = gap < problem.d_uav
            bad[i[hit]] = bad[j[hit]] = True
        if len(u):
            gap = min_distance_over_step(
                pos[u] - problem.obstacle_centers[o],
                move[u] - problem.tau * problem.obstacle_velocities[o])
            bad[u[gap < problem.obstacle_radii[o] + problem.obstacle_clearance[o]]] = True
        if len(cu):
            assert problem.cylinder_centers is not None and problem.cylinder_z is not None
            assert problem.cylinder_radii is not None
            axis = np.column_stack([problem.cylinder_centers[c], np.zeros(len(c))])
            gap = min_distance_to_cylinder(pos[cu] - axis, move[cu], problem.cylinder_radii[c],
                                           problem.cylinder_z[c, 0], problem.cylinder_z[c, 1])
            bad[cu[gap < problem.cylinder_clearance]] = True
        bad &= levels > 0
        if not bad.any():
            break
        levels[bad] = 0
    return levels


def straight_candidates(problem: StepProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3D whole-swarm candidates straight at the targets: (K, N) levels, headings and
    elevations. Hover; every UAV at its own best level (the one whose step, as flown under
    max_vertical_speed, lands closest to its target: a UAV that has arrived stays); every
    UAV at each speed level, capped at its own."""
    n = problem.size
    rel = problem.targets - problem.positions
    heading = wrap_heading(np.arctan2(rel[:, 1], rel[:, 0]))
    elevation = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    n_levels = len(problem.speed_levels)
    every = np.repeat(np.arange(n_levels)[:, None], n, axis=1)
    moved = problem.tau * problem.commanded_velocities(
        every, np.broadcast_to(heading, every.shape), np.broadcast_to(elevation, every.shape))
    miss = np.linalg.norm(rel[None] - moved, axis=-1)  # (L, N)
    own = np.argmin(miss, axis=0).astype(np.int64)
    levels = [np.zeros(n, dtype=np.int64), own]
    levels += [np.minimum(np.full(n, level, dtype=np.int64), own)
               for level in range(1, n_levels)]
    k = len(levels)
    return (np.array(levels), np.repeat(heading[None, :], k, axis=0),
            np.repeat(elevation[None, :], k, axis=0))


_WARM = False


def _warm_up_guidance() -> None:
    """Build and query a tiny field once per process, so the first real step pays no
    compilation or cache loading of the guidance kernels."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    f = GuidanceField.build([[9.0, 5.0]], [[5.0, 5.0]], [1.0], [[0.0, 10.0], [0.0, 10.0]],
                            inflation=0.5, eager=False)
    f.cost_and_direction(np.array([[1.0, 5.0]]))
