"""The cross-field rules of a scenario (docs/model.md, Interfaces) that no one table can
check: sizes, separation, workspace, clearance, a show's grids; in 2D and 3D, with the
classes of a mixed swarm. `scenario_from_dict` applies them to every scenario it builds."""

from __future__ import annotations

import numpy as np

from eospp.geometry.distance import cylinder_distance
from eospp.observation import check_limits, required_separation
from eospp.problem.assignment import AssignmentRule
from eospp.problem.dynamics import braking_problem
from eospp.scenario.errors import ScenarioError
from eospp.scenario.model import ObstacleKind, Scenario
from eospp.scenario.table import read_color

MAX_UAVS = 20_000  # swarm size the loader accepts: a record-size show (16,000 drones) and
# some room; what more needs is stated when a file asks for it (`estimated_memory_mb`)
BASE_MB = 220.0  # MB, a planning process before any swarm (numpy, scipy, numba's kernels)
UAV_MB = 0.015  # MB a UAV: the planner's and the world's per-UAV state (10,000 UAVs: 345 MB
# peak over 3 offline steps, `benchmarks/scale_record.py`)
UAV_STEP_MB = 1.2e-4  # MB a UAV and a recorded step: positions, controls, separations
MAX_RANDOM_OBSTACLES = 10_000


def _check_show(s: Scenario, n: int) -> None:
    """A show's take-off and landing grids: a home for every drone, and the same number of
    landing points."""
    show = s.show
    if show is None or show.takeoff is None:
        return
    landing = show.landing
    if landing is not None and not landing.homes and landing.rows * landing.cols != n:
        raise ScenarioError(f"show.landing: {landing.rows * landing.cols} landing points but "
                            f"show.takeoff has {n} homes (one each)")


def _leg_labels(s: Scenario) -> list[str]:
    """The field each of `Scenario.leg_positions` comes from, for messages."""
    labels = [f"swarm.waypoints[{k}]" for k in range(len(s.waypoints))] or ["swarm.target"]
    if s.show is None or s.show.takeoff is None:
        return labels
    landing = ["show.landing", "show.landing"] if s.show.landing is not None else []
    return ["show.takeoff.altitude", *labels, *landing]


def estimated_memory_mb(n: int, steps: int) -> float:
    """Peak memory of a run of n UAVs recorded over `steps` steps, MB: the process, the
    per-UAV state, the record (the measured constants above)."""
    return BASE_MB + n * UAV_MB + n * steps * UAV_STEP_MB


def check_geometry(s: Scenario) -> None:
    """The cross-field checks of docs/model.md, Interfaces: sizes, separation, workspace, clearance;
    in 2D and 3D, with the classes of a mixed swarm."""
    for label, formation in (("swarm.start", s.start), ("swarm.target", s.target)):
        if (size := formation.size() or 0) > MAX_UAVS:
            need = estimated_memory_mb(size, s.run.max_steps) / 1024.0
            raise ScenarioError(f"{label}: {size:,} points, more than the {MAX_UAVS:,} eospp "
                                f"accepts (a run of {size:,} UAVs over {s.run.max_steps:,} "
                                f"steps needs about {need:.1f} GB of memory)")
        if formation.dimensions != s.dimensions:  # only the 2D default can differ
            raise ScenarioError(f"{label}: missing (a 3D workspace has no default formation)")
    if s.random_obstacles is not None and s.random_obstacles.count > MAX_RANDOM_OBSTACLES:
        raise ScenarioError(f"random_obstacles.count: must be <= {MAX_RANDOM_OBSTACLES}, "
                            f"got {s.random_obstacles.count}")
    start = s.start_positions()
    n = len(start)
    first = "show.takeoff" if s.show is not None and s.show.takeoff is not None \
        else "swarm.start"
    labels = [f"swarm.waypoints[{k}]" for k in range(len(s.waypoints))] or ["swarm.target"]
    formations = [w.formation for w in s.waypoints] or [s.target]
    for label, formation in zip(labels, formations, strict=True):
        if formation.size() is not None and formation.size() != n:
            raise ScenarioError(f"{label}: has {formation.size()} points but {first} "
                                f"has {n}")
    _check_show(s, n)
    for label, w in zip(labels, s.waypoints, strict=False):
        for i, c in enumerate(w.colors):
            read_color(c, f"{label}.colors[{i}]")
        if len(w.colors) not in (0, 1, n):
            raise ScenarioError(f"{label}.colors: has {len(w.colors)} colours for {n} points "
                                "(give one a point, or one color for all)")
    _check_classes(s, n)
    _check_flight(s)
    lows, highs = np.array(s.bounds).T
    for label, pts in zip([first, *_leg_labels(s)], [start, *s.leg_positions()],
                          strict=True):
        outside = ((pts < lows) | (pts > highs)).any(axis=1)
        if outside.any():
            i = int(np.argmax(outside))
            where = ", ".join(f"{v:g}" for v in pts[i])
            raise ScenarioError(f"{label}: point {i} ({where}) lies outside workspace.bounds")
        if s.classes:
            _check_class_separation(s, label, pts)
        elif n > 2000:  # dense pairs would need n² memory: nearest neighbours instead
            from scipy.spatial import cKDTree

            near, idx = cKDTree(pts).query(pts, k=2)
            i = int(np.argmin(near[:, 1]))
            if near[i, 1] < s.limits.d_uav - 1e-9:
                raise ScenarioError(f"{label}: points {i} and {idx[i, 1]} are "
                                    f"{near[i, 1]:.3g} m apart, closer than limits.d_uav = "
                                    f"{s.limits.d_uav:g}")
        elif n > 1:
            diff = pts[:, None, :] - pts[None, :, :]
            dist = np.sqrt((diff**2).sum(-1)) + np.diag(np.full(n, np.inf))
            if dist.min() < s.limits.d_uav - 1e-9:
                i, j = map(int, np.unravel_index(np.argmin(dist), dist.shape))
                raise ScenarioError(f"{label}: points {i} and {j} are {dist[i, j]:.3g} m apart, "
                                    f"closer than limits.d_uav = {s.limits.d_uav:g}")
        for k, o in enumerate(s.obstacles):
            if o.kind == ObstacleKind.CYLINDER:
                assert o.z is not None
                axis = np.array([o.center[0], o.center[1], 0.0])
                gap = cylinder_distance(pts - axis, o.radius, o.z[0], o.z[1])
                if gap.min() < s.limits.d_obs:
                    i = int(np.argmin(gap))
                    where = (f"{gap[i]:.3g} m from the cylinder" if gap[i] >= 0.0
                             else f"{-gap[i]:.3g} m inside the cylinder")
                    raise ScenarioError(f"{label}: point {i} lies within obstacles[{k}]'s "
                                        f"clearance ({where}, need {s.limits.d_obs:g} m "
                                        "outside it)")
                continue
            gap = np.linalg.norm(pts - np.asarray(o.center), axis=1)
            need = o.radius + s.limits.d_obs
            if gap.min() < need:
                i = int(np.argmin(gap))
                shape = "disk" if s.dimensions == 2 else "sphere"
                raise ScenarioError(f"{label}: point {i} lies within obstacles[{k}]'s "
                                    f"clearance {shape} ({gap[i]:.3g} m from its centre, "
                                    f"need {need:g})")
    for k, d in enumerate(s.faults.dropouts):
        if d.uav >= n:
            raise ScenarioError(f"faults.dropouts[{k}].uav: must be < swarm size {n}, "
                                f"got {d.uav}")


def _check_classes(s: Scenario, n: int) -> None:
    """The classes of a mixed swarm cover the start formation, and each can move."""
    if not s.classes:
        return
    total = sum(c.count for c in s.classes)
    if total != n:
        raise ScenarioError(f"swarm.classes: the counts sum to {total} but swarm.start has "
                            f"{n} points")
    for k, c in enumerate(s.classes):
        if not max(c.speed_levels) * s.limits.tau > 1e-9:
            raise ScenarioError(f"swarm.classes[{k}].speed_levels: the top speed times tau "
                                "must exceed 1e-9 m (a UAV must be able to move), got "
                                f"{max(c.speed_levels) * s.limits.tau:g}")


def _check_flight(s: Scenario) -> None:
    """The limits a flight needs (`observation.check_limits`: d_uav's floor, a vertical speed
    that can climb, a `[dynamics]` limit that can stop from the top speed), and the same
    stop at the `[plant]` acceleration the planner would plan with."""
    if s.dimensions == 2:  # a vertical speed limit needs the third dimension
        where = [("limits", s.limits.max_vertical_speed), *(
            (f"swarm.classes[{k}]", c.max_vertical_speed) for k, c in enumerate(s.classes))]
        for label, value in where:
            if value is not None:
                raise ScenarioError(f"{label}.max_vertical_speed: only in a 3D workspace "
                                    "(three rows in workspace.bounds)")
    try:
        check_limits(s.limits, s.speed_table(), s.vertical_speeds())
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    accel = s.plant.max_acceleration
    if accel is not None and s.limits.dynamics is None:
        top = float(s.speed_table().max(initial=0.0))
        if (problem := braking_problem(accel, top, s.limits.tau)) is not None:
            raise ScenarioError(f"plant.max_acceleration: {problem}")


def _check_class_separation(s: Scenario, label: str, pts: np.ndarray) -> None:
    """Every pair of a mixed swarm's start points keeps r_i + r_j apart. Any UAV may be
    assigned any target point (unless assignment = "fixed"), so the target points must
    keep the separation of two UAVs of the largest class."""
    radii = s.uav_radii()
    fixed = label in ("swarm.start", "show.takeoff") or s.assignment == AssignmentRule.FIXED
    if not fixed:
        radii = np.full(len(pts), radii.max())
    from scipy.spatial import cKDTree

    reach = float(required_separation(radii.max(), radii.max()))
    pairs = cKDTree(pts).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pts[i] - pts[j], axis=1)
    short = gap - required_separation(radii[i], radii[j])
    k = int(np.argmin(short))
    if short[k] < -1e-9:
        a, b = int(i[k]), int(j[k])
        need = required_separation(radii[a], radii[b])
        why = ("the sum of their classes' radii" if fixed else
               "twice the largest class radius: any UAV may fly to any target")
        raise ScenarioError(f"{label}: points {a} and {b} are {gap[k]:.3g} m apart, closer "
                            f"than {need:g} m, {why} (swarm.classes)")
