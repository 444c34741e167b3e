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
allows. Before those, an infeasible candidate that keeps the swarm's own invariant ranks
ahead of one that does not: every margin over the step, and under `[dynamics]` the braking
manoeuvre clear of the other UAVs and the static obstacles, but not of the moving ones
(nor the way out). A disc closing on a braking UAV makes every candidate infeasible; the
UAV must flee it, and the least total violation alone trades the UAV pairs' braking
margin for less of the disc's (crowd-2-dynamics, ranked so: 13 steps without a feasible
candidate, then a pair at 1.497 m of d_uav = 1.5 m).

The planner may hand `choose` the step's problem posed with the drift its disturbance
observer measured (`eospp.planners.disturbance`), so that hover is judged by where the wind
takes it. In 3D the fixed set then also holds the swarm's ground track still (`holds`):
every UAV into the drift at the elevation that cancels it, the swarm climbing (or sinking)
alike, which keeps every pair's distance and every building's horizontal one; in 2D no
speed level need match the drift, and nothing holds still.

In a static world without wind the swarm starts feasible, and hover keeps it so: the
fallback then always finds a feasible candidate, and the closed loop never violates a
separation or clearance (tests/planners/test_safety.py).

With acceleration limits (`[dynamics]`) "hover" commands zero, which the plant flies as
braking at the full rate along the current velocity; the step problem then requires every
candidate to leave that manoeuvre collision-free from its end state, so hover is again
feasible at every step (docs/dynamics.md).

In 3D every candidate also has an elevation per UAV: "towards" and "away" are 3D directions
(towards the target, away from the nearest UAV, sphere, cylinder or any of the six faces of
the workspace), then clipped by max_vertical_speed as every command is
(`StepProblem.flown_elevations`); hover is always in the set. The repair's sideways options
are the two horizontal right angles to "away" plus straight up and down (which slide along
a wall or over a roof), and the ring is RING level headings plus up and down.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from eospp import portable
from eospp.geometry.deb import deb_key, deb_order
from eospp.geometry.distance import (
    cylinder_distance,
    endpoint_distance,
    min_distance_over_step,
    min_distance_to_cylinder,
    norms,
)
from eospp.geometry.heading import (
    TWO_PI,
    angles,
    control_angles,
    heading_of,
    level_elevations,
    wrap_heading,
)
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
    source: str  # which candidate won: "es", "hover", "towards", "away", "hold", "repair"
    evaluations: int  # candidates evaluated by the fallback
    elevations: np.ndarray | None = None  # (N,) float, rad, 3D only (unclipped)
    fixed: int = 0  # of the evaluations, the ES answer's and the fixed set's (the rest:
    # repair rounds)

    @property
    def feasible(self) -> bool:
        return self.violation <= 0.0


def heading_to_targets(problem: StepProblem) -> np.ndarray:
    """(N,) float, rad: straight towards each UAV's target (0 when on it)."""
    return heading_of(problem.targets - problem.positions)


def _threats(problem: StepProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every UAV's threats: (T,) int UAV, (T,) float gap (m), (T, D) unit vector away.

    A threat is another UAV (gap to the pair's separation), an obstacle (gap to its radius
    plus clearance, at its position mid-step), a cylinder in 3D (gap to its clearance;
    away: from its closest surface point) or a workspace wall (gap to the wall); away from
    a wall is its inward normal. A negative gap: the UAV starts the step inside that margin.
    """
    p = problem.positions
    n, dim = p.shape
    eye = np.eye(dim)
    uav = [np.tile(np.arange(n), 2 * dim)]
    gap = [np.concatenate([g for k, (lo, hi) in enumerate(problem.bounds)
                           for g in (p[:, k] - lo, hi - p[:, k])])]
    unit = [np.repeat([sign * eye[k] for k in range(dim) for sign in (1.0, -1.0)], n, axis=0)]
    i, j = problem.pair_i, problem.pair_j
    if len(i):
        rel = p[i] - p[j]
        dist = norms(rel)
        u = rel / np.maximum(dist, 1e-12)[:, None]
        uav += [i, j]
        gap += [dist - problem.pair_separation(i, j)] * 2
        unit += [u, -u]
    if len(problem.near_uav):
        k, o = problem.near_uav, problem.near_obstacle
        centre = problem.obstacle_centers[o] + 0.5 * problem.tau * problem.obstacle_velocities[o]
        rel = p[k] - centre
        dist = norms(rel)
        uav.append(k)
        gap.append(dist - problem.obstacle_radii[o] - problem.obstacle_clearance[o])
        unit.append(rel / np.maximum(dist, 1e-12)[:, None])
    if problem.near_cylinder_uav is not None and len(problem.near_cylinder_uav):
        k, c = problem.near_cylinder_uav, problem.near_cylinder
        assert c is not None  # with near_cylinder_uav
        uav.append(k)
        g, u = _away_from_cylinders(problem, k, c)
        gap.append(g)
        unit.append(u)
    return np.concatenate(uav), np.concatenate(gap), np.vstack(unit)


def _away_from_cylinders(problem: StepProblem, k: np.ndarray, c: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Gap to the clearance (K,) m and unit vector away (K, 3) of UAVs k from cylinders c:
    from the closest point of the surface outside, out through the nearest face inside."""
    assert problem.cylinder_centers is not None and problem.cylinder_radii is not None
    assert problem.cylinder_z is not None
    rel = problem.positions[k] - np.column_stack([problem.cylinder_centers[c],
                                                  np.zeros(len(c))])
    radius, (bottom, top) = problem.cylinder_radii[c], problem.cylinder_z[c].T
    rho = np.hypot(rel[:, 0], rel[:, 1])
    out = np.column_stack([rel[:, :2] / np.maximum(rho, 1e-12)[:, None], np.zeros(len(k))])
    out[rho <= 1e-12] = (1.0, 0.0, 0.0)
    radial = rho - radius
    above, below = rel[:, 2] - top, bottom - rel[:, 2]
    vertical = np.maximum(above, below)
    up = np.where(above >= below, 1.0, -1.0)
    away = (np.maximum(radial, 0.0)[:, None] * out
            + (np.maximum(vertical, 0.0) * up)[:, None] * np.array([0.0, 0.0, 1.0]))
    size = np.linalg.norm(away, axis=1)
    inside = size <= 1e-12  # in (or on) the solid: out through the nearest face
    face = np.where((radial >= vertical)[:, None], out,
                    up[:, None] * np.array([0.0, 0.0, 1.0]))
    away = np.where(inside[:, None], face, away / np.maximum(size, 1e-12)[:, None])
    gap = cylinder_distance(rel, radius, bottom, top) - problem.cylinder_clearance
    return gap, away


def _away_unit(problem: StepProblem) -> np.ndarray:
    """(N, D) float: the unit vector away from each UAV's nearest threat (smallest gap)."""
    uav, gap, unit = _threats(problem)
    order = np.lexsort((gap, uav))  # by UAV, nearest threat first
    _, first = np.unique(uav[order], return_index=True)
    return unit[order[first]]


def heading_away_from_threat(problem: StepProblem) -> np.ndarray:
    """(N,) float, rad: straight away from each UAV's nearest threat (smallest gap); in 3D
    the heading of that direction (`direction_away_from_threat` gives its elevation)."""
    return heading_of(_away_unit(problem))


def direction_away_from_threat(problem: StepProblem) -> tuple[np.ndarray, np.ndarray | None]:
    """Heading and elevation (N,) rad straight away from each UAV's nearest threat
    (elevation None in 2D)."""
    return angles(_away_unit(problem))


def direction_to_targets(problem: StepProblem) -> tuple[np.ndarray, np.ndarray | None]:
    """Heading and elevation (N,) rad straight towards each UAV's target (0 when on it;
    elevation None in 2D)."""
    return angles(problem.targets - problem.positions)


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

    towards, away: (N,) headings, movable: UAV indices, computed here when not given. In 3D
    `fixed_set_elevations` gives the candidates' (K, N) elevations, from the towards and
    away elevations (N,) each.
    """
    n = problem.size
    n_levels = len(problem.speed_levels)
    towards = heading_to_targets(problem) if towards is None else towards
    away = heading_away_from_threat(problem) if away is None else away
    far = _far(problem, movable)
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


def fixed_set_elevations(problem: StepProblem, towards: np.ndarray, away: np.ndarray,
                         movable: np.ndarray | None = None) -> np.ndarray:
    """(K, N) float, rad: the elevations of `fixed_set`'s candidates in 3D, from the
    towards and away elevations (N,) (hover: towards; a UAV with nothing near: towards)."""
    away = np.where(_far(problem, movable), towards, away)
    rows = [towards]
    for e in (towards, away):
        rows += [e] * (len(problem.speed_levels) - 1)
    return np.array(rows)


def holds(problem: StepProblem, drift: np.ndarray | None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole-swarm candidates that hold the swarm's ground track still against a
    drift in 3D: (K, N) levels, headings and elevations, K = 2 (climbing, sinking) or 0.

    drift: (3,) float, m/s, the drift `problem` is posed in (its frame drifts with it;
    None: none). Every UAV flies its slowest level s with |w_h| <= s and
    s² − |w_h|² <= v_z,max² into the horizontal drift w_h, at the elevation whose
    horizontal part cancels it, s cos φ = |w_h|: the whole swarm then moves straight up
    (or down) alike, so every pair keeps its distance and every building its horizontal
    one, which a step that held the margins keeps holding (hover, in a drift, is blown
    into them). None where one speed table is not every UAV's, the step is planar, or no
    level fits."""
    empty = (np.zeros((0, problem.size), dtype=np.int64), np.zeros((0, problem.size)),
             np.zeros((0, problem.size)))
    climb = problem.max_vertical_speed
    if drift is None or problem.dimension != 3 or problem.speed_table is not None or (
            climb is not None and np.ndim(climb) != 0):
        return empty
    across = float(np.hypot(drift[0], drift[1]))
    top = np.inf if climb is None else float(climb)
    speeds = problem.speed_levels
    fits = np.flatnonzero((speeds >= across) & (speeds > 0.0)
                          & (speeds * speeds - across * across <= top * top))
    if not len(fits):
        return empty
    level = int(fits[np.argmin(speeds[fits])])
    phi = portable.acos_scalar(min(across / float(speeds[level]), 1.0))
    n = problem.size
    heading = portable.atan2_scalar(-float(drift[1]), -float(drift[0])) if across > 0.0 \
        else 0.0
    return (np.full((2, n), level, dtype=np.int64), np.full((2, n), wrap_heading(heading)),
            np.array([np.full(n, phi), np.full(n, -phi)]))


def _far(problem: StepProblem, movable: np.ndarray | None) -> np.ndarray:
    """(N,) bool: UAVs that no control can bring into a violation (not `_movable`)."""
    far = np.ones(problem.size, dtype=bool)
    far[_movable(problem) if movable is None else movable] = False
    return far


def _options(problem: StepProblem, towards: np.ndarray, away: np.ndarray,
             elevations: tuple[np.ndarray, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Per-UAV simple options: (K, N) levels, headings and (3D, else None) elevations:
    hover, towards, away, sideways (and in 3D straight up and down). elevations: the
    towards and away elevations (N,) in 3D."""
    n = problem.size
    levels, headings = [np.zeros(n, dtype=np.int64)], [towards]
    for level in range(1, len(problem.speed_levels)):
        for h in (towards, away, away + 0.5 * math.pi, away - 0.5 * math.pi):
            levels.append(np.full(n, level, dtype=np.int64))
            headings.append(wrap_heading(h))
    if elevations is None:
        return np.array(levels), np.array(headings), None
    up, zero = np.full(n, 0.5 * math.pi), np.zeros(n)
    phi = [elevations[0]]
    for _ in range(1, len(problem.speed_levels)):
        phi += [elevations[0], elevations[1], zero, zero]
    for level in range(1, len(problem.speed_levels)):
        levels += [np.full(n, level, dtype=np.int64)] * 2
        headings += [towards, towards]
        phi += [up, -up]
    return np.array(levels), np.array(headings), np.array(phi)


def _ring(problem: StepProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """RING evenly spaced headings at every speed level but hover: (K, N) levels, headings
    and (3D: level, then straight up and down at each speed level; else None) elevations.

    For a UAV inside a margin, where the escape from one threat may lead into another
    (between two obstacles closing in, in a crowd), and "away from the nearest" is no
    escape."""
    n, n_levels = problem.size, len(problem.speed_levels)
    moving = np.arange(1, n_levels)
    # the ring is level; each control angle past the heading adds its two ends at every
    # moving level (3D: straight up, then down; a planar control has none)
    ends = [end for angle in control_angles(problem.dimension)[1:]
            for end in (angle.high, angle.low)]
    levels = np.concatenate([np.repeat(moving, RING), np.repeat(moving, len(ends))])
    headings = np.concatenate([np.tile(np.arange(RING) * (TWO_PI / RING), n_levels - 1),
                               np.zeros(len(ends) * (n_levels - 1))])
    phi = level_elevations(np.concatenate([np.zeros(RING * (n_levels - 1)),
                                           np.tile(ends, n_levels - 1)]), n, problem.dimension)
    return (np.repeat(levels[:, None], n, axis=1).astype(np.int64),
            np.repeat(headings[:, None], n, axis=1),
            None if phi is None else np.repeat(phi[:, None], n, axis=1))


def _core_check(problem: StepProblem) -> StepProblem:
    """The same step with the margins taken away: obstacle discs themselves (clearance 0)
    and UAVs within half of d_uav (a mixed swarm: half of each pair's separation), measured
    over the whole motion (swept). A candidate that violates this predicts a collision, not
    just a margin breach; no way out after the step (`StepProblem.way_out`)."""
    radii = None if problem.uav_radii is None else 0.5 * problem.uav_radii
    return dataclasses.replace(problem, collision_check=CollisionCheck.SWEPT, way_out=None,
                               d_uav=0.5 * problem.d_uav, uav_radii=radii,
                               separation_margin=0.5 * problem.separation_margin,
                               obstacle_clearance=np.zeros_like(problem.obstacle_clearance),
                               cylinder_clearance=0.0)


def _rounded(violation: np.ndarray) -> np.ndarray:
    return np.where(violation <= 0.0, 0.0, np.round(violation / TIE) * TIE)


def _own_check(problem: StepProblem) -> StepProblem:
    """The same step with the swarm's own invariant alone: no way out, and under
    dynamics no moving obstacle's braking term."""
    return dataclasses.replace(problem, way_out=None, brake_for_moving=False)


def _order(core: np.ndarray, primary: np.ndarray, endpoint: np.ndarray, own: np.ndarray,
           log_fitness: np.ndarray) -> np.ndarray:
    """Candidates best first, from their violations under the core, primary, end-point and
    own checks and their log fitness ((P,) each): Deb's rules on the primary check,
    infeasible candidates refined first by whether they keep the own check (`_own_check`),
    then by the core violation (those predicting no collision first), then by
    the end-point violation, which rewards leaving a margin a UAV is already inside (a
    swept violation cannot shrink below its value at the start of the step). Violations
    within TIE rank as equal."""
    return deb_order(log_fitness, _rounded(primary), _breaks(own), _rounded(core),
                     _rounded(endpoint))


def _breaks(own: np.ndarray) -> np.ndarray:
    """1.0 where the own check's violation is above TIE, else 0.0."""
    return (_rounded(own) > 0.0).astype(float)


def _key(core: Evaluation, primary: Evaluation, endpoint: Evaluation, own: Evaluation,
         k: int) -> tuple[float, ...]:
    """Candidate k's sort key, as `_order` ranks it (smaller is better)."""
    r = _rounded(np.array([primary.violation[k], core.violation[k], endpoint.violation[k]]))
    return deb_key(float(primary.log_fitness[k]), r[0],
                   float(_breaks(own.violation[k:k + 1])[0]), *map(float, r[1:]))


def _movable(problem: StepProblem) -> np.ndarray:
    """UAVs whose controls can change any violation: near another UAV, an obstacle or a wall."""
    n = problem.size
    near = np.zeros(n, dtype=bool)
    near[problem.pair_i] = True
    near[problem.pair_j] = True
    near[problem.near_uav] = True
    if problem.near_cylinder_uav is not None:
        near[problem.near_cylinder_uav] = True
    reach = problem.reach
    p = problem.positions
    for k, (lo, hi) in enumerate(problem.bounds):
        near |= (p[:, k] - lo < reach) | (hi - p[:, k] < reach)
    return np.flatnonzero(near)


def choose(problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
           deadline: Deadline | None = None, elevations: np.ndarray | None = None,
           drift: np.ndarray | None = None) -> Fallback:
    """The best of the ES answer (levels, headings: (N,); in 3D elevations (N,), None:
    level) and the fixed set, then repaired. drift: (D,) float, m/s, the drift the problem
    is posed in (None: none); in 3D the fixed set then also holds still (`holds`).

    deadline: the step's (None: no time limit); once it has passed no further repair round
    or chunk starts (the fixed set itself is always evaluated: one vectorised evaluation).
    """
    deadline = deadline or Deadline.never()
    core = _core_check(problem)
    endpoint = dataclasses.replace(problem, collision_check=CollisionCheck.ENDPOINT)
    own = _own_check(problem)
    (towards, towards_e), (away, away_e) = (direction_to_targets(problem),
                                            direction_away_from_threat(problem))
    elevations = level_elevations(elevations, problem.size, problem.dimension)
    pair = (towards_e, away_e) if towards_e is not None and away_e is not None else None
    movable = _movable(problem)
    fl, fh, names = fixed_set(problem, towards, away, movable)
    cand_l = np.vstack([np.asarray(levels, dtype=np.int64)[None, :], fl])
    cand_h = np.vstack([np.asarray(headings, dtype=float)[None, :], fh])
    cand_e = None if pair is None else np.vstack([
        np.asarray(elevations, dtype=float)[None, :],
        fixed_set_elevations(problem, *pair, movable)])
    names = ["es", *names]
    hold_l, hold_h, hold_e = holds(problem, drift)
    if len(hold_l) and cand_e is not None:
        cand_l, cand_h = np.vstack([cand_l, hold_l]), np.vstack([cand_h, hold_h])
        cand_e = np.vstack([cand_e, hold_e])
        names += ["hold"] * len(hold_l)
    e0, e1, e2, e3 = (p.evaluate(cand_l, cand_h, cand_e)
                      for p in (core, problem, endpoint, own))
    evaluations = fixed = len(cand_l)
    k = int(_order(e0.violation, e1.violation, e2.violation, e3.violation,
                   e1.log_fitness)[0])
    best_l, best_h = cand_l[k].copy(), cand_h[k].copy()
    best_e = None if cand_e is None else cand_e[k].copy()
    best_key = _key(e0, e1, e2, e3, k)
    best_v, best_f = float(e1.violation[k]), float(e1.log_fitness[k])
    source = names[k]

    if best_v > 0.0 and len(movable):
        opt_l, opt_h, opt_e = _options(problem, towards, away, pair)
        ring_l, ring_h, ring_e = _ring(problem)
        n_opt, n_ring = len(opt_l), len(ring_l)
        opt_l, opt_h = np.vstack([opt_l, ring_l]), np.vstack([opt_h, ring_h])
        if opt_e is not None and ring_e is not None:
            opt_e = np.vstack([opt_e, ring_e])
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
                trial_e = None
                if best_e is not None and opt_e is not None:
                    trial_e = np.repeat(best_e[None, :], m, axis=0)
                    trial_e[r, u] = opt_e[opt[sel], u]
                t0, t1, t2, t3 = (p.evaluate(trial_l, trial_h, trial_e)
                                  for p in (core, problem, endpoint, own))
                evaluations += m
                j = int(_order(t0.violation, t1.violation, t2.violation, t3.violation,
                               t1.log_fitness)[0])
                keys.append(_key(t0, t1, t2, t3, j))
                winners.append((trial_l[j].copy(), trial_h[j].copy(),
                                None if trial_e is None else trial_e[j].copy(),
                                float(t1.violation[j]), float(t1.log_fitness[j])))
            if not keys:
                break
            w = min(range(len(keys)), key=keys.__getitem__)
            if not keys[w] < best_key:
                break
            best_key, (best_l, best_h, best_e, best_v, best_f) = keys[w], winners[w]
            source = "repair"
            if best_v <= 0.0:
                break
    return Fallback(levels=best_l, headings=wrap_heading(best_h), violation=best_v,
                    log_fitness=best_f, source=source, evaluations=evaluations,
                    elevations=best_e, fixed=fixed)


TURNS = (0.0, -0.25 * math.pi, 0.25 * math.pi)  # rad off its heading a UAV tries, in this
# order, at each level before `give_way` slows it (right first, as the roundabout rule)


def give_way(problem: StepProblem, levels: np.ndarray, headings: np.ndarray,
             priority: np.ndarray, deadline: Deadline | None = None,
             elevations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(N,) int levels and (N,) float headings, rad: `levels`, `headings` with the UAV of
    least priority in every predicted conflict moved to its next option until none is
    predicted (the cheap layer's repair).

    A UAV's options, in order: its heading turned by each of TURNS at its level, then the
    same a level lower, and so on down to level 1, then hover. A conflict is a UAV pair
    closer than its separation, a UAV within an obstacle's or a cylinder's clearance, or
    an end point outside the workspace, by the problem's own check (swept or end point) on
    eq. (1)'s motion (`StepProblem.displacements`). Of a pair that both move the one with
    the lower priority moves on; a UAV in conflict with one that does not move, with an
    obstacle or with a wall moves on itself. Each round moves at least one UAV on, so it
    ends after at most N (L − 1) len(TURNS) rounds (every UAV hovering, the start's own
    feasibility). When `deadline` passes first, but not before the first (L − 1) len(TURNS)
    rounds (a UAV alone in its conflicts has tried every option: a UAV whose way a hovering
    one blocks slips past it, turned or slower, instead of hovering beside it; at 1,000 UAVs
    on a busy machine the set-up alone can take the step, and hovering at the first
    conflict holds the last UAVs for up to 141 steps), the rounds stop. Then every UAV still in a
    conflict, or given way down to hover, takes the first of its options free against the
    others as they stand (`_first_free`: at most (L − 1) len(TURNS) passes, as the rounds
    past the deadline), and every UAV still in a conflict hovers at once, round by round
    until none is or all of those hover (at most N rounds). Conflicts a
    hovering UAV is already in (a start inside a margin; under `[dynamics]` hover brakes and
    still moves) and the braking check are not modelled: the step problem's evaluation of
    the result has the last word.
    levels: (N,) int; headings, priority: (N,) float (rad; larger goes first, ties to the
    lower index); elevations: (N,) rad in 3D (None: level).
    """
    deadline = deadline or Deadline.never()
    n = problem.size
    own = np.asarray(levels, dtype=np.int64)
    base = np.asarray(headings, dtype=float)
    turns = np.asarray(TURNS)
    option = np.zeros(n, dtype=np.int64)  # option k: level own − k // T, turn TURNS[k % T]
    last = own * len(turns)  # the hover option
    rank = np.empty(n, dtype=np.int64)
    rank[np.lexsort((-np.arange(n), np.asarray(priority, dtype=float)))] = np.arange(n)
    levels, headings = own.copy(), base.copy()
    conflicts = _Conflicts(problem, rank, elevations)
    ladder = int(last.max(initial=0))  # rounds in which a UAV alone tries all its options
    for round_ in range(int(last.sum())):
        move = conflicts(levels, headings) & (option < last)
        if not move.any():
            break
        if deadline.passed() and round_ >= ladder:
            break
        option[move] += 1
        levels = np.where(option < last, own - option // len(turns), 0)
        headings = wrap_heading(base + turns[option % len(turns)])
    # Every UAV still in a conflict (out of time) or that gave way down to hover takes at
    # once the first of its options in none with the others' controls as they now stand
    # (`_first_free`), else hovers; then every UAV still in one hovers at once, until none
    # is or every one in a conflict hovers already (each round stops at least one more, so
    # at most N rounds; a few in practice). A hovering UAV can stay in one: under
    # [dynamics] hover brakes and still moves, and a start may be inside a margin; the step
    # problem judges those.
    left = (conflicts(levels, headings) & (levels > 0)) | ((option >= last) & (own > 0))
    if left.any():
        levels, headings = _first_free(conflicts, own, base, levels, headings, left)
    while (move := conflicts(levels, headings) & (levels > 0)).any():
        levels = np.where(move, 0, levels)
    return levels, headings


def _first_free(conflicts: _Conflicts, own: np.ndarray, base: np.ndarray,
                levels: np.ndarray, headings: np.ndarray, left: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """`give_way`'s last pass: the UAVs `left` (N,) bool, still in a conflict or given way down to
    hover, each at the first of its options (`give_way`'s order, from its own step) in no
    conflict with the others' controls as they stand, else hovering: (N,) levels and headings.
    Option by option, one conflict test for all of them at once (`_Conflicts.blocked`; (L − 1)
    len(TURNS) evaluations, bounded by the speed table, not by N), those left ranked below every
    other UAV so that a UAV whose step stands is never the one to give way to them. The rounds
    try a UAV's options against its neighbours' options of the same round, which they may give
    up later: two UAVs each in the other's way go down their options in step, and when the one
    of more priority finally hovers (boxed in by settled neighbours), the other has tried all
    its own against it moving, and would hover beside it although its turn away is free; out of
    time, the one of less priority would hover after the rounds the deadline left, and the
    other's step, which it did not hinder while moving, would meet it hovering. Without this
    pass 3d-scale-1000 holds such pairs 5 m from their targets, each step the same, for 373
    steps on a 2 ms CPU budget and 414 on 30 ms."""
    n_turns, turns = len(TURNS), np.asarray(TURNS)
    levels, headings = levels.copy(), headings.copy()
    levels[left], headings[left] = 0, base[left]  # hovering until an option is free
    for option in range(int(own[left].max(initial=0)) * n_turns):
        left = left & (option < own * n_turns)  # every option tried: it hovers
        if not left.any():
            break
        trial_l, trial_h = levels.copy(), headings.copy()
        trial_l[left] = own[left] - option // n_turns
        trial_h[left] = wrap_heading(base[left] + turns[option % n_turns])
        free = left & ~conflicts.blocked(trial_l, trial_h, levels, headings, left)
        if free.sum() > 1:  # two free at this option in each other's way: the first goes
            free &= ~conflicts(np.where(free, trial_l, levels),
                               np.where(free, trial_h, headings))
        levels[free], headings[free] = trial_l[free], trial_h[free]
        left = left & ~free
    return levels, headings


class _Conflicts:
    """`give_way`'s conflict test on one step problem: which UAVs a round slows. A UAV's
    displacement depends on its own control alone, each pair's part of the test (closer
    than its separation) on its two UAVs' displacements, each UAV's (a wall, an obstacle
    or a cylinder) on its own: so a call keeps them and recomputes only those of the UAVs
    whose control changed since the last call. The same booleans as a whole evaluation, at
    a cost that follows the UAVs that gave way (a round of a 1,000-UAV step moves a few of
    them on), not N."""

    def __init__(self, problem: StepProblem, rank: np.ndarray,
                 elevations: np.ndarray | None) -> None:
        """rank: (N,) int, higher goes first; elevations: (N,) rad in 3D (None: level)."""
        self.problem, self.elevations = problem, elevations
        n, i, j = problem.size, problem.pair_i, problem.pair_j
        self.i, self.j = i, j
        self.start = problem.positions[i] - problem.positions[j]  # (P, D) m
        self.need = problem.pair_separation(i, j)  # (P,) m
        self.lower = np.where(rank[i] < rank[j], i, j)  # (P,) the one of a pair that slows
        self.distance = _distance(problem)
        # the controls `displaced` last saw and their displacements, (N,) and (N, D) m
        self.levels, self.headings = np.full(n, -1), np.full(n, np.nan)
        self.moved = np.zeros((n, problem.dimension))
        # the displacements the conflict test last judged, and its parts
        self.judged = np.full((n, problem.dimension), np.nan)
        self.close = np.zeros(len(i), dtype=bool)  # (P,)
        self.static = np.zeros(n, dtype=bool)  # (N,)
        self.moving = np.zeros(n, dtype=bool)  # (N,) displaced at all

    def displaced(self, levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(N, D) m: each UAV's predicted displacement over the step on `levels`,
        `headings` (recomputed for the UAVs whose control changed since the last call)."""
        k = np.flatnonzero((levels != self.levels) | (headings != self.headings))
        if len(k):
            moved = self.moved.copy()
            moved[k] = np.stack(self.problem.displacements(
                levels[k], headings[k], None if self.elevations is None else
                self.elevations[k], uavs=k), axis=-1)
            self.levels, self.headings, self.moved = levels.copy(), headings.copy(), moved
        return self.moved

    def __call__(self, levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(N,) bool: the UAVs `give_way` slows this round on controls `levels`, `headings`:
        a moving UAV in a static conflict, the one of lower rank of a close pair that both
        move, the moving one of a close pair in which one hovers."""
        moved = self.displaced(levels, headings)
        changed = np.any(moved != self.judged, axis=1)  # (N,) NaN at first: every UAV
        if changed.any():
            self.judged = moved
            self.static[changed] = _static_conflicts(self.problem, moved, changed)[changed]
            self.moving[changed] = np.any(moved[changed] != 0.0, axis=1)
            i, j = self.i, self.j
            again = np.flatnonzero(changed[i] | changed[j])
            self.close[again] = self.distance(
                self.start[again], moved[i[again]] - moved[j[again]]) < self.need[again]
        moving, slow = self.moving, self.static.copy()
        if len(self.i):
            i, j, close = self.i, self.j, self.close
            slow[self.lower[close & moving[i] & moving[j]]] = True
            alone = close & (moving[i] != moving[j])
            slow[np.where(moving[i], i, j)[alone]] = True
        return slow & moving

    def blocked(self, trial_l: np.ndarray, trial_h: np.ndarray, levels: np.ndarray,
                headings: np.ndarray, uavs: np.ndarray) -> np.ndarray:
        """(N,) bool, of `uavs` (N,) bool only (False elsewhere): those whose displacement
        on the trial controls predicts a conflict with a wall, an obstacle, a cylinder or
        another UAV on `levels`, `headings` (each alone on its trial, the others as they
        stand)."""
        against = self.displaced(levels, headings)
        moved = self.displaced(trial_l, trial_h)
        hit = _static_conflicts(self.problem, moved, uavs) & uavs
        i, j = self.i, self.j
        if len(i):
            for a, b, sign in ((i, j, 1.0), (j, i, -1.0)):
                k = np.flatnonzero(uavs[a])
                near = self.distance(sign * self.start[k], moved[a[k]] - against[b[k]])
                hit[a[k[near < self.need[k]]]] = True
        hit[hit] = np.any(moved[hit] != 0.0, axis=1)  # a UAV that hovers blocks nothing
        return hit


def _distance(problem: StepProblem):
    """The problem's own check on a pair's relative start and motion: the end points', or
    the least distance over the step (swept)."""
    return endpoint_distance if problem.collision_check is CollisionCheck.ENDPOINT \
        else min_distance_over_step


def _static_conflicts(problem: StepProblem, moved: np.ndarray,
                      uavs: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: the UAVs whose displacement `moved` (N, D) m ends outside the workspace
    or comes within an obstacle's or a cylinder's clearance, by the problem's own check;
    uavs: (N,) bool, the only UAVs checked (None: all; the others' entries False)."""
    p = problem.positions
    distance = _distance(problem)
    slow = np.zeros(problem.size, dtype=bool)
    rows = slice(None) if uavs is None else uavs
    end = p[rows] + moved[rows]
    slow[rows] = np.any((end < problem.bounds[:, 0]) | (end > problem.bounds[:, 1]), axis=1)
    if len(problem.near_uav):
        k, o = problem.near_uav, problem.near_obstacle
        if uavs is not None:
            k, o = k[uavs[k]], o[uavs[k]]
        rel = moved[k] - problem.tau * problem.obstacle_velocities[o]
        need = problem.obstacle_radii[o] + problem.obstacle_clearance[o]
        slow[k[distance(p[k] - problem.obstacle_centers[o], rel) < need]] = True
    if problem.near_cylinder_uav is not None and len(problem.near_cylinder_uav):
        assert problem.cylinder_centers is not None and problem.cylinder_radii is not None
        assert problem.cylinder_z is not None and problem.near_cylinder is not None
        k, c = problem.near_cylinder_uav, problem.near_cylinder
        if uavs is not None:
            k, c = k[uavs[k]], c[uavs[k]]
        axis = np.column_stack([problem.cylinder_centers[c], np.zeros(len(c))])
        rel = moved[k] if problem.cylinder_velocity is None else \
            moved[k] - problem.tau * problem.cylinder_velocity
        radius, (bottom, top) = problem.cylinder_radii[c], problem.cylinder_z[c].T
        gap = (cylinder_distance(p[k] + rel - axis, radius, bottom, top)
               if problem.collision_check is CollisionCheck.ENDPOINT
               else min_distance_to_cylinder(p[k] - axis, rel, radius, bottom, top))
        slow[k[gap < problem.cylinder_clearance]] = True
    return slow
