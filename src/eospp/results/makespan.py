"""The lower bounds a run is judged against (docs/model.md, A run): steps and path length
no run can beat from the t = 0 assignment (`lower_bounds`), and the makespan no run that keeps
the hard constraints can beat whatever assignment a planner makes (`makespan_lower_bound`,
from `makespan_way` and `steps_to_cover`; `along_wind_bound` where the wind pushes).
`eospp.results.metrics` reports them beside the run's own figures; the congestion bound is
`eospp.results.bounds`'.

A mixed swarm (`RunResult.top_speeds`) is bounded in time, not distance: each
UAV's steps at its own top speed, and the makespan bound over the assignment least in the
longest time (`_mixed_makespan_lower_bound`; in 3D with each UAV's vertical limit too).

In 3D every distance is a 3D one: the lower bounds' straight lines and the makespan way
(straight lines in 3D: the geodesic round obstacles is planar, and a straight line is never
longer than any way round spheres or cylinders, so it stays a valid, weaker bound; the
makespan bound also covers each UAV's climb or descent at `max_vertical_speed`,
`_makespan_lower_bound_3d`).
"""

from __future__ import annotations

import math

import numpy as np

from eospp.problem.dynamics import Dynamics, min_steps
from eospp.world.record import RunResult

CLEARANCE_SLACK = 1.0e-6  # m, taken off every keep-out radius (rounding of the world's check)
WAY_SLACK = 0.01  # m, taken off a geodesic way: the last ≤ tolerance may bend round a disc


def lower_bounds(result: RunResult) -> tuple[int, float]:
    """Steps and path length no run can beat (docs/model.md, A run), from the t = 0 assignment (the
    first leg of a show sequence), straight lines in 2D or 3D; in 3D with `max_vertical_speed`
    (a mixed swarm: each UAV's, `vertical_speeds`) the steps also cover each UAV's climb or
    descent at that speed; with an acceleration
    limit the steps of the plant's fastest speed profile from rest
    (`eospp.problem.dynamics.min_steps`)."""
    return _leg_bounds(result, result.positions[0], result.assignment[0])


def _leg_bounds(result: RunResult, start: np.ndarray, assignment: np.ndarray
                ) -> tuple[int, float]:
    way = result.target_points[assignment] - start
    gaps = np.linalg.norm(way, axis=1)
    tol = result.arrival_tolerance
    if result.vertical_speeds is not None and result.max_acceleration is None:
        # a 3D mixed swarm: each UAV at its own top speed and its own vertical limit
        need = np.maximum(np.maximum(gaps - tol, 0.0) / result.top_speeds,
                          np.maximum(np.abs(way[:, 2]) - tol, 0.0)
                          / result.vertical_speeds)  # s
        steps = math.ceil(float(need.max(initial=0.0)) / result.tau - 1e-9)
    elif result.top_speeds is not None:  # a mixed swarm: each UAV at its own top speed
        dyn = None if result.max_acceleration is None else Dynamics(result.max_acceleration)
        steps = max((min_steps(float(g) - tol, float(s), dyn, result.tau)
                     for g, s in zip(gaps, result.top_speeds, strict=True)), default=0)
    elif result.max_vertical_speed is not None and result.max_acceleration is None:
        # 3D: |v| <= s_max and |v_z| <= max_vertical_speed, so a UAV needs both times
        need = np.maximum(np.maximum(gaps - tol, 0.0) / result.s_max,
                          np.maximum(np.abs(way[:, 2]) - tol, 0.0)
                          / result.max_vertical_speed)  # s
        steps = math.ceil(float(need.max(initial=0.0)) / result.tau - 1e-9)
    elif result.max_acceleration is None:
        steps = math.ceil(max(float(gaps.max()) - tol, 0.0) / (result.s_max * result.tau)
                          - 1e-9)
    else:
        steps = min_steps(float(gaps.max()) - tol, result.s_max,
                          Dynamics(result.max_acceleration), result.tau)
    path = max(float(gaps.sum()) - len(gaps) * tol, 0.0)
    return steps, path


def static_obstacles(result: RunResult) -> np.ndarray:
    """(M,) bool: the obstacles whose centre never moved over the record (none is known to
    be static in a record of no step)."""
    centers = result.obstacle_centers
    if result.steps == 0:
        return np.zeros(len(result.obstacle_radii), dtype=bool)
    return np.all(centers == centers[:1], axis=(0, 2))


def makespan_way(result: RunResult) -> float:
    """m: the longest way of the bottleneck assignment, the least any run can make its
    slowest UAV fly, independent of the planner's own assignment.

    Ways: the shortest path from each UAV's start to a target point inside the workspace
    around the static obstacles (`problem.guidance.GuidanceField`), each a disc of radius
    r + d_obs − CLEARANCE_SLACK (shrunk, if need be, to leave every start and target point
    outside); moving obstacles are ignored (straight lines through them). A run whose
    executed motion keeps the hard constraints of docs/model.md, The problem (clearance d_obs,
    measured on the swept motion, and the workspace) flies a polyline outside those open discs, so
    each UAV flies at least its way; a run with safety violations may cut inside and beat it.

    Which assignments: under the default rule ("auto", the planner's choice, online swaps
    included; and "hungarian", the default of records made before "auto") any: the
    bottleneck value over all target points, exact, found on the Euclidean bottleneck's
    longest geodesic way U first, so only pairs at most U apart in a straight line need a
    geodesic. Under a rule the scenario imposes (fixed, bottleneck, squared) the world's
    t = 0 assignment, the same for every planner. UAVs that dropped
    out need not arrive: only those still flying at the end count, any assignment then.
    Above DENSE_UP_TO² UAV-target pairs (the sparse bottleneck is not guaranteed optimal)
    the weaker, always valid max over UAVs of the straight line to the nearest target and,
    when there are as many target points as UAVs (each must be reached), over targets of
    the straight line from the nearest UAV.
    """
    from scipy.spatial.distance import cdist

    from eospp.problem.assignment import DENSE_UP_TO, assign_bottleneck

    flying = result.active[-1]
    start = result.positions[0][flying]
    targets = result.target_points
    if len(start) == 0:
        return 0.0
    field = _static_field(result, start) if result.dimension == 2 else None
    if result.assignment_rule not in ("auto", "hungarian") and flying.all():
        goal = result.assignment[0]
        if field is None:
            return float(np.linalg.norm(start - targets[goal], axis=1).max())
        return float(field.cost_to_go_one(start, goal).max())
    rows = np.arange(len(start))
    if len(start) * len(targets) > DENSE_UP_TO ** 2:
        from scipy.spatial import cKDTree

        way = float(cKDTree(targets).query(start)[0].max())
        if len(targets) == len(start):  # every target point is flown to, at best by the
            # UAV nearest it
            way = max(way, float(cKDTree(start).query(targets)[0].max()))
        return way
    euclid = cdist(start, targets)
    first = assign_bottleneck(cost=euclid)
    if field is None:
        return float(euclid[rows, first].max())
    upper = float(field.cost_to_go_one(start, first).max())
    # geodesic >= straight line, so a pair more than `upper` apart is in no assignment whose
    # longest way is <= upper, and one such exists (`first`): it may keep a dummy cost
    cost = np.full(euclid.shape, 2.0 * upper + 1.0)
    i, k = np.nonzero(euclid <= upper * (1.0 + 1e-9))
    cost[i, k] = field.cost_to_go_one(start[i], k)
    best = assign_bottleneck(cost=cost)
    return float(cost[rows, best].max())


def _static_field(result: RunResult, start: np.ndarray):
    """The guidance field to every target point around the static obstacles' keep-out
    discs (`makespan_way`), or None when there is no static obstacle."""
    from eospp.problem.guidance import GuidanceField

    static = static_obstacles(result)
    if not static.any():
        return None
    centers = result.obstacle_centers[0][static]
    keep = result.obstacle_radii[static] + result.d_obs - CLEARANCE_SLACK
    points = np.vstack([start, result.target_points])
    nearest = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2).min(axis=0)
    radii = np.clip(np.minimum(keep, nearest - CLEARANCE_SLACK), 0.0, None)
    return GuidanceField.build(result.target_points, centers, radii, result.bounds, 0.0,
                               eager=False)


def steps_to_cover(way: float, result: RunResult, speed: float | None = None) -> int:
    """Least steps in which a UAV can fly `way` m (less the arrival tolerance): a step
    moves it at most τ (s_max + |wind|), the wind as recorded step by step (the same for
    every planner on a seed), the last recorded wind held beyond the record. speed: m/s,
    the UAV's top speed instead of s_max (a mixed swarm)."""
    top = result.s_max if speed is None else speed
    reach = result.tau * (top + np.linalg.norm(result.wind, axis=1))  # (T,) m
    return int(_cover_steps(np.asarray(way - result.arrival_tolerance), reach,
                            result.tau * top))


def _cover_steps(need: np.ndarray, reach: np.ndarray, still: float) -> np.ndarray:
    """(...) int: the least steps whose reach adds up to each `need` (...) m (0 where need
    <= 0); reach: (T,) m, the most each recorded step can cover, the last held beyond the
    record (still: m a step when nothing is recorded)."""
    covered = np.cumsum(reach)
    done = np.searchsorted(covered, need * (1.0 - 1e-12))
    last = float(reach[-1]) if len(reach) else still
    left = need - (float(covered[-1]) if len(covered) else 0.0)
    beyond = len(reach) + np.ceil(left / last - 1e-9)
    steps = np.where(done < len(covered), done + 1, beyond)
    return np.where(need > 0.0, steps, 0).astype(np.int64)


def makespan_lower_bound(result: RunResult) -> int:
    """Steps no run keeping the hard constraints can beat, whatever its assignment
    (`makespan_way`; a geodesic way less WAY_SLACK; in 3D `_makespan_lower_bound_3d`)."""
    n = result.positions.shape[1]
    sequence = (result.leg is not None and len(result.target_points) > n
                and len(result.target_points) % n == 0 and result.active[-1].all())
    # 3D: straight ways and the climb at the vertical limit; the geodesic round discs is
    # planar (the module docstring)
    if result.dimension == 3 and not sequence:
        return max(_makespan_lower_bound_3d(result), along_wind_bound(result))
    if result.top_speeds is not None:
        return _mixed_makespan_lower_bound(result)
    if sequence:
        return _sequence_makespan_lower_bound(result, n)
    way = makespan_way(result)
    if result.dimension == 2 and static_obstacles(result).any():  # a geodesic way
        way = max(way - WAY_SLACK, 0.0)
    return max(steps_to_cover(way, result), along_wind_bound(result))


NEAREST_TARGETS = 32  # a UAV's nearest targets tried first for its fewest steps (3D)


def _makespan_lower_bound_3d(result: RunResult) -> int:
    """`makespan_lower_bound` in 3D: a UAV flying from p to a target q needs at least the
    steps that cover its straight way |q − p| at s_max and, with a vertical speed limit,
    those that cover its climb or descent |q_z − p_z| at that limit (each less the arrival
    tolerance; a step covers at most τ (s_max + |w|) of the way and τ (v_z,max + |w_z|) of
    the height, the wind as `steps_to_cover` takes it), whichever is more. A mixed swarm:
    each UAV's top speed (`top_speeds`) and vertical limit (`vertical_speeds`).

    The steps of every UAV-target pair, then the bottleneck assignment of them (the
    assignment least in its longest step count), so the bound holds whatever the planner's
    assignment; under a rule the scenario imposes, the world's t = 0 assignment. Above
    DENSE_UP_TO² pairs, the weaker max over UAVs of its fewest steps to any target and,
    for one class with as many targets as UAVs, over targets of the fewest from any UAV.
    Straight lines: a way round spheres or buildings is never shorter (`makespan_way`).
    """
    from eospp.problem.assignment import DENSE_UP_TO, assign_bottleneck

    flying = result.active[-1]
    start = result.positions[0][flying]
    targets = result.target_points
    if len(start) == 0:
        return 0
    top = (np.full(len(start), result.s_max) if result.top_speeds is None
           else np.asarray(result.top_speeds, dtype=float)[flying])
    climb = (np.asarray(result.vertical_speeds, dtype=float)[flying]
             if result.vertical_speeds is not None
             else None if result.max_vertical_speed is None
             else np.full(len(start), result.max_vertical_speed))
    if result.assignment_rule not in ("auto", "hungarian") and flying.all():
        goal = targets[result.assignment[0]]
        return int(max(max(_steps_3d(start[i:i + 1], goal[i:i + 1], top[i:i + 1],
                                     None if climb is None else climb[i:i + 1], result)[0, 0],
                           _over_or_round_steps(start[i:i + 1], goal[i:i + 1], top[i:i + 1],
                                                None if climb is None else climb[i:i + 1],
                                                result)[0, 0])
                       for i in range(len(start))))
    if len(start) * len(targets) > DENSE_UP_TO ** 2:
        fewest = _fewest_steps_3d(start, targets, top, climb, result)
        one_class = np.all(top == top[0]) and (climb is None or np.all(climb == climb[0]))
        if len(targets) == len(start) and one_class:  # every target is reached, at best
            # from the UAV nearest it in steps (a way's steps depend on |way| and |way_z|)
            fewest = max(fewest, _fewest_steps_3d(targets, start, top, climb, result))
        return fewest
    steps = np.maximum(_steps_3d(start, targets, top, climb, result),
                       _over_or_round_steps(start, targets, top, climb, result))
    rows = np.arange(len(start))
    return int(steps[rows, assign_bottleneck(cost=steps.astype(float))].max())


MAX_HEIGHTS = 8  # heights H tried by `_over_or_round_steps` (any H gives a valid bound)


def _over_or_round_steps(start: np.ndarray, targets: np.ndarray, top: np.ndarray,
                         climb: np.ndarray | None, result: RunResult) -> np.ndarray:
    """(N, K) int: steps no run keeping the clearances can beat from each start (N, 3) m to
    each target (K, 3) m among buildings standing on the floor, counting the climb over
    them or the way round them; 0 everywhere without such buildings or in a wind.

    For a height H and a set of discs D_H, each of a building: a way that stays below H
    keeps its horizontal projection outside every disc of D_H, so it is at least the
    horizontal geodesic G_H round them (`GuidanceField`, discs less CLEARANCE_SLACK, the
    way less WAY_SLACK), and its 3D length at least hypot(G_H, |Δz|); a way that reaches
    H climbs and descends V_H = (H − z_p)⁺ + (H − z_q)⁺ at least. Two kinds of pairs
    hold, for each top t of a building: H = t with the discs r + d_obs of the buildings
    at least t tall (below its top, inside that disc a UAV is nearer a building than
    d_obs), and H = t + d_obs with the discs r of the same buildings (over its roof a UAV
    below t + d_obs is nearer it than d_obs). So a UAV needs
    min(T(G_H, |Δz|), T(|Δxy|, V_H)) with T(a, b) = max(hypot(a, b) / s, b / v) (s its
    top speed, v its vertical limit, none: s), each length less the arrival tolerance;
    the steps are the largest of these over up to MAX_HEIGHTS heights of each kind (the
    buildings' distinct tops, evenly picked). A wall of buildings across the workspace
    has no way round (G_H infinite): the climb over it bounds the makespan."""
    steps = np.zeros((len(start), len(targets)), dtype=np.int64)
    if result.cylinder_centers is None or not len(result.cylinder_centers) \
            or np.any(np.asarray(result.wind) != 0.0):
        return steps
    from eospp.problem.guidance import GuidanceField

    floor = result.bounds[2, 0]
    ground = np.asarray(result.cylinder_z)[:, 0] <= floor
    if not ground.any():
        return steps
    centers = np.asarray(result.cylinder_centers)[ground]
    radii = np.asarray(result.cylinder_radii)[ground]
    tops = np.asarray(result.cylinder_z)[ground, 1]
    heights = np.unique(tops)
    if len(heights) > MAX_HEIGHTS:
        heights = heights[np.linspace(0, len(heights) - 1, MAX_HEIGHTS).round().astype(int)]
    tol, tau = result.arrival_tolerance, result.tau
    v = top if climb is None else np.asarray(climb, dtype=float)
    flat = np.linalg.norm(targets[None, :, :2] - start[:, None, :2], axis=2)  # (N, K) m
    rise = np.abs(targets[None, :, 2] - start[:, None, 2])  # (N, K) m
    points = np.vstack([start, targets])[:, :2]
    rows, cols = np.meshgrid(np.arange(len(start)), np.arange(len(targets)), indexing="ij")

    def time(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # (N, K) s, T(a, b) above
        a, b = np.maximum(a - tol, 0.0), np.maximum(b - tol, 0.0)
        slow = np.divide(b, v[:, None], out=np.where(b > 0.0, np.inf, 0.0),
                         where=v[:, None] > 0.0)
        return np.maximum(np.hypot(a, b) / top[:, None], slow)

    tries = [(h, tops >= h, result.d_obs) for h in heights] + \
        [(h + result.d_obs, tops >= h, 0.0) for h in heights]
    for h, tall, margin in tries:
        keep = radii[tall] + margin - CLEARANCE_SLACK
        near = np.linalg.norm(points[:, None, :] - centers[tall][None], axis=2).min(axis=0)
        disc = np.clip(np.minimum(keep, near - CLEARANCE_SLACK), 0.0, None)
        try:
            field = GuidanceField.build(targets[:, :2], centers[tall], disc,
                                        result.bounds[:2], 0.0, eager=False)
        except ValueError:  # a start or target point inside a disc: no bound at this H
            continue
        way = field.cost_to_go_one(start[rows.ravel(), :2], cols.ravel()).reshape(rows.shape)
        way = np.where(way >= field.unreachable, np.inf, np.maximum(way - WAY_SLACK, 0.0))
        over = np.maximum(h - start[:, None, 2], 0.0) + np.maximum(h - targets[None, :, 2],
                                                                    0.0)
        need = np.minimum(time(way, rise), time(flat, np.maximum(over, rise)))  # (N, K) s
        steps = np.maximum(steps, np.ceil(need / tau - 1e-9).astype(np.int64))
    return steps


def _fewest_steps_3d(start: np.ndarray, targets: np.ndarray, top: np.ndarray,
                     climb: np.ndarray | None, result: RunResult) -> int:
    """The largest over UAVs of each one's fewest steps to any target (`_steps_3d`; start
    (N, 3) m, targets (K, 3) m), found from each UAV's NEAREST_TARGETS nearest targets: a
    target farther than the last of them needs at least the steps of that distance at top
    speed, so a UAV whose best is no more needs no other; the rest are scored against
    every target. The same value as scoring every pair, without the N x K table."""
    from scipy.spatial import cKDTree

    k = min(NEAREST_TARGETS, len(targets))
    _, near = cKDTree(targets).query(start, k=k)
    near = np.asarray(near).reshape(len(start), k)
    best = np.empty(len(start), dtype=np.int64)
    farthest = np.empty(len(start), dtype=np.int64)
    for s in range(0, len(start), 256):
        rows: slice | np.ndarray = slice(s, s + 256)
        gap = targets[near[rows]] - start[rows, None, :]  # (r, k, 3)
        best[rows] = _steps_of_gaps(gap, top[rows], None if climb is None else climb[rows],
                                    result).min(axis=1)
        edge = gap[:, -1:, :] * (1.0 - 1e-9)  # the k-th nearest, a hair nearer
        farthest[rows] = _steps_of_gaps(edge, top[rows], None, result)[:, 0]
    rest = np.flatnonzero(best > farthest)
    for s in range(0, len(rest), 256):
        rows = rest[s:s + 256]
        best[rows] = _steps_3d(start[rows], targets, top[rows],
                               None if climb is None else climb[rows], result).min(axis=1)
    return int(best.max(initial=0))


def _steps_3d(start: np.ndarray, targets: np.ndarray, top: np.ndarray,
              climb: np.ndarray | None, result: RunResult) -> np.ndarray:
    """(N, K) int: the fewest steps from each start (N, 3) m to each target (K, 3) m at
    each UAV's top speed top (N,) m/s and vertical limit climb (N,) m/s (None: none),
    `_makespan_lower_bound_3d`."""
    return _steps_of_gaps(targets[None, :, :] - start[:, None, :], top, climb, result)


def _steps_of_gaps(gap: np.ndarray, top: np.ndarray, climb: np.ndarray | None,
                   result: RunResult) -> np.ndarray:
    """(N, K) int: `_steps_3d` of the ways gap (N, K, 3) m (target − start)."""
    tol, tau = result.arrival_tolerance, result.tau
    wind = np.asarray(result.wind, dtype=float).reshape(-1, 3)
    gust = np.linalg.norm(wind, axis=1)  # (T,) m/s
    steps = np.zeros(gap.shape[:2], dtype=np.int64)
    speeds = np.column_stack([top, np.zeros(len(top)) if climb is None else climb])
    for s, v in np.unique(speeds, axis=0):  # one class at a time
        rows = np.flatnonzero((speeds == (s, v)).all(axis=1))
        way = np.linalg.norm(gap[rows], axis=-1) - tol
        steps[rows] = _cover_steps(way, tau * (s + gust), tau * s)
        if climb is not None:
            rise = np.abs(gap[rows, :, 2]) - tol
            steps[rows] = np.maximum(steps[rows], _cover_steps(
                rise, tau * (v + np.abs(wind[:, 2])), tau * v))
    return steps


def along_wind_bound(result: RunResult) -> int:
    """Steps no run can beat, from each UAV's progress along its straight line to a target
    (valid for any path, whatever the assignment under "auto"/"hungarian", the world's under
    an imposed rule, as `makespan_way`; 0 without wind, on a plant other than the kinematic
    one (eq. 2, with or without `[dynamics]`), for a mixed swarm, or above DENSE_UP_TO² pairs).

    A UAV flying from p to a target q must end within the tolerance of q, so its
    displacements, projected on the unit vector d from p to q, add up to at least
    |q − p| − tolerance; in step k the projection is at most τ (s_max + w_k · d), its air
    speed at most s_max and the wind w_k as recorded (the last held beyond the record).
    Against the wind that is slower than `steps_to_cover`'s τ (s_max + |w_k|), which lets
    every UAV gain the wind's whole speed on every step: on `wind` (a ring of targets round
    the start, every direction) some UAV flies upwind. The least largest such step count
    over assignments (bottleneck) is the bound; `makespan_lower_bound` takes the larger of
    it and the way's bound.
    """
    from eospp.problem.assignment import DENSE_UP_TO, assign_bottleneck

    wind = np.asarray(result.wind, dtype=float)
    flying = result.active[-1]
    start = result.positions[0][flying]
    targets = result.target_points
    if (len(start) == 0 or len(wind) == 0 or not np.any(wind) or result.top_speeds is not None
            or result.plant != "kinematic"):  # a physics plant's air speed is not capped
        return 0
    if float(np.linalg.norm(wind, axis=1).max()) >= result.s_max:  # progress may stall
        return 0
    if result.assignment_rule not in ("auto", "hungarian") and flying.all():
        pick = result.assignment[0]
        gap = targets[pick] - start  # (N, D)
        steps = _steps_along(gap[:, None, :], wind, result)[:, 0]
        return int(steps.max())
    if len(start) * len(targets) > DENSE_UP_TO ** 2:
        return 0
    steps = _steps_along(targets[None, :, :] - start[:, None, :], wind, result)  # (N, K)
    rows = np.arange(len(start))
    return int(steps[rows, assign_bottleneck(cost=steps.astype(float))].max())


def _steps_along(gap: np.ndarray, wind: np.ndarray, result: RunResult) -> np.ndarray:
    """(N, K) int: the fewest steps whose progress along each gap (N, K, D) m covers its
    length less the tolerance (`along_wind_bound`); wind (T, D) m/s, each step's."""
    length = np.linalg.norm(gap, axis=-1)
    need = length - result.arrival_tolerance
    unit = gap / np.where(length > 0.0, length, 1.0)[..., None]
    tau, top = result.tau, result.s_max
    drift = np.vstack([np.zeros((1, wind.shape[1])), np.cumsum(wind, axis=0)])  # (T + 1, D)
    n_steps = len(wind)

    def progress(t: np.ndarray) -> np.ndarray:  # m along each gap after t steps, t <= T
        return tau * (t * top + np.einsum("...d,...d->...", drift[t], unit))

    # progress grows with t (every step adds s_max − |w| > 0): bisect for the first t that
    # covers the need within the record, else continue at the last wind's rate
    lo = np.zeros(need.shape, dtype=np.int64)
    hi = np.full(need.shape, n_steps, dtype=np.int64)
    inside = progress(hi) >= need * (1.0 - 1e-12)
    while np.any(lo < hi):
        mid = (lo + hi) // 2
        enough = progress(mid) >= need * (1.0 - 1e-12)
        hi = np.where(enough, mid, hi)
        lo = np.where(enough, lo, mid + 1)
    rate = tau * (top + np.einsum("...d,...d->...", np.broadcast_to(wind[-1], unit.shape),
                                  unit))
    beyond = n_steps + np.ceil((need - progress(np.full(need.shape, n_steps))) / rate - 1e-9)
    steps = np.where(inside, hi, beyond)
    return np.where(need > 0.0, steps, 0).astype(np.int64)


def _sequence_makespan_lower_bound(result: RunResult, n: int) -> int:
    """`makespan_lower_bound` of a show sequence (`[[swarm.waypoints]]`: the target points
    are the legs' formations, N rows each): the legs' least longest straight ways, added up,
    whatever the assignments. Leg 0 from the start (`steps_to_cover`, the wind as recorded);
    leg k from the points of leg k − 1, less the tolerance within which a UAV may have left
    each (at most τ (s_max + the largest recorded wind) a step). Straight lines (obstacles
    ignored) and no holds: weaker than the truth, never above it. (Taken over every leg's
    points at once, as `makespan_way` does for one formation, it read 0: a UAV's start is
    a point of the last leg.)"""
    from scipy.spatial.distance import cdist

    from eospp.problem.assignment import assign_bottleneck

    legs = result.target_points.reshape(-1, n, result.target_points.shape[1])
    wind = float(np.linalg.norm(result.wind, axis=1).max(initial=0.0))
    reach = result.tau * (result.s_max + wind)  # m, the most any step can cover
    frm, total = result.positions[0], 0
    for k, points in enumerate(legs):
        d = cdist(frm, points)
        way = float(d[np.arange(n), assign_bottleneck(cost=d)].max())
        if k == 0:
            total += steps_to_cover(way, result)
        else:
            total += max(math.ceil((way - 2.0 * result.arrival_tolerance) / reach - 1e-9), 0)
        frm = points
    return total


MIXED_GEODESIC_PAIRS = 64 ** 2  # UAV-target pairs up to which a mixed swarm's makespan
# bound uses every pair's geodesic way (above: straight lines, weaker and still valid)


def _mixed_makespan_lower_bound(result: RunResult) -> int:
    """`makespan_lower_bound` for a mixed swarm: ways as `makespan_way` takes them, each
    turned into time at its UAV's top speed, (way − tolerance) / s_i; the bottleneck
    assignment of those times has the least longest time T any assignment can have, so some
    UAV i must fly T s_i + tolerance m: the fewest steps over UAVs of that is the bound."""
    from eospp.problem.assignment import assign_bottleneck

    flying = result.active[-1]
    start = result.positions[0][flying]
    top = np.asarray(result.top_speeds, dtype=float)[flying]
    targets = result.target_points
    if len(start) == 0:
        return 0
    field = _static_field(result, start)
    tol = result.arrival_tolerance
    rows = np.arange(len(start))
    if result.assignment_rule not in ("auto", "hungarian") and flying.all():
        goal = result.assignment[0]
        ways = (np.linalg.norm(start - targets[goal], axis=1) if field is None
                else np.maximum(field.cost_to_go_one(start, goal) - WAY_SLACK, 0.0))
        return max(steps_to_cover(float(w), result, float(s)) for w, s in zip(ways, top,
                                                                                 strict=True))
    ways = np.linalg.norm(start[:, None, :] - targets[None, :, :], axis=-1)
    if field is not None and ways.size <= MIXED_GEODESIC_PAIRS:
        i, k = np.indices(ways.shape).reshape(2, -1)
        ways = np.maximum(field.cost_to_go_one(start[i], k).reshape(ways.shape) - WAY_SLACK,
                          0.0)
    time = np.maximum(ways - tol, 0.0) / top[:, None]
    longest = float(time[rows, assign_bottleneck(cost=time)].max())
    return min(steps_to_cover(longest * float(s) + tol, result, float(s)) for s in top)
