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
5. **One default for every size**: the joint ES with the horizon for swarms of up to
   `ES_UP_TO` UAVs; above, the per-UAV coevolution of the fast preset (warm-started, its
   own stall escapes), on the guided anchors instead of the targets, one step deep (the
   rollout's pair terms grow with N x horizon x candidates; docs/decisions.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.geometry.heading import wrap_heading
from eospp.observation import Observation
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
from eospp.planners.settings import PlannerSettings
from eospp.problem.guidance import GuidanceField
from eospp.problem.horizon import Guide, HorizonProblem
from eospp.problem.step import StepProblem

ES_UP_TO = 32  # UAVs: the joint ES with the horizon up to here, the coevolution above
ANCHOR_AHEAD = 4.0  # m, how far along the first leg of its path a blocked UAV's anchor is
VISIBLE = 1e-6  # m: a cost-to-go within this of the straight distance means "in sight"
STALL_STEPS = 8  # steps without PROGRESS before a UAV takes a sub-goal to one side
PROGRESS = 0.05  # m per step of cost-to-go: less counts as no progress
SETTLED_SLACK = 0.5  # × the inflation, off a settled UAV's disc in the field: a lane between two
# settled UAVs 2 (d_uav + inflation) apart stays open (crossing's 4 m target grid)
PACE_MARGIN = 2.0  # steps: in a drift a UAV paces itself to arrive this long before the last
ESCAPE = CoevolutionConfig(stall_steps=STALL_STEPS, escape_steps=10,
                           escape_angle=np.pi / 3, escape_reach=4.0)


class GuidedPlanner(EOSPPPlanner):
    """EOSPP with guidance, a horizon and deadlock resolution; see the module docstring."""

    name = "eospp-guided"

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator):
        super().__init__(settings, budget, rng)
        self._field: GuidanceField | None = None
        self._coevolution = CoevolutionOptimizer()
        self._warm: tuple[np.ndarray, np.ndarray, CoevolutionState | None] | None = None
        self._cost: np.ndarray | None = None  # (N,) m, cost-to-go at the last step
        self._stall: np.ndarray | None = None
        self._escape: np.ndarray | None = None
        self._drift: np.ndarray | None = None  # (2,) m/s, the observer's, this step
        self._heading: np.ndarray | None = None  # (N,) rad, the last heading flown
        self._lengths: np.ndarray | None = None  # (L,) m, the step of each speed level
        self._shift: np.ndarray | None = None  # (2,) m, the drift's displacement this step
        _warm_up_guidance()

    def problem(self, observation: Observation, drift: np.ndarray | None = None,
                max_pairs: int | None = None, aim_drift: np.ndarray | None = None
                ) -> StepProblem:
        if drift is None:  # the step's own problem: remember the drift for the horizon
            self._drift = (self._observer.estimate(observation)
                           if self.settings.disturbance_observer else None)
            lim = observation.limits
            self._lengths = np.asarray(lim.speed_levels, dtype=float) * lim.tau
            self._shift = None if self._drift is None else lim.tau * self._drift
        return super().problem(observation, drift, max_pairs, aim_drift)

    # -- guidance --------------------------------------------------------------------

    def field(self, problem: StepProblem) -> GuidanceField | None:
        """The guidance field for the step's targets and static obstacles (rebuilt only
        when those change); None when it cannot be built (a target outside the bounds)."""
        static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        centers = problem.obstacle_centers[static]
        radii = (problem.obstacle_radii + problem.obstacle_clearance)[static]
        inflation = 0.5 * problem.delta
        if problem.size <= ES_UP_TO:
            # UAVs that have arrived hover at their targets: discs of radius d_uav there
            # (plus half the inflation: no lane so narrow that only its centre line keeps
            # d_uav, none closed between targets 4 m apart), so the others route around
            # them; the field changes only when one arrives or leaves.
            reach = float(problem.speed_levels.max()) * problem.tau
            settled = np.hypot(*(problem.targets - problem.positions).T) <= reach
            centers = np.vstack([centers, problem.targets[settled]])
            radii = np.concatenate([radii, np.full(int(settled.sum()),
                                                   problem.d_uav - SETTLED_SLACK * inflation)])
        f = self._field
        if (f is not None and len(f.targets) == problem.size
                and np.array_equal(f.targets, problem.targets)
                and not f.changed(centers, radii)):
            return f
        try:
            f = GuidanceField.build(problem.targets, centers, radii, problem.bounds,
                                    inflation=inflation, eager=False)
        except ValueError:
            f = None
        self._field = f
        return f

    def guide(self, problem: StepProblem) -> tuple[Guide, np.ndarray, np.ndarray]:
        """The step's local cost-to-go model, and each UAV's cost-to-go (N,) m and guidance
        heading (N,) rad; escaping UAVs steer for their sub-goal instead."""
        pos, tgt = problem.positions, problem.targets
        straight = np.hypot(*(tgt - pos).T)
        f = self.field(problem)
        if f is None:
            cost, heading = straight, np.arctan2(tgt[:, 1] - pos[:, 1], tgt[:, 0] - pos[:, 0])
        else:
            cost, heading = f.cost_and_direction(pos)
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
        self._cost = cost
        self._stall, self._escape = advance_escapes(problem, ESCAPE, stuck, self._stall,
                                                    self._escape, self.rng)
        return self._escape

    # -- the optimiser ---------------------------------------------------------------

    def optimize(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        if problem.dynamics is not None:
            # With acceleration limits (issue 13): the paper ES on the step problem, whose
            # objective is the stopping point's distance under the plant map. The horizon's
            # rollout and the coevolution's per-UAV contributions predict eq. (1) only; ranked
            # by them, UAVs orbit their targets under limits (measured: accel-obstacle and a
            # two-leg show timed out), as the fast preset does.
            return super().optimize(problem, deadline)
        guide, cost, heading = self.guide(problem)
        if problem.size > ES_UP_TO:
            return self._coevolve(dataclasses.replace(problem, targets=guide.anchors),
                                  deadline)
        previous = self._heading if self._heading is not None and len(
            self._heading) == problem.size else None
        pace = None if self._shift is None else paced_levels(problem, guide, cost, heading,
                                                             self._shift)
        horizon = HorizonProblem(problem, guide, steps=self.settings.horizon,
                                 drift=self._drift, previous=previous, pace=pace)
        if self._es is None or self._es.n_levels != len(problem.speed_levels):
            self._es = MixedIntegerES(self.settings.es, n_levels=len(problem.speed_levels))
        initial = self._seeded(problem, guide, heading, pace)
        return self._es.minimize(horizon, self.budget, self.rng, initial=initial,
                                 deadline=deadline)

    def _coevolve(self, problem: StepProblem, deadline: Deadline) -> OptimizeResult:
        warm = self._warm
        if warm is not None and len(warm[0]) == problem.size and warm[2] is not None:
            levels, headings, state = warm
            return self._coevolution.minimize(problem, self.budget, self.rng, levels,
                                              headings, state.sigma, state.stall,
                                              state.escape, deadline=deadline)
        return self._coevolution.minimize(problem, self.budget, self.rng, deadline=deadline)

    def _seeded(self, problem: StepProblem, guide: Guide, heading: np.ndarray,
                pace: np.ndarray | None = None) -> Population:
        """The ES's initial population: the obvious candidates first, then uniform ones."""
        es = self._es
        population = es.initial_population(problem.size, self.rng)
        seeds_l, seeds_h = obvious_candidates(problem, guide, heading, self._drift, pace)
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
            ground = self._lengths[levels][:, None] * np.column_stack(
                [np.cos(headings), np.sin(headings)]) + self._shift[None, :]
            moving = np.hypot(*ground.T) > 1e-9
            headings = np.arctan2(ground[:, 1], ground[:, 0])
        self._heading = headings.copy() if last is None or len(last) != len(headings) \
            else np.where(moving, headings, last)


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
    lengths = problem.speed_levels * problem.tau
    top = len(lengths) - 1
    shift = np.zeros(2) if drift is None else problem.tau * np.asarray(drift, dtype=float)
    aim = guide.anchors - problem.positions - shift  # (N, 2) m, the commanded step to land
    gap = np.hypot(*aim.T)
    landing = np.argmin(np.abs(gap[:, None] - lengths[None, :]), axis=1)
    near = guide.final & (gap < lengths[top])
    own = np.where(near, landing, top).astype(np.int64)
    if pace is not None:
        own = np.minimum(own, pace)
    levels = [np.zeros(n, dtype=np.int64), own]
    for level in range(1, top + 1):
        levels.append(np.minimum(np.full(n, level, dtype=np.int64), own))
    levels = np.array(levels)
    if drift is None:
        return levels, np.repeat(heading[None, :], len(levels), axis=0)
    landing_heading = np.arctan2(aim[:, 1], aim[:, 0])
    headings = np.array([np.where(near & (row == own), landing_heading,
                                  crab_headings(heading, lengths[row], shift))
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
    lengths = problem.speed_levels * problem.tau
    top = len(lengths) - 1
    g = np.column_stack([np.cos(heading), np.sin(heading)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    progress = along[:, None] + np.sqrt(np.maximum(lengths[None, :] ** 2 - cross2[:, None],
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
    near = np.hypot(*(guide.anchors - problem.positions).T) <= lengths[top]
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
