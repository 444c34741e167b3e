"""The safe fallback of the EOSPP planner: a fixed set of simple controls, always tried.

The ES may end a step without a feasible candidate: its population is random and small,
and a state pushed inside a margin (wind, noise, a moving obstacle) makes most candidates
infeasible. Then the planner compares the ES best with a fixed set that needs no search:

- hover (every UAV at speed level 0);
- every UAV straight towards its target, at each speed level;
- every UAV straight away from its nearest threat (another UAV, an obstacle or a workspace
  wall), at each speed level (a UAV with no threat within reach flies towards its target);

and improves the best of them by a few rounds of single-UAV changes among the same simple
options (plus the two headings at right angles to "away", which slide along a wall; a UAV
that starts the step inside a margin also tries RING evenly spaced headings at each speed
level, since between threats on two sides "away from the nearest" can lead into the other
one). The result is ranked by Deb's rules on the configured hard constraints, ties broken
by the violation measured the other way (end points for the swept check, and vice versa), so
that a UAV already inside a margin moves out of it rather than anywhere the start point
allows.

The planner may hand `choose` the step's problem posed with the drift its disturbance
observer measured (`eospp.planners.disturbance`), so that hover is judged by where the wind
takes it.

In a static world without wind the swarm starts feasible, and hover keeps it so: the
fallback then always finds a feasible candidate, and the closed loop never violates a
separation or clearance (tests/test_safety.py).

With acceleration limits (`[dynamics]`) "hover" commands zero, which the plant flies as
braking at the full rate along the current velocity; the step problem then requires every
candidate to leave that manoeuvre collision-free from its end state, so hover is again
feasible at every step (docs/dynamics.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from eospp.geometry.deb import deb_key, deb_order
from eospp.geometry.heading import TWO_PI, heading_of, wrap_heading
from eospp.optimizers.budget import Deadline
from eospp.problem.step import CollisionCheck, Evaluation, StepProblem

REPAIR_ROUNDS = 8  # rounds of single-UAV changes, each one vectorised evaluation
RING = 16  # headings (every 22.5°) a UAV inside a margin also tries at each speed level
RING_UAVS = 32  # at most this many UAVs (the deepest inside a margin) try them: a round of a
# large swarm costs (movable · 13 + RING_UAVS · 3 · RING) candidates of N UAVs each
TIE = 1e-9  # m: violations closer than this rank as equal
CHUNK_UAVS = 30_000  # UAV-candidates a repair round evaluates between deadline checks
# (~5 ms): a round of a large swarm is ~N · 13 candidates of N UAVs, seconds at N = 1,000


@dataclass(frozen=True, eq=False)
class Fallback:
    """The chosen controls and how they score."""

    levels: np.ndarray  # (N,) int
    headings: np.ndarray  # (N,) float, rad in [0, 2π)
    violation: float  # m, configured hard constraints (0: feasible)
    log_fitness: float
    source: str  # which candidate won: "es", "hover", "towards", "away", "repair"
    evaluations: int  # candidates evaluated by the fallback

    @property
    def feasible(self) -> bool:
        return self.violation <= 0.0


def heading_to_targets(problem: StepProblem) -> np.ndarray:
    """(N,) float, rad: straight towards each UAV's target (0 when on it)."""
    return heading_of(problem.targets - problem.positions)


def _threats(problem: StepProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every UAV's threats: (T,) int UAV, (T,) float gap (m), (T, 2) unit vector away.

    A threat is another UAV (gap to the pair's separation), an obstacle (gap to its radius
    plus clearance, at its position mid-step) or a workspace wall (gap to the wall); away
    from a wall is its inward normal. A negative gap: the UAV starts the step inside that
    margin.
    """
    p = problem.positions
    n = len(p)
    (x0, x1), (y0, y1) = problem.bounds
    uav = [np.tile(np.arange(n), 4)]
    gap = [np.concatenate([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]])]
    unit = [np.repeat([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], n, axis=0)]
    i, j = problem.pair_i, problem.pair_j
    if len(i):
        rel = p[i] - p[j]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        u = rel / np.maximum(dist, 1e-12)[:, None]
        uav += [i, j]
        gap += [dist - problem.pair_separation(i, j)] * 2
        unit += [u, -u]
    if len(problem.near_uav):
        k, o = problem.near_uav, problem.near_obstacle
        centre = problem.obstacle_centers[o] + 0.5 * problem.tau * problem.obstacle_velocities[o]
        rel = p[k] - centre
        dist = np.hypot(rel[:, 0], rel[:, 1])
        uav.append(k)
        gap.append(dist - problem.obstacle_radii[o] - problem.obstacle_clearance[o])
        unit.append(rel / np.maximum(dist, 1e-12)[:, None])
    return np.concatenate(uav), np.concatenate(gap), np.vstack(unit)


def heading_away_from_threat(problem: StepProblem) -> np.ndarray:
    """(N,) float, rad: straight away from each UAV's nearest threat (smallest gap)."""
    uav, gap, unit = _threats(problem)
    order = np.lexsort((gap, uav))  # by UAV, nearest threat first
    _, first = np.unique(uav[order], return_index=True)
    return heading_of(unit[order[first]])


def _inside_a_margin(problem: StepProblem, limit: int) -> np.ndarray:
    """UAVs that start the step inside a separation or clearance margin (sorted indices):
    the `limit` deepest inside (by their most negative gap) if there are more."""
    uav, gap, _ = _threats(problem)
    uav, gap = uav[gap < 0.0], gap[gap < 0.0]
    order = np.lexsort((gap, uav))  # by UAV, deepest first
    uav, first = np.unique(uav[order], return_index=True)
    deepest = np.argsort(gap[order][first], kind="stable")[:limit]
    return np.sort(uav[deepest])


def fixed_set(problem: StepProblem, towards: np.ndarray | None = None,
              away: np.ndarray | None = None, movable: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The whole-swarm candidates always tried: (K, N) levels, (K, N) headings, names.

    towards, away: (N,) headings, movable: UAV indices, computed here when not given.
    """
    n = problem.size
    n_levels = len(problem.speed_levels)
    towards = heading_to_targets(problem) if towards is None else towards
    away = heading_away_from_threat(problem) if away is None else away
    far = np.ones(n, dtype=bool)
    far[_movable(problem) if movable is None else movable] = False
    away = np.where(far, towards, away)  # a UAV with nothing near flies on to its target
    levels = [np.zeros(n, dtype=np.int64)]
    headings = [towards]
    names = ["hover"]
    for name, h in (("towards", towards), ("away", away)):
        for level in range(1, n_levels):
            levels.append(np.full(n, level, dtype=np.int64))
            headings.append(h)
            names.append(name)
    return np.array(levels), np.array(headings), names


def _options(problem: StepProblem, towards: np.ndarray, away: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per-UAV simple options: (K, N) levels and headings (hover, towards, away, sideways)."""
    n = problem.size
    levels, headings = [np.zeros(n, dtype=np.int64)], [towards]
    for level in range(1, len(problem.speed_levels)):
        for h in (towards, away, away + 0.5 * math.pi, away - 0.5 * math.pi):
            levels.append(np.full(n, level, dtype=np.int64))
            headings.append(wrap_heading(h))
    return np.array(levels), np.array(headings)


def _ring(problem: StepProblem) -> tuple[np.ndarray, np.ndarray]:
    """RING evenly spaced headings at every speed level but hover: (K, N) levels, headings.

    For a UAV inside a margin, where the escape from one threat may lead into another
    (between two obstacles closing in, in a crowd), and "away from the nearest" is no
    escape."""
    n, n_levels = problem.size, len(problem.speed_levels)
    levels = np.repeat(np.arange(1, n_levels), RING)
    headings = np.tile(np.arange(RING) * (TWO_PI / RING), n_levels - 1)
    return (np.repeat(levels[:, None], n, axis=1).astype(np.int64),
            np.repeat(headings[:, None], n, axis=1))


def _core_check(problem: StepProblem) -> StepProblem:
    """The same step with the margins taken away: obstacle discs themselves (clearance 0)
    and UAVs within half of d_uav (a mixed swarm: half of each pair's separation), measured
    over the whole motion (swept). A candidate that violates this predicts a collision, not
    just a margin breach."""
    radii = None if problem.uav_radii is None else 0.5 * problem.uav_radii
    return dataclasses.replace(problem, collision_check=CollisionCheck.SWEPT,
                               d_uav=0.5 * problem.d_uav, uav_radii=radii,
                               separation_margin=0.5 * problem.separation_margin,
                               obstacle_clearance=np.zeros_like(problem.obstacle_clearance))


def _rounded(violation: np.ndarray) -> np.ndarray:
    return np.where(violation <= 0.0, 0.0, np.round(violation / TIE) * TIE)


def _order(core: np.ndarray, primary: np.ndarray, endpoint: np.ndarray,
           log_fitness: np.ndarray) -> np.ndarray:
    """Candidates best first, from their violations under the core, primary and end-point
    checks and their log fitness ((P,) each): Deb's rules on the primary check, infeasible
    candidates refined first by the core violation (those predicting no collision first),
    then by the end-point violation, which rewards leaving a margin a UAV is already inside
    (a swept violation cannot shrink below its value at the start of the step). Violations
    within TIE rank as equal."""
    return deb_order(log_fitness, _rounded(primary), _rounded(core), _rounded(endpoint))


def _key(core: Evaluation, primary: Evaluation, endpoint: Evaluation, k: int
         ) -> tuple[float, ...]:
    """Candidate k's sort key, as `_order` ranks it (smaller is better)."""
    r = _rounded(np.array([primary.violation[k], core.violation[k], endpoint.violation[k]]))
    return deb_key(float(primary.log_fitness[k]), *map(float, r))


def _movable(problem: StepProblem) -> np.ndarray:
    """UAVs whose controls can change any violation: near another UAV, an obstacle or a wall."""
    n = problem.size
    near = np.zeros(n, dtype=bool)
    near[problem.pair_i] = True
    near[problem.pair_j] = True
    near[problem.near_uav] = True
    reach = problem.reach
    (x0, x1), (y0, y1) = problem.bounds
    p = problem.positions
    near |= ((p[:, 0] - x0 < reach) | (x1 - p[:, 0] < reach)
             | (p[:, 1] - y0 < reach) | (y1 - p[:, 1] < reach))
    return np.flatnonzero(near)


def choose(problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
           deadline: Deadline | None = None) -> Fallback:
    """The best of the ES answer (levels, headings: (N,)) and the fixed set, then repaired.

    deadline: the step's (None: no time limit); once it has passed no further repair round
    or chunk starts (the fixed set itself is always evaluated: one vectorised evaluation).
    """
    deadline = deadline or Deadline.never()
    core = _core_check(problem)
    endpoint = dataclasses.replace(problem, collision_check=CollisionCheck.ENDPOINT)
    towards, away = heading_to_targets(problem), heading_away_from_threat(problem)
    movable = _movable(problem)
    fl, fh, names = fixed_set(problem, towards, away, movable)
    cand_l = np.vstack([np.asarray(levels, dtype=np.int64)[None, :], fl])
    cand_h = np.vstack([np.asarray(headings, dtype=float)[None, :], fh])
    names = ["es", *names]
    e0, e1, e2 = (p.evaluate(cand_l, cand_h) for p in (core, problem, endpoint))
    evaluations = len(cand_l)
    k = int(_order(e0.violation, e1.violation, e2.violation, e1.log_fitness)[0])
    best_l, best_h = cand_l[k].copy(), cand_h[k].copy()
    best_key = _key(e0, e1, e2, k)
    best_v, best_f = float(e1.violation[k]), float(e1.log_fitness[k])
    source = names[k]

    if best_v > 0.0 and len(movable):
        opt_l, opt_h = _options(problem, towards, away)
        ring_l, ring_h = _ring(problem)
        n_opt, n_ring = len(opt_l), len(ring_l)
        opt_l, opt_h = np.vstack([opt_l, ring_l]), np.vstack([opt_h, ring_h])
        inside = np.intersect1d(_inside_a_margin(problem, RING_UAVS), movable)
        # (UAV, option) pairs: the simple options for every movable UAV, the ring as well
        # for those inside a margin.
        uav = np.concatenate([np.repeat(movable, n_opt), np.repeat(inside, n_ring)])
        opt = np.concatenate([np.tile(np.arange(n_opt), len(movable)),
                              np.tile(np.arange(n_opt, n_opt + n_ring), len(inside))])
        rows = len(uav)
        chunk = max(1, CHUNK_UAVS // problem.size)
        for _ in range(REPAIR_ROUNDS):
            if deadline.passed():
                break
            # Every single-UAV change among the options, a chunk of rows per evaluation,
            # the deadline checked between chunks; the best of the rows evaluated wins, as
            # `_order` ranks them (each chunk's first, then the first of those).
            keys, winners = [], []
            for start in range(0, rows, chunk):
                if start and deadline.passed():
                    break
                sel = slice(start, min(start + chunk, rows))
                m = sel.stop - sel.start
                trial_l = np.repeat(best_l[None, :], m, axis=0)
                trial_h = np.repeat(best_h[None, :], m, axis=0)
                r, u = np.arange(m), uav[sel]
                trial_l[r, u] = opt_l[opt[sel], u]
                trial_h[r, u] = opt_h[opt[sel], u]
                t0, t1, t2 = (p.evaluate(trial_l, trial_h) for p in (core, problem, endpoint))
                evaluations += m
                j = int(_order(t0.violation, t1.violation, t2.violation, t1.log_fitness)[0])
                keys.append(_key(t0, t1, t2, j))
                winners.append((trial_l[j].copy(), trial_h[j].copy(),
                                float(t1.violation[j]), float(t1.log_fitness[j])))
            if not keys:
                break
            w = min(range(len(keys)), key=keys.__getitem__)
            if not keys[w] < best_key:
                break
            best_key, (best_l, best_h, best_v, best_f) = keys[w], winners[w]
            source = "repair"
            if best_v <= 0.0:
                break
    return Fallback(levels=best_l, headings=wrap_heading(best_h), violation=best_v,
                    log_fitness=best_f, source=source, evaluations=evaluations)
