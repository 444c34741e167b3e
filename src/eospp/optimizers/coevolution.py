"""Cooperative coevolution over UAVs: the fast optimizer behind the `fast` preset.

The one-step problem (paper §III-A) is a sum over UAVs (distance to target) plus pair terms
(separation, clearance, their warning penalties). So a candidate control for one UAV can be
judged exactly by its own contribution, with every neighbour held at the current *context*
(the best full control vector so far): the change of the mean distance, of the penalty and
of the violation that this one change would cause. UAVs that share no pair term (one colour
class of the interaction graph) are improved at the same time, each by picking the best of
its own candidates; one sweep over all colour classes is one generation.

Each UAV's candidates are its context control, a fan of headings around its goal direction
at every speed level, and self-adapted Gaussian mutations of its context heading (MIES-style
log-normal step size per UAV). The context starts from the previous step's controls (warm
start) or straight at the goal at the speed that lands closest to it.

Differences from the paper's ES (documented in docs/performance.md): the distance term is
the length of the shortest path to the target around the observed obstacles' clearance
discs (equal to the Euclidean distance when nothing is in the way), so that a UAV in front
of an obstacle has a downhill direction around it; the hard constraints, the penalty and the
feasibility verdict (`StepProblem.evaluate`) are the paper's.

In 3D (`_Step3`) a control also has an elevation φ: the candidates add rings of
headings tilted above and below the goal direction and straight up and down, the mutations
move φ by the UAV's step size (reflected into [−π/2, π/2]), and the local terms are the 3D
step problem's (workspace in z, swept UAV pairs and spheres by the compiled
`kernels.local_terms_3d`, buildings by `min_distance_to_cylinder`), with φ as flown under
max_vertical_speed. The distance term is the straight one (the guided planner's anchors
route round buildings). A 2D step (`_Step`) has no elevation: none is drawn, moved or
scored.

The per-UAV models (`_Step`, `_Step3`), the settings and the colouring are in
`eospp.optimizers.sweep`; this module holds the generation loop and the escapes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eospp.geometry.deb import deb_key, deb_pick
from eospp.geometry.distance import norms
from eospp.geometry.heading import level_elevations
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.optimizers.sweep import CoevolutionConfig, _Step, _Step3, _Sweep
from eospp.optimizers.sweep import colour_classes as colour_classes  # imported from here too
from eospp.problem.fitness import log_fitness
from eospp.problem.step import StepProblem


@dataclass(frozen=True, eq=False)
class CoevolutionState:
    """What one step of the coevolution hands to the next (`OptimizeResult.state`)."""

    sigma: np.ndarray  # (N,) float, rad, per-UAV heading step sizes
    stall: np.ndarray  # (N,) int, consecutive steps hovered short of the target
    escape: np.ndarray  # (N,) int, escape steps left, signed by side


LOCAL_BLOCK = 128  # UAVs of a colour class scored in one call (`_local_in_blocks`)


class CoevolutionOptimizer:
    """Per-UAV selection with neighbours held at the context; see the module docstring."""

    def __init__(self, config: CoevolutionConfig | None = None):
        self.config = config or CoevolutionConfig()

    def minimize(self, problem: StepProblem, budget: Budget, rng: np.random.Generator,
                 warm_levels: np.ndarray | None = None,
                 warm_headings: np.ndarray | None = None,
                 sigma: np.ndarray | None = None, stall: np.ndarray | None = None,
                 escape: np.ndarray | None = None, deadline: Deadline | None = None,
                 warm_elevations: np.ndarray | None = None,
                 priority: np.ndarray | None = None,
                 seed: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None
                 ) -> OptimizeResult:
        """Improve the context until the budget is reached; return the best context seen.

        stall, escape: the previous step's `CoevolutionState.stall` and `.escape` (the
        escape from a local minimum spans steps); None starts them at zero. deadline: the
        step's deadline when a planner made it earlier (default: the budget's, from now).
        In 3D (a problem with (N, 3) positions) each control also has an elevation
        (`_Step3`); warm_elevations: (N,) float, rad, the previous step's (None: level).
        priority: (N,) float, with `config.right_of_way` > 0: who has the right of way
        (the larger; ties by the lower index), e.g. each UAV's way to go in m; None: none.
        2D only: a 3D step (`_Step3`) has no right-of-way term and ignores it.
        seed: one more whole context (levels, headings (N,) each, elevations (N,) in 3D,
        else None) that competes with the warm start, as the obvious candidates do (a
        planner's cheap plan, so that a budget cut short still starts from it)."""
        deadline = deadline or budget.deadline()
        clock = deadline.clock
        t0 = clock()
        c = self.config
        n = problem.size
        warm = warm_levels is not None and warm_headings is not None and len(warm_levels) == n
        hovering = np.asarray(warm_levels) == 0 if warm else None
        stall, escape = advance_escapes(problem, c, hovering, stall, escape, rng)
        # The two per-UAV models differ in their mathematics (3D: elevations, buildings,
        # no right of way), not only in their arrays' width: one is picked here.
        step: _Sweep = (_Step3(problem, c, escape) if problem.dimension == 3
                        else _Step(problem, c, hovering, escape, priority))
        if warm:
            levels = np.asarray(warm_levels, dtype=np.int64).copy()
            headings = np.asarray(warm_headings, dtype=float).copy()
            elevations = _copy(level_elevations(warm_elevations, n, problem.dimension))
        else:
            levels, headings = step.straight_level.copy(), step.goal_heading.copy()
            elevations = _copy(step.goal_elevation)
        sig = np.full(n, c.sigma0) if sigma is None or len(sigma) != n else sigma.copy()

        def key_of(mean_d: float, vio: float, pen: float) -> tuple[float, ...]:
            return deb_key(_objective(mean_d, pen, problem.penalty_weight, c.penalty_scale, n),
                           vio)

        t_check = clock()
        mean_d, vio, pen = step.totals(levels, headings, elevations)
        totals_time = clock() - t_check
        # What is left to do after the last sweep (the final check, about one `totals`) is
        # reserved out of the budget, twice over.
        tail = 2.0 * totals_time
        if budget.seconds is not None and not budget.cpu_time:
            tail += c.reserve * budget.seconds
        # The obvious candidates compete with the warm start: every UAV straight at its goal
        # (at the level that lands closest), and the whole swarm hovering (a swarm already
        # on its targets, or one that any move brings into a margin).
        for alt_levels in (step.straight_level, np.zeros(n, dtype=np.int64)):
            alt = step.totals(alt_levels, step.goal_heading, step.goal_elevation)
            if key_of(*alt) < key_of(mean_d, vio, pen):
                levels, headings = alt_levels.copy(), step.goal_heading.copy()
                elevations = _copy(step.goal_elevation)
                mean_d, vio, pen = alt
        if seed is not None:
            alt = step.totals(*seed)
            if key_of(*alt) < key_of(mean_d, vio, pen):
                levels = np.asarray(seed[0], dtype=np.int64).copy()
                headings = np.asarray(seed[1], dtype=float).copy()
                elevations = _copy(None if seed[2] is None else np.asarray(seed[2], dtype=float))
                mean_d, vio, pen = alt
        best_key, best_levels, best_headings = key_of(mean_d, vio, pen), levels.copy(), \
            headings.copy()
        best_elevations = _copy(elevations)
        # Before the first sweep is timed, expect it to cost half what evaluating a whole
        # context did, per candidate control (1.5 times this in the check below), and start
        # it when its smallest colour class fits: a sweep of a large swarm may be cut after
        # any class (anytime), so a budget too short for a whole sweep still improves some.
        per_uav = totals_time * step.n_candidates / (3.0 * max(n, 1))
        smallest = min((len(rows) for rows in step.classes), default=n)
        nit, nfev, last = 0, 2 * n, per_uav * smallest
        per_generation = n * step.n_candidates
        # A sweep is not started unless 1.5 times the last one still fits: a loaded machine
        # makes sweeps uneven, and the final check and the simulator need a moment too.
        stalled = 0  # sweeps in a row without a better best (`Budget.patience`)
        while (stop := budget.reached(deadline, nit, nfev, per_generation,
                                      1.5 * last + tail, stalled, sweeps=True)) is None:
            g0 = clock()
            partial = False
            for rows in step.classes:
                # A large swarm's sweep takes longer than a budget: a colour class is not
                # started unless 1.5 times what the last one took per UAV still fits (the
                # context stays a whole control vector after any class).
                if deadline.remaining() <= 1.5 * per_uav * len(rows) + tail:
                    partial = True
                    break
                c0 = clock()
                cand_l, cand_h, cand_e, new_sig = step.candidates(rows, levels, headings,
                                                                  elevations, sig, rng)
                dist, pen_i, vio_i = _local_in_blocks(step, rows, cand_l, cand_h, cand_e,
                                                      levels, headings, elevations)
                # Change of the swarm's totals if only this UAV switched to a candidate.
                d_m = (dist - dist[:, :1]) / n
                d_p = pen_i - pen_i[:, :1]
                d_v = vio_i - vio_i[:, :1]
                if c.penalty_scale is not None:
                    score = dist + (c.penalty_scale * problem.penalty_weight) * pen_i
                else:
                    score = log_fitness(mean_d + d_m,
                                        problem.penalty_weight * np.maximum(pen + d_p, 0.0))
                pick = deb_pick(score, vio + d_v)
                idx = np.arange(len(rows))
                levels[rows] = cand_l[idx, pick]
                headings[rows] = cand_h[idx, pick]
                if cand_e is not None:
                    assert elevations is not None  # 3D: both or neither
                    elevations[rows] = cand_e[idx, pick]
                sig[rows] = np.where(pick >= cand_h.shape[1] - c.samples, new_sig, sig[rows])
                mean_d += float(d_m[idx, pick].sum())
                pen = max(pen + float(d_p[idx, pick].sum()), 0.0)
                vio = max(vio + float(d_v[idx, pick].sum()), 0.0)
                nfev += cand_h.size
                per_uav = (clock() - c0) / len(rows)
            nit += 1
            mean_d, vio, pen = step.totals(levels, headings, elevations)  # exact, no drift
            key = key_of(mean_d, vio, pen)
            stalled = 0 if key < best_key else stalled + 1
            if key < best_key:
                best_key, best_levels, best_headings = key, levels.copy(), headings.copy()
                best_elevations = _copy(elevations)
            last = clock() - g0
            if partial:
                stop = "seconds"
                break
        final = problem.evaluate(best_levels[None, :], best_headings[None, :],
                                 None if best_elevations is None else best_elevations[None, :])
        return OptimizeResult(
            levels=best_levels,
            headings=best_headings,
            fun=best_key[-1],
            violation=float(final.violation[0]),
            nit=nit,
            nfev=nfev,
            wall_time=clock() - t0,
            message=stop,
            state=CoevolutionState(sigma=sig, stall=stall, escape=escape),
            elevations=best_elevations,
        )


def _local_in_blocks(step: _Sweep, rows: np.ndarray, cand_l: np.ndarray,
                     cand_h: np.ndarray, cand_e: np.ndarray | None, levels: np.ndarray,
                     headings: np.ndarray, elevations: np.ndarray | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`step.local` of a colour class, LOCAL_BLOCK UAVs at a time: each UAV's terms are its
    own (no pair term inside a class), so the result is the same as in one call, and a
    large class's (r, C, D) temporaries stay in the cache instead of growing with N."""
    if len(rows) <= LOCAL_BLOCK:
        return step.local(rows, cand_l, cand_h, cand_e, levels, headings, elevations)
    parts = [step.local(rows[s:s + LOCAL_BLOCK], cand_l[s:s + LOCAL_BLOCK],
                        cand_h[s:s + LOCAL_BLOCK],
                        None if cand_e is None else cand_e[s:s + LOCAL_BLOCK], levels,
                        headings, elevations) for s in range(0, len(rows), LOCAL_BLOCK)]
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))  # type: ignore


def advance_escapes(pb: StepProblem, c: CoevolutionConfig, hovering: np.ndarray | None,
                    stall: np.ndarray | None, escape: np.ndarray | None,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Advance the per-UAV stall counters and escape timers by one step.

    hovering: (N,) bool, the UAVs that made no progress last step (None: not known; the
    counters only tick down). A UAV stuck `c.stall_steps` steps in a row farther than one
    step from its target gets an escape of `c.escape_steps` steps, signed by the side
    (drawn from rng). Returns (stall, escape), (N,) int each. Shared with the guided
    planner's deadlock resolution (`eospp.planners.stages.escape`)."""
    n = pb.size
    stall = np.zeros(n, np.int64) if stall is None or len(stall) != n else stall.copy()
    escape = np.zeros(n, np.int64) if escape is None or len(escape) != n else escape - np.sign(
        escape)
    if hovering is None:
        return stall, escape
    reach = float(pb.speed_levels.max()) * pb.tau
    rel = pb.targets - pb.positions
    short = norms(rel) > reach
    stall = np.where(hovering & short & (escape == 0), stall + 1, 0)
    start = np.flatnonzero(stall >= c.stall_steps)
    if len(start):
        escape[start] = c.escape_steps * rng.choice(np.array([-1, 1]), len(start))
        stall[start] = 0
    return stall, escape


_escapes = advance_escapes  # the name tests/planners/test_fast.py pins


def _copy(elevations: np.ndarray | None) -> np.ndarray | None:
    """A copy of (N,) elevations, rad (None, a 2D context's, stays None)."""
    return None if elevations is None else elevations.copy()


def _objective(mean_d: float, penalty: float, weight: float, scale: float | None = None,
               n: int = 1) -> float:
    """What a context is ranked by among equal violations: the paper's log fitness, or with
    `scale` the separable sum of distances plus scale·w_p·P."""
    if scale is not None:
        return n * mean_d + scale * weight * penalty
    return float(log_fitness(mean_d, weight * penalty))

