"""The interface between the world and the planners (paper Fig. 1): what a planner
observes at the start of a step (`Observation`), what it answers (`Plan`), and the limits of
the airframe both sides work with (`Limits`). It sits below the planners and the simulator,
so neither depends on the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from eospp import portable
from eospp.geometry.heading import velocity_3d  # re-exported: the one map
from eospp.problem.dynamics import Dynamics, braking_problem


@dataclass(frozen=True)
class Limits:
    """The `[limits]` table: planning interval, speed levels and safety margins (docs/model.md, The
    problem)."""

    tau: float = 0.2  # s, planning interval
    speed_levels: tuple[float, ...] = (0.0, 0.75, 1.5, 2.0)  # m/s
    d_uav: float = 1.5  # m, minimum inter-UAV separation
    d_obs: float = 1.0  # m, obstacle clearance margin
    max_vertical_speed: float | None = None  # m/s, 3D: no command climbs or sinks faster
    dynamics: Dynamics | None = None  # the `[dynamics]` table: acceleration limits of the
    # plant, which the planner predicts with (None: eq. 1, the command is flown as it is)

    @property
    def s_max(self) -> float:
        return max(self.speed_levels)

    @property
    def uav_radius(self) -> float:
        """m: the radius of a UAV of the default class, so two of them need d_uav."""
        return self.d_uav / 2.0


SEPARATION_MARGIN = 0.0  # m, added to the sum of two UAVs' radii; 0 keeps d_uav for the
# default class (two radii of d_uav / 2)


def required_separation(radius_a: np.ndarray | float, radius_b: np.ndarray | float
                        ) -> np.ndarray | float:
    """The separation a pair of UAVs must keep (mixed swarms): r_a + r_b + SEPARATION_MARGIN,
    m; arrays broadcast."""
    return radius_a + radius_b + SEPARATION_MARGIN


MAX_MAGNITUDE = 1e9  # m, m/s: any number in a scenario or an observation; squares of larger
# values can overflow
MIN_SEPARATION = 1e-3  # m: the least d_uav; no airframe is smaller, and below it the
# planner's bound on the UAV pairs, ((2 r + d) / d)^D, overflowed
MIN_MOVE = 1e-9  # m: the least a UAV's vertical speed limit times τ (a UAV must be able to
# climb: the assignment's travel times are height / that limit)


def check_limits(limits: Limits, speeds: np.ndarray | None = None,
                 climbs: np.ndarray | float | None = None) -> None:
    """The rules on `Limits` that a flight needs, for a scenario file (the reader calls it)
    and a library caller (`Observation`) alike; ValueError naming the field.

    speeds: (N, L) float, m/s, each UAV's speed levels (None: limits.speed_levels), whose
    largest sets the stop the `[dynamics]` limit must allow (`braking_problem`); climbs:
    m/s, each UAV's limit on |v_z| (None: limits.max_vertical_speed).
    """
    for name in ("tau", "d_uav", "d_obs"):
        value = getattr(limits, name)
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value) or value <= 0):
            raise ValueError(f"limits.{name}: must be a finite number > 0, got {value!r}")
    if limits.d_uav < MIN_SEPARATION:
        raise ValueError(f"limits.d_uav: must be at least {MIN_SEPARATION:g} m (no airframe "
                         f"is smaller), got {limits.d_uav:g}")
    climb = limits.max_vertical_speed if climbs is None else climbs
    if climb is not None and np.size(climb):
        least = float(np.min(climb))
        if not least * limits.tau > MIN_MOVE:
            raise ValueError(f"limits.max_vertical_speed: times tau must exceed {MIN_MOVE:g} m "
                             f"(a UAV must be able to climb), got {least * limits.tau:g}")
    dynamics = limits.dynamics
    if dynamics is None:
        return
    if not isinstance(dynamics, Dynamics):
        raise ValueError("limits.dynamics: must be an eospp Dynamics or None")
    top = limits.s_max if speeds is None else float(np.max(speeds, initial=0.0))
    if (problem := braking_problem(dynamics.max_acceleration, top, limits.tau)) is not None:
        raise ValueError(f"dynamics.max_acceleration: {problem}")
    vertical = dynamics.max_vertical_acceleration
    if vertical is not None and (problem := braking_problem(vertical, top, limits.tau)):
        raise ValueError(f"dynamics.max_vertical_acceleration: {problem}")


def _array(name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
    """`value` as a finite float array of `shape` (None: any length), else ValueError."""
    try:
        a = np.asarray(value)
        if a.dtype.kind == "c":  # float() of a complex number would drop its imaginary part
            raise ValueError(f"{name}: must be real numbers, got complex")
        a = a.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        message = str(exc) if str(exc).startswith(name) else f"{name}: must be an array of numbers"
        raise ValueError(message) from None
    if a.size == 0 and len(shape) > 0 and all(w is not None for w in shape[1:]):
        a = a.reshape((0, *cast(tuple[int, ...], shape[1:])))  # an empty list: "none"
    if a.ndim != len(shape) or any(w is not None and w != d for w, d in zip(shape, a.shape,
                                                                           strict=True)):
        want = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
        raise ValueError(f"{name}: must have shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: must be finite (got NaN or inf)")
    if a.size and np.abs(a).max() > MAX_MAGNITUDE:
        raise ValueError(f"{name}: values must be within ±{MAX_MAGNITUDE:g}")
    return a


@dataclass(frozen=True, eq=False)
class Observation:
    """What a planner sees at the start of a step (paper Fig. 1, "observe").

    The wind is never part of it (paper eq. 2). Obstacles are the observed set O(t); a UAV
    that has dropped out appears here as an obstacle of radius 0 with clearance d_uav.
    """

    step: int
    positions: np.ndarray  # (N, D) float, m, of the UAVs still flying
    targets: np.ndarray  # (N, D) float, m, the target assigned to each of them
    obstacle_centers: np.ndarray  # (M, D) float, m: discs in 2D, spheres in 3D
    obstacle_radii: np.ndarray  # (M,) float, m
    obstacle_velocities: np.ndarray  # (M, D) float, m/s
    obstacle_clearance: np.ndarray  # (M,) float, m
    limits: Limits
    bounds: np.ndarray  # (D, 2) float, m: D = 2 (x, y) or 3 (x, y, z) sets the dimension
    uav_ids: np.ndarray | None = None  # (N,) int, index in the start formation of each UAV
    velocities: np.ndarray | None = None  # (N, D) float, m/s, each UAV's velocity over the
    # last step as the plant flew it, without the wind (zeros when not given)
    cylinder_centers: np.ndarray | None = None  # (C, 2) float, m, 3D only: the axes (x, y)
    # of static vertical cylinders (buildings, pillars), kept clear by limits.d_obs
    cylinder_radii: np.ndarray | None = None  # (C,) float, m
    cylinder_z: np.ndarray | None = None  # (C, 2) float, m: [bottom, top] of each
    uav_radii: np.ndarray | None = None  # (N,) float, m, mixed swarms: each UAV's radius; a
    # pair keeps required_separation(r_i, r_j) (None: all limits.uav_radius, so d_uav)
    uav_speed_levels: np.ndarray | None = None  # (N, L) float, m/s, mixed swarms: row i is
    # UAV i's speed levels, a class with fewer levels repeating its top speed (None: every
    # row limits.speed_levels)
    uav_vertical_speeds: np.ndarray | None = None  # (N,) float, m/s, a 3D mixed swarm: each
    # UAV's max_vertical_speed (its class's; None: limits.max_vertical_speed for all)
    reassign: bool = False  # the world takes a `Plan.assignment`: the scenario leaves the
    # assignment to the planner ([swarm] assignment = "auto")
    holding: bool = False  # the swarm holds its formation this step (a show's `hold`): every
    # UAV stays where the hold began
    settle: bool = False  # the leg's formation will be held once reached: under acceleration
    # limits every UAV comes to rest on its target (the hold begins only then)
    obstacle_uavs: np.ndarray | None = None  # (M,) bool, the obstacles that are other UAVs'
    # discs (a decentralised UAV's neighbours): standing still, the guidance field poses them
    # as it poses settled UAVs (None: none)

    def __post_init__(self) -> None:
        """Validate at the boundary: a bad observation raises ValueError, never a NaN plan.

        Array fields are converted to float arrays; shapes, finiteness and signs are checked.
        """
        bounds = _array("bounds", self.bounds, (None, 2))
        d = len(bounds)
        if d not in (2, 3):
            raise ValueError(f"bounds: must have 2 rows (x, y) or 3 (x, y, z), got {d}")
        if not (bounds[:, 1] > bounds[:, 0]).all():
            raise ValueError("bounds: must be [[xmin, xmax], [ymin, ymax]] with max > min")
        pos = _array("positions", self.positions, (None, d))
        n = len(pos)
        if n == 0:
            raise ValueError("positions: the swarm is empty (need at least one UAV)")
        tgt = _array("targets", self.targets, (None, d))
        if len(tgt) != n:
            raise ValueError(f"targets: {len(tgt)} targets for {n} UAVs (need one each)")
        centers = _array("obstacle_centers", self.obstacle_centers, (None, d))
        m = len(centers)
        radii = _array("obstacle_radii", self.obstacle_radii, (m,))
        vel = _array("obstacle_velocities", self.obstacle_velocities, (m, d))
        clearance = self.obstacle_clearance
        if np.ndim(clearance) == 0:
            clearance = np.full(m, clearance, dtype=float)
        clearance = _array("obstacle_clearance", clearance, (m,))
        if (radii < 0.0).any() or (clearance < 0.0).any():
            raise ValueError("obstacle_radii, obstacle_clearance: must be >= 0")
        lim = self.limits
        levels = _array("limits.speed_levels", lim.speed_levels, (None,))
        if len(levels) < 1 or (levels < 0.0).any() or levels[0] != 0.0:
            raise ValueError("limits.speed_levels: need at least one speed, all >= 0, "
                             "the first 0 (hover)")
        if self.obstacle_uavs is not None:
            uavs = np.asarray(self.obstacle_uavs)
            if uavs.shape != (m,) or uavs.dtype != bool:
                raise ValueError(f"obstacle_uavs: must be ({m},) bool, one per obstacle, got "
                                 f"{uavs.dtype} {uavs.shape}")
            object.__setattr__(self, "obstacle_uavs", uavs)
        for name, value in (("positions", pos), ("targets", tgt), ("obstacle_centers", centers),
                            ("obstacle_radii", radii), ("obstacle_velocities", vel),
                            ("obstacle_clearance", clearance), ("bounds", bounds)):
            object.__setattr__(self, name, value)
        velocities = np.zeros((n, d)) if self.velocities is None else self.velocities
        object.__setattr__(self, "velocities", _array("velocities", velocities, (n, d)))
        self._set_cylinders(d)
        self._set_classes(n)
        if d == 2:  # validation: a vertical speed limit needs the third dimension
            for name, limit in (("limits.max_vertical_speed", lim.max_vertical_speed),
                                ("uav_vertical_speeds", self.uav_vertical_speeds)):
                if limit is not None:
                    raise ValueError(f"{name}: needs a 3D workspace (3 rows of bounds)")
        check_limits(lim, self.speed_table(), self.vertical_speeds())
        if self.uav_ids is not None:
            ids = np.asarray(self.uav_ids, dtype=np.intp)
            if ids.shape != (n,):
                raise ValueError(f"uav_ids: must have shape ({n},), got {ids.shape}")
            object.__setattr__(self, "uav_ids", ids)

    def _set_cylinders(self, d: int) -> None:
        """Validate and store the cylinders (empty arrays when none; 3D only)."""
        given = [v is not None for v in (self.cylinder_centers, self.cylinder_radii,
                                         self.cylinder_z)]
        if any(given) and not all(given):
            raise ValueError("cylinder_centers, cylinder_radii, cylinder_z: give all three "
                             "or none")
        centers = _array("cylinder_centers", np.zeros((0, 2)) if self.cylinder_centers is None
                         else self.cylinder_centers, (None, 2))
        c = len(centers)
        if c and d != 3:
            raise ValueError("cylinder_centers: cylinders need a 3D workspace (3 rows of "
                             "bounds)")
        radii = _array("cylinder_radii", np.zeros(0) if self.cylinder_radii is None
                       else self.cylinder_radii, (c,))
        z = _array("cylinder_z", np.zeros((0, 2)) if self.cylinder_z is None
                   else self.cylinder_z, (c, 2))
        if (radii < 0.0).any() or not (z[:, 1] >= z[:, 0]).all():
            raise ValueError("cylinder_radii, cylinder_z: radii must be >= 0 and z = "
                             "[bottom, top] with top >= bottom")
        for name, value in (("cylinder_centers", centers), ("cylinder_radii", radii),
                            ("cylinder_z", z)):
            object.__setattr__(self, name, value)

    def _set_classes(self, n: int) -> None:
        """Validate the per-UAV radii and speed levels of a mixed swarm."""
        if self.uav_radii is not None:
            radii = _array("uav_radii", self.uav_radii, (n,))
            if not (radii > 0.0).all():
                raise ValueError("uav_radii: every radius must be > 0")
            object.__setattr__(self, "uav_radii", radii)
        if self.uav_speed_levels is not None:
            table = _array("uav_speed_levels", self.uav_speed_levels, (n, None))
            if table.shape[1] < 1 or (table[:, 0] != 0.0).any() or (
                    np.diff(table, axis=1) < 0.0).any():
                raise ValueError("uav_speed_levels: each row must start at 0 (hover) and "
                                 "not decrease")
            object.__setattr__(self, "uav_speed_levels", table)
        if self.uav_vertical_speeds is not None:
            climb = _array("uav_vertical_speeds", self.uav_vertical_speeds, (n,))
            if not (climb > 0.0).all():
                raise ValueError("uav_vertical_speeds: every vertical speed must be > 0")
            object.__setattr__(self, "uav_vertical_speeds", climb)

    @property
    def mixed(self) -> bool:
        """True when UAVs differ in radius or speed levels (a mixed swarm)."""
        return self.uav_radii is not None or self.uav_speed_levels is not None

    def radii(self) -> np.ndarray:
        """(N,) float, m: each UAV's radius."""
        if self.uav_radii is None:
            return np.full(len(self.positions), self.limits.uav_radius)
        return self.uav_radii

    def speed_table(self) -> np.ndarray:
        """(N, L) float, m/s: each UAV's speed levels (a level index ℓ means speed
        table[i, ℓ] for UAV i)."""
        if self.uav_speed_levels is None:
            levels = np.asarray(self.limits.speed_levels, dtype=float)
            return np.broadcast_to(levels, (len(self.positions), len(levels)))
        return self.uav_speed_levels

    def vertical_speeds(self) -> np.ndarray | float | None:
        """m/s: the limit on each UAV's |v_z|, (N,) for a 3D mixed swarm with
        `uav_vertical_speeds`, else limits.max_vertical_speed (None: no limit)."""
        if self.uav_vertical_speeds is not None:
            return self.uav_vertical_speeds
        return self.limits.max_vertical_speed

    @property
    def dimension(self) -> int:
        """2 or 3: the workspace's dimension (the rows of `bounds`)."""
        return len(self.bounds)

    def ids(self) -> np.ndarray:
        """(N,) int: which UAV of the start formation each observed one is."""
        return np.arange(len(self.positions)) if self.uav_ids is None else self.uav_ids


@dataclass(frozen=True, eq=False)
class Plan:
    """Controls for one step and how they were found."""

    levels: np.ndarray  # (N,) int, speed level index
    headings: np.ndarray  # (N,) float, rad in [0, 2π)
    speeds: np.ndarray  # (N,) float, m/s
    feasible: bool  # the controls satisfy every hard constraint of the step
    generations: int = 0
    evaluations: int = 0
    message: str = ""
    elevations: np.ndarray | None = None  # (N,) float, rad in [−π/2, π/2], 3D plans only
    # (None: a 2D plan; a 3D world flies it level, φ = 0)
    assignment: np.ndarray | None = None  # (N,) int, a permutation: observed UAV i takes
    # over observation.targets[assignment[i]] from this step on, and the controls fly to it;
    # only when observation.reassign (None: the targets stay as observed)

    @property
    def velocities(self) -> np.ndarray:
        """Commanded velocities: (N, 2) float, m/s, or (N, 3) for a 3D plan:
        s (cos φ cos ψ, cos φ sin ψ, sin φ)."""
        if self.elevations is None:
            return self.speeds[:, None] * np.column_stack([portable.cos(self.headings),
                                                           portable.sin(self.headings)])
        return velocity_3d(self.speeds, self.headings, self.elevations)

    def velocities_in(self, dimension: int) -> np.ndarray:
        """(N, dimension) float, m/s: the commanded velocities in a world of that
        dimension (a 2D plan flies level in 3D: a zero vertical column)."""
        v = self.velocities
        if dimension == v.shape[1]:
            return v
        if v.shape[1] < dimension:  # a planar plan flies level: zero vertical columns
            return np.column_stack([v, np.zeros((len(v), dimension - v.shape[1]))])
        raise ValueError(f"plan: a 3D plan (elevations) cannot be flown in a {dimension}D "
                         "world")
