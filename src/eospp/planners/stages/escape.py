"""The escape stage: deadlock resolution by sub-goals to one side.

A UAV whose cost-to-go has not dropped by `progress` for `stall_steps` steps takes a
temporary sub-goal `escape_reach` to one side of its guidance direction for `escape_steps`
steps (the side drawn from the planner's generator; the fast preset's escape timers,
`eospp.optimizers.coevolution.advance_escapes`, reused). Under acceleration limits a UAV
whose speed is changing is not stalled: one braking (an overshoot, a gust) or speeding up
makes no progress for a few steps without being stuck.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from eospp import portable
from eospp.geometry.distance import norms
from eospp.geometry.heading import wrap_heading
from eospp.optimizers.coevolution import CoevolutionConfig, advance_escapes
from eospp.planners.params import check, param
from eospp.problem.horizon import Guide
from eospp.problem.step import StepProblem

STEEP = 0.5  # of a 3D way's length across: less, and the way is steeper than 60 degrees
SIDES = 16  # horizontal directions a steep way's sub-goal across is chosen from
ACROSS_CELLS = 1 << 18  # end-to-UAV gaps a step computes to choose them: bounded time


@dataclass(frozen=True)
class EscapeState:
    """What the escape stage carries from step to step: cost (N,) m, each UAV's cost-to-go
    last step; stall (N,) int, steps without progress; escape (N,) int, escape timers
    (signed by side, 0: none); speed (N,) m/s, under acceleration limits the speed last
    step; across (N, 3) m, in 3D the fixed sub-goal of a UAV escaping a steep way (nan
    rows: none, `Escapes.turn_3d`). None: not known yet."""

    cost: np.ndarray | None = None
    stall: np.ndarray | None = None
    escape: np.ndarray | None = None
    speed: np.ndarray | None = None
    across: np.ndarray | None = None


@dataclass(frozen=True)
class Escapes:
    """The escape stage's parameters."""

    stall_steps: int = param(8, 1, None, "steps without progress before a UAV takes a "
                             "sub-goal to one side")
    progress: float = param(0.05, 0.0, None, "m per step of cost-to-go: less counts as no "
                            "progress")
    escape_steps: int = param(10, 1, None, "steps a UAV keeps its sub-goal")
    escape_angle: float = param(float(np.pi / 3), 0.0, float(np.pi), "rad, the sub-goal's "
                                "turn off the guidance direction")
    escape_reach: float = param(4.0, 0.0, None, "m, how far the sub-goal is")

    def __post_init__(self) -> None:
        check(self)

    @property
    def timers(self) -> CoevolutionConfig:
        """The coevolution's config of the same timers (`advance_escapes` reads it)."""
        return CoevolutionConfig(stall_steps=self.stall_steps, escape_steps=self.escape_steps,
                                 escape_angle=self.escape_angle,
                                 escape_reach=self.escape_reach)

    def step(self, problem: StepProblem, cost: np.ndarray, state: EscapeState,
             rng: np.random.Generator) -> tuple[np.ndarray, EscapeState]:
        """Advance the stall counters from the progress of the cost-to-go (N,) m; (N,) int
        escape timers (signed by side, 0: none) and the stage's next state."""
        n = problem.size
        speed = state.speed
        if state.cost is None or len(state.cost) != n:
            stuck, stall, escape = None, None, None
        else:
            stuck = state.cost - cost < self.progress
            stall, escape = state.stall, state.escape
            if problem.dynamics is not None:
                changing, speed = _changing_speed(problem, state.speed)
                stuck &= ~changing
        stall, escape = advance_escapes(problem, self.timers, stuck, stall, escape, rng)
        return escape, EscapeState(cost=cost, stall=stall, escape=escape, speed=speed,
                                   across=state.across)

    def turn(self, problem: StepProblem, guide: Guide, cost: np.ndarray, heading: np.ndarray,
             escape: np.ndarray) -> tuple[Guide, np.ndarray]:
        """The guide with escaping UAVs (`escape` (N,) int, nonzero) steering for their
        sub-goal, and the guidance headings (N,) rad wrapped to [0, 2π)."""
        if escape.any():
            pos = problem.positions
            e = np.flatnonzero(escape)
            side = heading[e] + np.sign(escape[e]) * self.escape_angle
            heading = heading.copy()
            heading[e] = side
            anchors, offsets = guide.anchors.copy(), guide.offsets.copy()
            final = guide.final.copy()
            anchors[e] = pos[e] + self.escape_reach * np.column_stack([portable.cos(side),
                                                                       portable.sin(side)])
            offsets[e] = cost[e]
            final[e] = False
            guide = Guide(anchors, offsets, final)
        return guide, wrap_heading(heading)

    def turn_3d(self, problem: StepProblem, anchors: np.ndarray, escape: np.ndarray,
                state: EscapeState) -> tuple[np.ndarray, EscapeState]:
        """(N, 3) m: the 3D anchors with escaping UAVs' turned `escape_angle` about the
        vertical, `escape_reach` away (the 2D timers); and the stage's next state. An
        escaping UAV whose way is steeper than `STEEP` (its target straight below or
        above, a UAV on that column between) has no side to turn to: its sub-goal is
        `escape_reach` across, level, in the one of `SIDES` horizontal directions that
        ends with most room from the other UAVs, chosen once and kept to the escape's end
        (re-chosen from each new position, the direction flips in a symmetric block); a
        step chooses it for at most ACROSS_CELLS / (SIDES N) UAVs, the others turn as
        before until a later step does."""
        n = problem.size
        across = state.across if state.across is not None and len(state.across) == n \
            else np.full((n, 3), np.nan)
        across = np.where((escape == 0)[:, None], np.nan, across)
        if escape.any():
            pos = problem.positions
            e = np.flatnonzero(escape)
            rel = anchors[e] - pos[e]
            size = np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
            side = portable.arctan2(rel[:, 1], rel[:, 0]) + np.sign(escape[e]) \
                * self.escape_angle
            flat = np.hypot(rel[:, 0], rel[:, 1]) / size
            turned = pos[e] + self.escape_reach * np.column_stack(
                [flat * portable.cos(side), flat * portable.sin(side), rel[:, 2] / size])
            begins = np.flatnonzero(np.isnan(across[e, 0]) & (flat < STEEP))
            begins = begins[:max(1, ACROSS_CELLS // (SIDES * n))]  # the rest on later steps
            if len(begins):
                across[e[begins]] = _across(pos, e[begins], self.escape_reach,
                                            problem.bounds)
            fixed = ~np.isnan(across[e, 0])
            turned[fixed] = across[e[fixed]]
            anchors = anchors.copy()
            anchors[e] = turned
        return anchors, dataclasses.replace(state, across=across)


def _across(positions: np.ndarray, rows: np.ndarray, reach: float, bounds: np.ndarray
            ) -> np.ndarray:
    """(K, 3) m: for the UAVs `rows` (K,) int of positions (N, 3) m, the point `reach` m
    away level in the one of `SIDES` horizontal directions whose end has the most room: the
    least sum over the other UAVs of 1 / gap² (the first such on a tie; ends outside the
    workspace bounds (3, 2) m last)."""
    fan = 2.0 * np.pi * np.arange(SIDES) / SIDES
    ends = positions[rows, None, :] + reach * np.stack(
        [portable.cos(fan), portable.sin(fan), np.zeros(SIDES)], axis=1)[None]  # (K, S, 3)
    gap = np.linalg.norm(ends[:, :, None, :] - positions[None, None, :, :], axis=3)
    gap[np.arange(len(rows)), :, rows] = np.inf  # (K, S, N) m: a UAV's own end is no gap
    crowd = np.sum(1.0 / np.maximum(gap, 1e-9) ** 2, axis=2)  # (K, S) 1/m²
    inside = np.all((ends >= bounds[:, 0]) & (ends <= bounds[:, 1]), axis=2)  # (K, S)
    best = np.argmin(np.where(inside, crowd, np.inf), axis=1)
    return ends[np.arange(len(rows)), best]


def _changing_speed(problem: StepProblem, last: np.ndarray | None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool, under acceleration limits: the UAVs whose speed changed by more than half
    of a τ over the last step (`last` (N,) m/s); and this step's speeds (N,) m/s."""
    assert problem.dynamics is not None
    v = problem.velocities
    speed = np.zeros(problem.size) if v is None else norms(v)
    if last is None or len(last) != len(speed):
        return np.zeros(problem.size, dtype=bool), speed
    return np.abs(speed - last) > 0.5 * problem.dynamics.change(problem.tau), speed
