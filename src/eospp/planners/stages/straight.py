"""The straight stage: the UAVs whose synchronised straight lines are provably safe fly
them, and only the others are searched.

When a target set is new every UAV's line runs from where it is, p_i, to its target q_i.
A UAV whose line keeps the separation from every other UAV's line over the whole
transition, all flown on one common schedule, and its clearance from the static obstacles
(`eospp.problem.straight.needs_search`; a building's by its footprint) is a straight-liner:
every pair's relative position moves on one straight segment whatever the common schedule,
so two straight-liners never meet. They all arrive together after T = the largest over
the swarm of max(d_i / s_max, |Δz_i| / v_z) (CAPT's common arrival time, `eospp.planners.capt`, not
rounded up to whole steps): after k steps UAV i is at p_i + f_k (q_i − p_i),
f_k = min(k τ / T, 1), and each step it flies to its next point, a continuous speed (the
plan's `speeds`, at most s_max; its level is the highest at or below that speed, for the
record), landing within arrival tolerance as early as the longest way allows.

Every other UAV is left to the stages that follow, on the step problem of those UAVs
alone, in which each straight-liner within reach is a moving obstacle on its step
(clearance d_uav). A straight-liner joins the search when it is not where its line says
(a disturbance, a plan not flown: `tolerance`), when its target changes, when it is
within `ring` pair reaches of a searched UAV (2D: one ring a step, so the search spreads
from a conflict and the UAVs around it can give way; without it scale-1000-obstacles
took 250 steps, with it 145, 146 without the stage),
when its step would pass within d_uav of a searched UAV where that one is now (so
hovering stays open to every searched UAV), or when a moving obstacle may come within
reach of it this step. Every `recheck_steps` steps while a searched UAV is not home,
every UAV's line is set and checked again from where it is (T: the slowest's, now), and
those that pass fly theirs. In a
drift, under acceleration limits, in a mixed swarm and below `from_size` UAVs the stage
stands down: every UAV is searched, as without it. Below 2,000 UAVs the search fits a
step and flies as near the bound (measured at 1,000 with the stage on from 100: scale-1000
166 and 189 steps in two 0.2 s wall-clock runs against 170 and 170 without, on a machine
at load 11-13; counted, scale-1000-obstacles 145 against 146, show-1000-3d 250 against
251, 3d-scale-1000 319 both), so the default engages from 2,000, where the search takes
seconds a step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import min_distance_over_step
from eospp.geometry.heading import angles
from eospp.optimizers.budget import Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.planners.params import check, param
from eospp.planners.schedule import SetupSchedule
from eospp.problem.step import StepProblem
from eospp.problem.straight import needs_search


@dataclass(frozen=True)
class StraightState:
    """What the straight stage carries from step to step: start (N, D) m and targets
    (N, D) m, each UAV's line when it was set; flying (N,) bool, the UAVs on their lines;
    duration: T, s, from setting the lines to arriving; elapsed: the steps flown since;
    checked: steps since the last check of the lines. None: no lines set."""

    start: np.ndarray | None = None
    targets: np.ndarray | None = None
    flying: np.ndarray | None = None
    duration: float = 0.0
    elapsed: int = 0
    checked: int = 0

    def fraction(self, steps: int, tau: float) -> float:
        """f: the share of its line each straight-liner has flown after `steps` steps of
        τ s."""
        return 1.0 if steps * tau >= self.duration else steps * tau / self.duration


@dataclass(frozen=True, eq=False)
class Lines:
    """One step's split of the swarm: flying (N,) bool, the UAVs on their lines; velocity
    (N, D) m/s, their commanded velocities (zero rows for the others); rest (M,) int, the
    UAVs left to the search, in order."""

    flying: np.ndarray
    velocity: np.ndarray
    rest: np.ndarray

    @property
    def count(self) -> int:
        """The UAVs flying their lines this step."""
        return int(self.flying.sum())

    def searched(self, problem: StepProblem) -> StepProblem:
        """The step problem of the UAVs left to the search (`rest`), the straight-liners
        within reach of one as moving obstacles along their step (clearance d_uav)."""
        flying = np.flatnonzero(self.flying)
        rest = self.rest
        pos = problem.positions
        reach = problem.d_uav + problem.delta + 2.0 * float(problem.speed_levels.max()) \
            * problem.tau
        near = np.zeros(0, dtype=np.intp)
        if len(flying) and len(rest):
            hits = cKDTree(pos[rest]).query_ball_point(pos[flying], reach, return_length=True)
            near = flying[np.asarray(hits) > 0]
        dim = problem.dimension
        kw: dict[str, Any] = dict(
            speed_levels=problem.speed_levels, tau=problem.tau, d_uav=problem.d_uav,
            bounds=problem.bounds,
            obstacle_centers=np.vstack([problem.obstacle_centers, pos[near]]),
            obstacle_radii=np.concatenate([problem.obstacle_radii, np.zeros(len(near))]),
            obstacle_velocities=np.vstack([problem.obstacle_velocities,
                                           self.velocity[near]]),
            obstacle_clearance=np.concatenate([problem.obstacle_clearance,
                                               np.full(len(near), problem.d_uav)]),
            collision_check=problem.collision_check, penalty_weight=problem.penalty_weight,
            delta=problem.delta)
        if dim == 3:
            kw.update(cylinder_centers=problem.cylinder_centers,
                      cylinder_radii=problem.cylinder_radii, cylinder_z=problem.cylinder_z,
                      cylinder_clearance=problem.cylinder_clearance,
                      cylinder_velocity=problem.cylinder_velocity,
                      max_vertical_speed=problem.max_vertical_speed)
        return StepProblem.build(pos[rest], problem.targets[rest], **kw)

    def merged(self, problem: StepProblem, result: OptimizeResult | None) -> OptimizeResult:
        """The whole swarm's result: the straight-liners' continuous velocities (`speeds`;
        levels the highest at or below each speed, for the record) and the search's
        `result` for the rest (None: nobody left to search)."""
        n = problem.size
        v = self.velocity
        speeds = np.linalg.norm(v, axis=1)
        table = problem.speed_levels
        levels = np.maximum(np.searchsorted(table, speeds * (1.0 + 1e-12), side="right") - 1,
                            0).astype(np.int64)
        headings, elevations = angles(v)
        message = f"straight lines: {self.count} of {n}"
        if result is None:
            return OptimizeResult(levels, headings, 0.0, 0.0, 0, 0, 0.0, message,
                                  elevations=elevations, speeds=speeds)
        rest = self.rest
        levels[rest] = result.levels
        headings[rest] = result.headings
        speeds[rest] = problem.speed_levels[np.asarray(result.levels, dtype=np.int64)]
        if elevations is not None:
            elevations[rest] = 0.0 if result.elevations is None else result.elevations
        return dataclasses.replace(result, levels=levels, headings=headings,
                                   elevations=elevations, speeds=speeds,
                                   message=f"{result.message}; {message}")


@dataclass(frozen=True)
class Straight:
    """The straight stage's parameters."""

    from_size: int = param(2000, 0, None, "UAVs: the stage flies provable straight lines "
                           "from this swarm size on (below, every UAV is searched)")
    recheck_steps: int = param(10, 1, None, "steps between checks of the searched UAVs' "
                               "lines from where they are")
    tolerance: float = param(1e-6, 0.0, None, "m: a UAV farther than this from its line's "
                             "point has left its line")
    ring: float = param(1.0, 0.0, None, "x the step problem's pair reach (d_uav + delta + "
                        "2 s_max τ): a straight-liner this close to a searched UAV joins "
                        "the search, so that the two can give way")

    def __post_init__(self) -> None:
        check(self)

    def engages(self, problem: StepProblem, drift: np.ndarray | None) -> bool:
        """Whether the stage flies lines in this step problem (drift: the disturbance
        observer's, None: calm); else it stands down."""
        return (problem.size >= max(self.from_size, 2) and drift is None
                and problem.dynamics is None and problem.speed_table is None
                and problem.uav_radii is None)

    def step(self, problem: StepProblem, state: StraightState, drift: np.ndarray | None,
             deadline: Deadline | None = None, schedule: SetupSchedule | None = None
             ) -> tuple[Lines | None, StraightState]:
        """This step's split of the swarm (None: the stage stands down, every UAV is
        searched) and the stage's next state. problem: the step's, on the real targets;
        drift: the disturbance observer's (None: calm). Under a time limit (`deadline`,
        the step's, and `schedule`) setting the lines (`lines` in the schedule: what it
        took last) waits while it does not fit: a new target set's lines until they do
        (every UAV searched meanwhile), a re-check to a later step."""
        if not self.engages(problem, drift):
            return None, StraightState()
        pos, tgt, tau = problem.positions, problem.targets, problem.tau
        n = problem.size
        deadline = Deadline.never() if deadline is None else deadline

        def fits() -> bool:
            return schedule is None or schedule.fits(
                deadline, schedule.seconds.get("lines", 0.0), schedule.floor_plan)

        # a new target set; or lines set ahead (`lines`, before the first step) that the
        # first step's assignment changed
        new = state.start is None or len(state.start) != n or not _same_set(state.targets,
                                                                             tgt)
        if new or (state.elapsed == 0 and state.targets is not None
                   and not np.array_equal(state.targets, tgt)):
            if fits():
                state = self.lines(problem, deadline, schedule)
            elif new:
                return None, StraightState()
        assert state.start is not None and state.targets is not None \
            and state.flying is not None
        # off its line (a disturbance, a plan not flown) or its target swapped: it leaves
        # its line
        point = state.start + state.fraction(state.elapsed, tau) * (state.targets
                                                                    - state.start)
        left = (np.linalg.norm(pos - point, axis=1) > self.tolerance) | np.any(
            state.targets != tgt, axis=1)
        state = dataclasses.replace(state, flying=state.flying & ~left)
        assert state.flying is not None and state.start is not None \
            and state.targets is not None
        if state.checked >= self.recheck_steps and not state.flying.all() and not np.allclose(
                pos[~state.flying], tgt[~state.flying], rtol=0.0, atol=self.tolerance) \
                and fits():
            state = self.lines(problem, deadline, schedule)
        assert state.flying is not None and state.start is not None \
            and state.targets is not None
        # to the line's next point (position feedback: a rounding does not accumulate)
        velocity = (state.start + state.fraction(state.elapsed + 1, tau)
                    * (state.targets - state.start) - pos) / tau
        top = float(problem.speed_levels.max())
        speed = np.linalg.norm(velocity, axis=1)
        over = speed > top
        velocity[over] *= (top / speed[over])[:, None]
        flying = self._ring(problem, state.flying)
        flying = self._clear_of_search(problem, flying, velocity)
        velocity[~flying] = 0.0
        state = dataclasses.replace(state, flying=flying, elapsed=state.elapsed + 1,
                                    checked=state.checked + 1)
        return Lines(flying, velocity, np.flatnonzero(~flying)), state

    def lines(self, problem: StepProblem, deadline: Deadline | None = None,
              schedule: SetupSchedule | None = None) -> StraightState:
        """Every UAV's line from where it is to its target, all arriving together as soon
        as the slowest can, and which of them are provably separated from each other and
        clear (see the module docstring); the others are searched. The seconds it took
        on the deadline's clock go to `schedule` (`lines`)."""
        started = None if deadline is None else deadline.clock()
        state = self._set_lines(problem)
        if schedule is not None and deadline is not None and started is not None:
            schedule.took("lines", deadline.clock() - started)
        return state

    def _set_lines(self, problem: StepProblem) -> StraightState:
        pos, tgt = problem.positions, problem.targets
        margin = 2.0 * self.tolerance + 1e-9 * problem.d_uav  # m: rounding on the lines
        fixed = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        keep = problem.obstacle_radii + problem.obstacle_clearance + margin
        conflict = needs_search(pos, tgt, problem.d_uav + margin,
                                problem.obstacle_centers[fixed], keep[fixed])
        if problem.cylinder_centers is not None and len(problem.cylinder_centers):
            # a building: the line's footprint keeps its clearance from the axis (at any
            # height, on the safe side)
            assert problem.cylinder_radii is not None
            rel = pos[:, None, :2] - problem.cylinder_centers[None, :, :]
            flat = min_distance_over_step(rel, (tgt - pos)[:, None, :2])
            wall = problem.cylinder_radii + problem.cylinder_clearance + margin
            conflict |= (flat < wall[None, :]).any(axis=1)
        return StraightState(start=pos.copy(), targets=tgt.copy(), flying=~conflict,
                             duration=float(_need(problem).max(initial=0.0)), elapsed=0, checked=0)

    def _ring(self, problem: StepProblem, flying: np.ndarray) -> np.ndarray:
        """flying (N,) bool without the straight-liners within `ring` pair reaches of a
        searched UAV (one ring a step: the search spreads from a conflict step by step).
        2D only: the 3D search gives no right of way, so a ring there only slows the
        straight-liners it takes in (show-1000-3d: 459 steps with it, 250 without)."""
        rest, line = np.flatnonzero(~flying), np.flatnonzero(flying)
        if not len(rest) or not len(line) or self.ring <= 0.0 or problem.dimension == 3:
            return flying
        reach = self.ring * (problem.d_uav + problem.delta
                             + 2.0 * float(problem.speed_levels.max()) * problem.tau)
        hits = cKDTree(problem.positions[rest]).query_ball_point(
            problem.positions[line], reach, return_length=True)
        flying = flying.copy()
        flying[line[np.asarray(hits) > 0]] = False
        return flying

    @staticmethod
    def _clear_of_search(problem: StepProblem, flying: np.ndarray, velocity: np.ndarray
                         ) -> np.ndarray:
        """flying (N,) bool without the straight-liners whose step (velocity (N, D) m/s)
        passes within d_uav of a searched UAV's position, repeated as those join the
        search, and without those a moving obstacle may reach this step."""
        flying = flying.copy()
        moving = np.any(problem.obstacle_velocities != 0.0, axis=1)
        if moving.any() and len(problem.near_uav):
            flying[problem.near_uav[moving[problem.near_obstacle]]] = False
        pos, tau = problem.positions, problem.tau
        reach = problem.d_uav + float(problem.speed_levels.max()) * tau
        while True:
            rest = np.flatnonzero(~flying)
            line = np.flatnonzero(flying)
            if not len(rest) or not len(line):
                return flying
            pairs = cKDTree(pos[line]).sparse_distance_matrix(
                cKDTree(pos[rest]), reach, output_type="ndarray")
            if not len(pairs):
                return flying
            i, j = line[pairs["i"]], rest[pairs["j"]]
            close = min_distance_over_step(pos[i] - pos[j], tau * velocity[i]) < problem.d_uav
            if not close.any():
                return flying
            flying[i[close]] = False


def _need(problem: StepProblem) -> np.ndarray:
    """(N,) s: each UAV's least time to its target, straight at s_max and, in 3D, at most
    max_vertical_speed up or down."""
    gap = problem.targets - problem.positions
    need = np.linalg.norm(gap, axis=1) / float(problem.speed_levels.max())
    if problem.max_vertical_speed is not None:  # a 3D problem's (a 2D one has none)
        need = np.maximum(need, np.abs(gap[:, 2]) / problem.max_vertical_speed)
    return need


def _same_set(a: np.ndarray | None, b: np.ndarray) -> bool:
    """Whether the target sets a and b (rows, m) are the same, in any order."""
    if a is None or a.shape != b.shape:
        return False
    return bool(np.array_equal(a[np.lexsort(a.T[::-1])], b[np.lexsort(b.T[::-1])]))
