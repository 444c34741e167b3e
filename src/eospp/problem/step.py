"""The one-step constrained problem of paper §III-A, vectorised over a population.

A candidate assigns every UAV a speed level and a heading. `StepProblem.evaluate` predicts
the next positions with eq. (1), measures the hard constraints (separation, clearance,
workspace) and the fitness of §III-C.4 in the log domain (docs/model.md, The problem), for a whole
population at once.

With acceleration limits (`[dynamics]`, `eospp.problem.dynamics`) a candidate's command is
first mapped to the velocity the plant flies (`achieved_velocity`, the world's own map),
and the hard constraints also cover the braking manoeuvre from the step's end state: a
candidate is feasible only if, after it, every UAV braking at the full rate keeps every
margin until the swarm stands still (docs/dynamics.md: why that keeps the closed loop safe).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from eospp import kernels, portable
from eospp.geometry.distance import cylinder_distance
from eospp.geometry.heading import velocity
from eospp.problem.collision import CollisionCheck
from eospp.problem.dynamics import (
    Dynamics,
    achieved_velocity,
    braking_change,
    braking_steps,
    stopping_distance,
)
from eospp.problem.fitness import Evaluation, log_fitness
from eospp.problem.pairs import DENSE_PAIRS_UP_TO, TooManyPairs, _pair_bound
from eospp.problem.pairs import MAX_PAIRS_PER_UAV as MAX_PAIRS_PER_UAV  # importable here too
from eospp.problem.pairs import packing_pairs as packing_pairs
from eospp.problem.step_constants import Step3Constants, StepConstants
from eospp.problem.way_out import WayOut

BRAKING_MARGIN = 1e-6  # m: the braking manoeuvre keeps each margin plus this, so that the
# rounding of the positions it reaches (~1e-15 m) cannot take the next step's braking
# candidate below the margin itself


@dataclass(frozen=True, eq=False)
class StepProblem:
    """One planning step: minimise the predicted distance to the targets subject to safety.

    In 2D (positions (N, 2)) a candidate is a speed level and a heading per UAV. In 3D
    (positions (N, 3), bounds (3, 2)) it also has an elevation φ per UAV: the displacement
    is s_ℓ τ (cos φ cos ψ, cos φ sin ψ, sin φ), with φ first clipped so that
    |s_ℓ sin φ| <= max_vertical_speed (`flown_elevations`, the one map, also applied to the
    plan a planner returns); obstacles are spheres, and static vertical cylinders
    (buildings) are kept clear by their clearance (`min_distance_to_cylinder`). The 2D
    problem is evaluated by the compiled kernel `eospp.kernels.step_terms`, the 3D one by its
    3D twin `step_terms_3d` and, for the cylinders, `cylinder_min_distances` (`_terms_3d`).

    Obstacles carry their own clearance (d_obs for real obstacles; d_uav for a hovering UAV
    treated as an obstacle) and a velocity that is extrapolated linearly over the step.
    Only pairs that can come within their threshold plus delta during the step are kept:
    the others contribute neither violation nor penalty, so the pruning is exact.

    A mixed swarm gives each UAV its own speed levels (`speed_table`, row i UAV
    i's; `speed_levels` is then the column-wise maximum, which bounds every reach) and its
    own radius (`uav_radii`): pair (i, j) must then keep r_i + r_j + separation_margin
    (`eospp.observation.required_separation`) instead of d_uav.
    """

    positions: np.ndarray  # (N, D) float, m, D = 2 or 3
    targets: np.ndarray  # (N, D) float, m, the assigned target of each UAV
    speed_levels: np.ndarray  # (L,) float, m/s (a mixed swarm: the column-wise maximum of
    # speed_table)
    tau: float  # s
    d_uav: float  # m
    bounds: np.ndarray  # (D, 2) float, m: [[xmin, xmax], [ymin, ymax](, [zmin, zmax])]
    obstacle_centers: np.ndarray  # (M, D) float, m: discs in 2D, spheres in 3D
    obstacle_radii: np.ndarray  # (M,) float, m
    obstacle_velocities: np.ndarray  # (M, D) float, m/s
    obstacle_clearance: np.ndarray  # (M,) float, m
    collision_check: CollisionCheck
    penalty_weight: float
    delta: float  # m
    pair_i: np.ndarray  # (K,) int, UAV pairs that may interact this step (i < j)
    pair_j: np.ndarray  # (K,) int
    near_uav: np.ndarray  # (Ko,) int, UAV/obstacle pairs that may interact this step
    near_obstacle: np.ndarray  # (Ko,) int
    velocities: np.ndarray | None = None  # (N, 2) float, m/s, flown over the last step
    # (without wind); used with dynamics only
    dynamics: Dynamics | None = None  # None: eq. (1), the command is flown as it is
    drift: np.ndarray | None = None  # (2,) float, m/s, with dynamics: the drift (the
    # disturbance observer's wind estimate) the objective's stopping point allows for
    constraint_drift: np.ndarray | None = None  # (D,) float, m/s: the drift the hard
    # constraints predict every UAV to add over the step (None: none), see `build`
    speed_table: np.ndarray | None = None  # (N, L) float, m/s, mixed swarms: row i is UAV
    # i's speed levels (None: every row speed_levels)
    uav_radii: np.ndarray | None = None  # (N,) float, m, mixed swarms: each UAV's radius
    # (None: every pair keeps d_uav)
    separation_margin: float = 0.0  # m, with uav_radii: a pair keeps r_i + r_j + this
    cylinder_centers: np.ndarray | None = None  # (C, 2) float, m, 3D: static vertical
    # cylinders' axes (None: none)
    cylinder_radii: np.ndarray | None = None  # (C,) float, m
    cylinder_z: np.ndarray | None = None  # (C, 2) float, m, [bottom, top]
    cylinder_clearance: float = 0.0  # m, kept from every cylinder (d_obs)
    cylinder_velocity: np.ndarray | None = None  # (3,) float, m/s, of every cylinder (None:
    # static; a planner posing the step in a drifting frame moves them at −drift)
    near_cylinder_uav: np.ndarray | None = None  # (Kc,) int, UAV/cylinder pairs that may
    near_cylinder: np.ndarray | None = None  # (Kc,) int            interact this step
    max_vertical_speed: float | np.ndarray | None = None  # m/s, 3D: no command climbs or
    # sinks faster ((N,) float: each UAV's, a mixed swarm's classes)
    obstacle_uavs: np.ndarray | None = None  # (M,) bool, the obstacles that are other UAVs'
    # discs (None: none); only the guidance field tells them apart
    obstacle_moving: np.ndarray | None = None  # (M,) bool, the obstacles that move in the
    # world and are not other UAVs' discs (None: those of non-zero velocity)
    way_out: WayOut | None = None  # a way out after the step (`eospp.problem.way_out`):
    # None, the step's constraints alone
    brake_for_moving: bool = True  # with dynamics, the braking manoeuvre keeps clear of
    # moving obstacles too (False: of the other UAVs and static obstacles alone, the
    # swarm's own invariant, which the fallback ranks by first)
    _cache: StepConstants | Step3Constants = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # loads the compiled kernels once per process, not in evaluate
        kernels.warm_up(self.dimension)
        constants = StepConstants if self.dimension == 2 else Step3Constants
        object.__setattr__(self, "_cache", constants.of(self))

    @property
    def dimension(self) -> int:
        """2 or 3: the columns of `positions`."""
        return self.positions.shape[1]

    @classmethod
    def build(
        cls,
        positions: np.ndarray,
        targets: np.ndarray,
        *,
        speed_levels: np.ndarray | None = None,
        tau: float,
        d_uav: float,
        bounds: np.ndarray,
        obstacle_centers: ArrayLike | None = None,
        obstacle_radii: ArrayLike | None = None,
        obstacle_velocities: ArrayLike | None = None,
        obstacle_clearance: np.ndarray | float = 1.0,
        collision_check: CollisionCheck | str = CollisionCheck.SWEPT,
        penalty_weight: float = 1.0,
        delta: float = 1.0,
        max_pairs: int | None = None,
        velocities: np.ndarray | None = None,
        dynamics: Dynamics | None = None,
        drift: np.ndarray | None = None,
        constraint_drift: np.ndarray | None = None,
        speed_table: np.ndarray | None = None,
        uav_radii: np.ndarray | None = None,
        separation_margin: float = 0.0,
        cylinder_centers: ArrayLike | None = None,
        cylinder_radii: ArrayLike | None = None,
        cylinder_z: ArrayLike | None = None,
        cylinder_clearance: float = 1.0,
        cylinder_velocity: np.ndarray | None = None,
        max_vertical_speed: float | np.ndarray | None = None,
        obstacle_uavs: np.ndarray | None = None,
        way_out_steps: int = 0,
        obstacle_moving: np.ndarray | None = None,
    ) -> StepProblem:
        """The step's problem; max_pairs: raise `TooManyPairs` rather than list more UAV
        pairs than this (None: no limit). velocities: (N, 2) float, m/s, each UAV's current
        velocity (zeros when None); dynamics: the acceleration limits (None: eq. 1, bit for
        bit the paper's problem); drift: (2,) float, m/s, with dynamics only, see
        `_braking_terms`. constraint_drift: (D,) float, m/s, a drift (the disturbance
        observer's) that the hard constraints, and they only, predict every UAV's motion to
        add, p̂ = p + τ (v + drift): the workspace and the obstacles are checked as in the
        frame that drifts with the UAVs (bounds less τ drift, obstacles at their velocity
        − drift; UAV pairs drift alike), while the objective and every field a stage reads
        stay the world's (None: eq. (1)). A mixed swarm: speed_table (N, L) float, m/s,
        each UAV's levels (instead of speed_levels), uav_radii (N,) float, m, and
        separation_margin (m).
        The dimension D is the columns of positions (N, D); in 3D
        cylinder_centers (C, 2), cylinder_radii (C,) and cylinder_z (C, 2) are static
        vertical cylinders kept `cylinder_clearance` (m) clear (moving all at
        cylinder_velocity (3,) m/s, None: static), and max_vertical_speed (m/s, None: none;
        (N,) each UAV's, a mixed swarm's classes) bounds every command's |s sin φ|.
        obstacle_uavs: (M,) bool, the obstacles that are other UAVs' discs (None: none):
        they drift with the UAVs (no constraint_drift on them). obstacle_moving: (M,) bool,
        the obstacles that move in the world (None: those of non-zero velocity; a frame
        that drifts moves static ones too); way_out_steps: also require a way out of every
        moving obstacle's path for this many steps after the step
        (`eospp.problem.way_out`; 0: none)."""
        positions = np.asarray(positions, dtype=float)
        n = len(positions)
        dim = positions.shape[1] if positions.ndim == 2 else 2
        if dim not in (2, 3):
            raise ValueError(f"positions: must be (N, 2) or (N, 3), got {positions.shape}")
        centers = np.zeros((0, dim)) if obstacle_centers is None else np.asarray(
            obstacle_centers, dtype=float).reshape(-1, dim)
        m = len(centers)
        radii = np.zeros(m) if obstacle_radii is None else np.asarray(obstacle_radii, float)
        vel = np.zeros((m, dim)) if obstacle_velocities is None else np.asarray(
            obstacle_velocities, dtype=float).reshape(-1, dim)
        # other UAVs' discs drift as the UAVs do: they are left out of the way out, and of
        # the constraint drift (a disc's velocity is its UAV's command, as a UAV's own is)
        solid = np.ones(m, dtype=bool) if obstacle_uavs is None \
            else ~np.asarray(obstacle_uavs, dtype=bool)
        moving_obstacles = solid & (np.any(vel != 0.0, axis=1) if obstacle_moving is None
                                    else np.asarray(obstacle_moving, dtype=bool))
        if constraint_drift is not None:
            constraint_drift = np.asarray(constraint_drift, dtype=float).reshape(dim)
        # the obstacles' velocities relative to the frame the constraints are checked in
        judged = vel.copy()
        if constraint_drift is not None:
            judged[solid] -= constraint_drift
        clearance = np.broadcast_to(np.asarray(obstacle_clearance, float), (m,)).copy()
        if speed_table is not None:
            speed_table = np.asarray(speed_table, dtype=float).reshape(n, -1)
            levels = speed_table.max(axis=0)
        elif speed_levels is None:
            raise ValueError("speed_levels: give the speed levels (or a speed_table)")
        else:
            levels = np.asarray(speed_levels, dtype=float)
        if uav_radii is not None:
            uav_radii = np.asarray(uav_radii, dtype=float).reshape(n)
        reach = float(levels.max()) * tau  # m, farthest a UAV moves in one step
        if dynamics is not None:  # and then while braking to a stop
            reach += float(stopping_distance(float(levels.max()), dynamics, tau,
                                             dynamics.slowest_change(tau)))
            velocities = np.zeros((n, dim)) if velocities is None else np.array(
                velocities, dtype=float).reshape(n, dim)  # its own copy: the observation's
            # array stays as observed whatever a stage does with the problem's
        else:
            velocities = None

        # the largest separation any pair needs (d_uav: every pair's without radii)
        widest = d_uav if uav_radii is None or n == 0 else (
            2.0 * float(uav_radii.max()) + separation_margin)
        pair_radius = widest + delta + 2.0 * reach
        if n <= DENSE_PAIRS_UP_TO:
            i, j = np.triu_indices(n, k=1)
            gap = np.linalg.norm(positions[i] - positions[j], axis=1)
            keep = gap < pair_radius
            pair_i, pair_j = i[keep], j[keep]
            if max_pairs is not None and len(pair_i) > max_pairs:
                raise TooManyPairs(len(pair_i), max_pairs)
        else:
            tree = cKDTree(positions)
            if max_pairs is not None and _pair_bound(positions, pair_radius) > max_pairs:
                count = (int(tree.count_neighbors(tree, pair_radius)) - n) // 2
                if count > max_pairs:
                    raise TooManyPairs(count, max_pairs)
            pairs = tree.query_pairs(pair_radius, output_type="ndarray")
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            pair_i, pair_j = pairs[:, 0], pairs[:, 1]

        if m:
            gap = _center_distances(positions, centers)
            horizon = tau if dynamics is None else tau * (1.0 + float(levels.max())
                                                           / dynamics.slowest_change(tau))
            obstacle_reach = radii + clearance + delta + reach + np.linalg.norm(
                judged, axis=1) * horizon
            near_uav, near_obstacle = np.nonzero(gap < obstacle_reach[None, :])
        else:
            near_uav = near_obstacle = np.zeros(0, dtype=np.intp)

        cyl = _cylinders(dim, cylinder_centers, cylinder_radii, cylinder_z)
        if len(cyl[1]):
            gap = cylinder_distance(positions[:, None, :] - np.column_stack(
                [cyl[0], np.zeros(len(cyl[0]))])[None, :, :], cyl[1], cyl[2][:, 0],
                cyl[2][:, 1])
            moving = np.zeros(3) if cylinder_velocity is None else np.asarray(
                cylinder_velocity, dtype=float).reshape(3)
            if constraint_drift is not None:
                moving = moving - constraint_drift
            drifting = float(np.linalg.norm(moving)) * (tau if dynamics is None else tau * (
                    1.0 + braking_steps(float(levels.max()), dynamics, tau,
                                        dynamics.slowest_change(tau))))
            near_cyl_uav, near_cyl = np.nonzero(
                gap < cylinder_clearance + delta + reach + drifting)
        else:
            near_cyl_uav = near_cyl = np.zeros(0, dtype=np.intp)

        way_out = None if not solid.any() else WayOut.of(
            positions, (levels if speed_table is None else speed_table).max(axis=-1)
            * np.ones(n), float(tau), int(way_out_steps), np.asarray(bounds, float).reshape(
                dim, 2), centers[solid], radii[solid], vel[solid], clearance[solid], dynamics,
            None if dim == 2 else _vertical_speeds(max_vertical_speed, n))
        return cls(
            positions=positions,
            targets=np.asarray(targets, dtype=float),
            speed_levels=levels,
            tau=float(tau),
            d_uav=float(d_uav),
            bounds=np.asarray(bounds, dtype=float).reshape(dim, 2),
            obstacle_centers=centers,
            obstacle_radii=radii,
            obstacle_velocities=vel,
            obstacle_clearance=clearance,
            collision_check=CollisionCheck(collision_check),
            penalty_weight=float(penalty_weight),
            delta=float(delta),
            pair_i=pair_i,
            pair_j=pair_j,
            near_uav=near_uav,
            near_obstacle=near_obstacle,
            velocities=velocities,
            dynamics=dynamics,
            drift=None if drift is None or dynamics is None else np.asarray(drift, float),
            constraint_drift=constraint_drift,
            speed_table=speed_table,
            uav_radii=uav_radii,
            separation_margin=float(separation_margin),
            obstacle_uavs=None if obstacle_uavs is None else np.asarray(obstacle_uavs, bool),
            obstacle_moving=moving_obstacles,
            **({} if dim == 2 else dict[str, Any](
                cylinder_centers=cyl[0], cylinder_radii=cyl[1], cylinder_z=cyl[2],
                cylinder_clearance=float(cylinder_clearance),
                cylinder_velocity=None if cylinder_velocity is None
                else np.asarray(cylinder_velocity, dtype=float).reshape(3),
                near_cylinder_uav=near_cyl_uav,
                near_cylinder=near_cyl,
                max_vertical_speed=_vertical_speeds(max_vertical_speed, n))),
            way_out=way_out,
        )

    @property
    def size(self) -> int:
        return len(self.positions)

    def speeds(self, levels: np.ndarray, uavs: np.ndarray | None = None) -> np.ndarray:
        """(..., N) float, m/s: each UAV's speed at its level; levels: (..., N) int. uavs:
        int indices broadcast with `levels`, the UAV of each level (default: the last axis
        is the swarm, as above)."""
        levels = np.asarray(levels)
        if self.speed_table is None:
            return self.speed_levels[levels]
        return self.speed_table[np.arange(self.size) if uavs is None else uavs, levels]

    def pair_separation(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """(K,) float, m: the separation UAV pairs (i, j) must keep (d_uav without radii;
        else r_i + r_j + separation_margin, as `observation.required_separation`)."""
        if self.uav_radii is None:
            return np.full(len(i), self.d_uav)
        return self.uav_radii[i] + self.uav_radii[j] + self.separation_margin

    @property
    def max_separation(self) -> float:
        """m: the largest separation any pair of this step needs."""
        if self.uav_radii is None or self.size == 0:
            return self.d_uav
        return 2.0 * float(self.uav_radii.max()) + self.separation_margin

    @property
    def reach(self) -> float:
        """m: the farthest a UAV can move in the step (and, with dynamics, while braking to
        a stop after it)."""
        reach = float(self.speed_levels.max()) * self.tau
        if self.dynamics is None:
            return reach
        return reach + float(stopping_distance(float(self.speed_levels.max()), self.dynamics,
                                               self.tau, self.dynamics.slowest_change(self.tau)))

    def displacements(self, levels: np.ndarray, headings: np.ndarray,
                      elevations: np.ndarray | None = None,
                      uavs: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Predicted displacement over the step, eq. (1) (with dynamics: τ times the
        velocity the plant flies): D (P, N) float arrays, m (in 3D the elevations, clipped
        by `flown_elevations`, give the third). uavs: as in `speeds` (the controls then
        those UAVs' only, (..., K); each UAV's displacement is its own control's alone)."""
        if self.dynamics is None and self.dimension == 2:
            # eq. (1) by the cached step lengths τ s_ℓ: the paper's arithmetic, bit for bit
            rows = np.arange(self.size) if uavs is None else uavs
            step = self._cache.step_length[rows, levels]
            return step * portable.cos(headings), step * portable.sin(headings)
        moved = self.tau * self.achieved_velocities(levels, headings, elevations, uavs)
        return tuple(moved[..., k] for k in range(self.dimension))

    def flown_elevations(self, levels: np.ndarray, elevations: np.ndarray | None,
                         uavs: np.ndarray | None = None) -> np.ndarray | None:
        """(..., N) float, rad: the elevations clipped into [−π/2, π/2] and, with
        `max_vertical_speed`, to |φ| <= arcsin(v_z,max / s_ℓ) at each UAV's level, so that
        |s_ℓ sin φ| <= v_z,max; what `evaluate` predicts and a 3D plan commands. None in
        3D: level flight (zeros). A 2D problem's controls have none: None (elevations given
        to it: ValueError). uavs: as in `speeds`."""
        k = self._cache
        if not isinstance(k, Step3Constants):  # a planar control has no elevation
            if elevations is not None:
                raise ValueError("elevations: a 2D problem has none")
            return None
        levels = np.asarray(levels)
        if elevations is None:
            return np.zeros(levels.shape)
        limit = k.elevation_limit[np.arange(self.size) if uavs is None else uavs, levels]
        return np.clip(np.asarray(elevations, dtype=float), -limit, limit)

    def commanded_velocities(self, levels: np.ndarray, headings: np.ndarray,
                             elevations: np.ndarray | None = None,
                             uavs: np.ndarray | None = None) -> np.ndarray:
        """(..., N, D) float, m/s: the velocities the controls command (3D: with the
        flown elevations). uavs: as in `speeds`."""
        return velocity(self.speeds(levels, uavs), headings,
                        self.flown_elevations(levels, elevations, uavs))

    def achieved_velocities(self, levels: np.ndarray, headings: np.ndarray,
                            elevations: np.ndarray | None = None,
                            uavs: np.ndarray | None = None) -> np.ndarray:
        """(..., N, D) float, m/s: the velocities the plant flies for the controls (the
        commanded ones without dynamics; elevations: 3D only, as `commanded_velocities`).
        uavs: as in `speeds`."""
        commanded = self.commanded_velocities(levels, headings, elevations, uavs)
        if self.dynamics is None:
            return commanded
        rows = slice(None) if uavs is None else uavs
        current = np.zeros(commanded.shape[-2:]) if self.velocities is None \
            else self.velocities[rows]
        return achieved_velocity(current, commanded, self.dynamics, self.tau)

    def evaluate(self, levels: np.ndarray, headings: np.ndarray,
                 elevations: np.ndarray | None = None) -> Evaluation:
        """Score P candidates. levels: (P, N) int; headings: (P, N) float, rad; elevations:
        (P, N) float, rad, 3D only (None: level flight)."""
        mean_d, violation, penalty = self._terms(levels, headings, self.penalty_weight,
                                                 elevations)
        if penalty is None:
            return Evaluation(log_fitness=mean_d, violation=violation, mean_distance=mean_d)
        return Evaluation(
            log_fitness=log_fitness(mean_d, penalty, out=penalty),
            violation=violation,
            mean_distance=mean_d,
        )

    def terms(self, levels: np.ndarray, headings: np.ndarray,
              elevations: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The parts of the fitness of P candidates: mean distance to the targets (m),
        total violation (m) and the penalty P (m², None when no pair can interact)."""
        return self._terms(levels, headings, 1.0, elevations)

    def _terms(self, levels: np.ndarray, headings: np.ndarray, weight: float,
               elevations: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """`terms` with the penalty times weight.

        Per candidate (compiled, `eospp.kernels.step_terms`): displacements by eq. (1),
        workspace excess of the predicted end points (a convex set, so the whole motion is
        then inside too; skipped when every UAV is farther than one step from the boundary,
        where it is exactly zero), then every UAV–UAV and UAV–obstacle pair term, summed per
        kind and added in the order of the definition; then, with a `way_out`, its
        shortfall (`eospp.problem.way_out`).
        """
        # Two compiled kernels: the 3D one (buildings, z bounds) scores a 2D step posed at
        # z = 0 to the same terms, at 0.63-0.65 (N = 9) and 0.49-0.50 (N = 100) of the 2D
        # kernel's speed (`python benchmarks/terms_2d_in_3d.py`), so 2D keeps its own.
        if self.dimension == 3 and self.dynamics is None:
            terms = self._terms_3d(levels, headings, elevations, weight)
        elif elevations is not None and self.dimension == 2:
            raise ValueError("elevations: a 2D problem takes none")
        elif self.dynamics is not None:
            terms = self._braking_terms(levels, headings, weight, elevations)
        else:
            terms = self._terms_2d(levels, headings, weight)
        if self.way_out is None:
            return terms
        mean_d, violation, penalty = terms
        if self.dynamics is None:
            ends, velocity = self.positions + np.stack(
                self.displacements(levels, headings, elevations), axis=-1), None
        else:
            velocity = self.achieved_velocities(levels, headings, elevations)
            ends = self.positions + self.tau * velocity
        if self.constraint_drift is not None:  # where the drift takes them
            ends = ends + self.tau * self.constraint_drift
        return mean_d, violation + self.way_out.shortfall(ends, velocity), penalty

    def _terms_2d(self, levels: np.ndarray, headings: np.ndarray, weight: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """`_terms` in 2D without dynamics (compiled, `eospp.kernels.step_terms`)."""
        k = self._cache
        assert isinstance(k, StepConstants)
        out = np.empty((3, len(levels)))
        kernels.step_terms(
            np.ascontiguousarray(levels, dtype=np.int64),
            np.ascontiguousarray(headings, dtype=float),
            k.step_length, k.x, k.y, k.tx, k.ty, k.inside, k.bounds, k.rx, k.ry, k.sx,
            k.sy, k.need, k.warn, k.first, k.second, k.near,
            self.collision_check is CollisionCheck.ENDPOINT, weight, *out)
        mean_d, violation, penalty = out
        return mean_d, violation, (penalty if k.terms else None)

    def _terms_3d(self, levels: np.ndarray, headings: np.ndarray,
                  elevations: np.ndarray | None, weight: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """`_terms` in 3D: the same terms as in 2D, in the same order (workspace excess of
        the end points, then UAV pairs and spheres, each kind summed, compiled:
        `eospp.kernels.step_terms_3d`), then the cylinders' (the swept distance by
        `eospp.kernels.cylinder_min_distances`, the compiled twin of
        `min_distance_to_cylinder`, or the end point's with the end-point check)."""
        k = self._cache
        assert isinstance(k, Step3Constants)
        levels = np.ascontiguousarray(levels, dtype=np.int64)
        if levels.ndim != 2:
            raise ValueError("levels, headings and elevations must all be (P, N) for this "
                             "problem's N UAVs")
        elevations = np.zeros(levels.shape) if elevations is None else elevations
        p_count = len(levels)
        out = np.empty((3, p_count))
        moved = np.empty((p_count, self.size, 3))
        kernels.step_terms_3d(
            levels, np.ascontiguousarray(headings, dtype=float),
            np.ascontiguousarray(elevations, dtype=float), k.step_length, k.elevation_limit,
            k.positions, k.targets, k.inside, k.bounds, k.rel, k.shift, k.need, k.warn,
            k.first, k.second, k.near, self.collision_check is CollisionCheck.ENDPOINT,
            weight, moved, *out)
        mean_d, violation, penalty = out
        if len(k.cylinder_uav):
            start, shape = k.cylinder_start, k.cylinder_shape
            rel_move = moved[:, k.cylinder_uav] - k.cylinder_shift
            swept = np.empty(rel_move.shape[:2])
            kernels.cylinder_min_distances(start, np.ascontiguousarray(rel_move), *shape,
                                           swept)
            at_end = cylinder_distance(start + rel_move, *shape) \
                if self.collision_check is CollisionCheck.ENDPOINT else swept
            w = np.maximum(k.cylinder_warn - swept, 0.0)
            violation = violation + np.maximum(k.cylinder_need - at_end, 0.0).sum(axis=-1)
            penalty = penalty + (w * w).sum(axis=-1) * weight
        return mean_d, violation, (penalty if k.terms else None)

    def _braking_terms(self, levels: np.ndarray, headings: np.ndarray, weight: float,
                       elevations: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """`_terms` under dynamics (numpy), 2D or 3D: the step flown at the plant's
        velocities, then the braking manoeuvre from its end state (every UAV commanded to
        hover, the plant braking along its velocity at its braking rate per step,
        `braking_change`, until it stands still; obstacles moving on linearly).

        Objective: the distance from each UAV's target to the point where it would come to
        rest if it braked after the step (with a drift: the point where its ground velocity
        v' + drift would come to rest, so that holding a target against a steady wind is
        the optimum), not the end point: measured at the end point, the one-step objective
        flies at full speed until the target is passed and then swings around it.

        Violation: workspace excess of each UAV's end and stopping point (the braking path
        is the straight segment between them, inside the convex workspace if both are) plus,
        per pair term, how far its closest approach falls short of its threshold, over the
        step (need) and over the braking manoeuvre (need + BRAKING_MARGIN), by the configured
        check (swept: the whole motion; endpoint: the end of the step and of each braking
        step); in 3D the buildings' the same way, over the step and over the braking
        segment (buildings drifting in the step's frame: that segment's distance less their
        drift over the whole stop). Penalty: the warning term over the step, as without
        dynamics. Without `brake_for_moving`: no moving obstacle's braking term (a disc
        closing on a braking UAV is for the way out to judge, not the swarm's invariant).
        """
        k, dyn, tau = self._cache, self.dynamics, self.tau
        assert dyn is not None
        levels = np.asarray(levels, dtype=np.int64)
        headings = np.asarray(headings, dtype=float)
        if headings.shape != levels.shape or levels.shape[-1] != self.size:
            raise ValueError("levels and headings must both be (P, N) for this problem's N UAVs")
        if levels.size and (levels.min() < 0 or levels.max() >= len(self.speed_levels)):
            raise IndexError("a speed level is out of range")
        velocity = self.achieved_velocities(levels, headings, elevations)  # (P, N, D)
        moved = tau * velocity
        end = self.positions + moved
        speed = np.linalg.norm(velocity, axis=-1)
        change = braking_change(velocity, dyn, tau)  # (P, N) m/s a braking step
        stop = end + (stopping_distance(speed, dyn, tau, change)[..., None] * _unit(velocity))
        if self.drift is None:
            aim = stop
        else:
            ground = velocity + self.drift
            aim = self.positions + tau * ground + (stopping_distance(
                np.linalg.norm(ground, axis=-1), dyn, tau, braking_change(ground, dyn, tau)
            )[..., None] * _unit(ground))
        mean_d = np.linalg.norm(self.targets - aim, axis=-1).mean(axis=-1)
        violation = _excess(end, k.bounds) + _excess(stop, k.bounds)  # (the constraints')
        if not k.terms:
            return mean_d, violation, None
        # The braking manoeuvre: every UAV at max(|v'| − k c, 0) along v' in braking step
        # k, until the swarm stands still (`kernels.braking_approach`, in closed form).
        p_count = len(levels)
        steps = braking_steps(float((speed / change).max(initial=0.0)), dyn, tau, 1.0)
        endpoint = self.collision_check is CollisionCheck.ENDPOINT
        penalty = np.zeros(p_count)
        if isinstance(k, Step3Constants):
            pairs = len(k.need)
            cyl = self._braking_cylinders(moved, stop - end, steps, endpoint)
            if cyl is not None:
                swept, braked, at_end = cyl
                w = np.maximum(k.cylinder_warn - swept, 0.0)
                penalty += (w * w).sum(axis=-1) * weight
                violation = violation + (np.maximum(k.cylinder_need - at_end, 0.0) + np.maximum(
                    k.cylinder_need + BRAKING_MARGIN - braked, 0.0)).sum(axis=-1)
            rel = [np.ascontiguousarray(k.rel[:, c]) for c in range(3)]
            shift = [np.ascontiguousarray(k.shift[:, c]) for c in range(3)]
        else:
            pairs = k.terms
            rel = [k.rx, k.ry, np.zeros(pairs)]
            shift = [k.sx, k.sy, np.zeros(pairs)]
        if pairs:
            approach = np.empty((p_count, pairs))
            braking = np.empty((p_count, pairs))
            need = k.need
            kernels.braking_approach(np.ascontiguousarray(moved), np.ascontiguousarray(velocity),
                                     tau, np.ascontiguousarray(change), steps, *rel, *shift,
                                     k.first, k.second, k.near, endpoint,
                                     need + BRAKING_MARGIN, approach, braking)
            w = np.maximum(k.warn - approach, 0.0)
            penalty = (w * w).sum(axis=-1) * weight + penalty
            braked = need + BRAKING_MARGIN - braking
            if not self.brake_for_moving:
                moving = (np.any(self.obstacle_velocities != 0.0, axis=1)
                          if self.obstacle_moving is None
                          else self.obstacle_moving)[self.near_obstacle]
                braked[:, pairs - len(moving):][:, moving] = 0.0
            lack = np.maximum(np.maximum(need - approach, 0.0), braked)
            violation = violation + lack.sum(axis=-1)
        return mean_d, violation, penalty

    def _braking_cylinders(self, moved: np.ndarray, braking: np.ndarray, steps: int,
                           endpoint: bool
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The buildings' terms of `_braking_terms` (3D): distances (P, Kc) m over the
        step (swept), over the braking segment from the step's end (moved (P, N, 3)) along
        braking (P, N, 3), less the buildings' drift over the stop, and at the step's end
        (or the swept one without the end-point check). None: no building is near."""
        k = self._cache
        assert isinstance(k, Step3Constants)
        if not len(k.cylinder_uav):
            return None
        start, shape = k.cylinder_start, k.cylinder_shape
        rel_move = np.ascontiguousarray(moved[:, k.cylinder_uav] - k.cylinder_shift)
        p_count, kc = rel_move.shape[:2]
        swept = np.empty((p_count, kc))
        kernels.cylinder_min_distances(start, rel_move, *shape, swept)
        # the braking segments, one term per candidate and building (their starts differ)
        begin = np.ascontiguousarray((start + rel_move).reshape(-1, 3))
        tiled = [np.ascontiguousarray(np.tile(a, p_count)) for a in shape]
        braked = np.empty((1, p_count * kc))
        kernels.cylinder_min_distances(begin, np.ascontiguousarray(
            braking[:, k.cylinder_uav].reshape(1, -1, 3)), *tiled, braked)
        braked = braked.reshape(p_count, kc) - float(np.linalg.norm(k.cylinder_shift)) * steps
        at_end = cylinder_distance(start + rel_move, *shape) if endpoint else swept
        return swept, braked, at_end


def _center_distances(points: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """(N, M) float, m: the distance from each of `points` (N, D) to each of `centers`
    (M, D), by components: np.linalg.norm's arithmetic over the last axis (the squares
    summed in axis order, then the square root), so the same bits, without its (N, M, D)
    temporary (a tenth of the time at 1,000 UAVs and 50 obstacles)."""
    square = np.zeros((len(points), len(centers)))
    for k in range(points.shape[1]):
        diff = points[:, k, None] - centers[None, :, k]
        square += diff * diff
    return np.sqrt(square)


def _unit(v: np.ndarray) -> np.ndarray:
    """(..., D): v / |v| (zero where v is zero)."""
    size = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, size, out=np.zeros_like(v), where=size > 0.0)


def _excess(points: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(P,) float, m: summed distance by which points (P, N, D) lie outside the box."""
    low, high = bounds[:, 0], bounds[:, 1]
    return (np.maximum(low - points, 0.0) + np.maximum(points - high, 0.0)).sum(axis=(-1, -2))


def _vertical_speeds(climb: float | np.ndarray | None, n: int) -> float | np.ndarray | None:
    """max_vertical_speed as stored: None, a float, or (N,) float, m/s (each UAV's)."""
    if climb is None:
        return None
    if np.ndim(climb) == 0:
        return float(climb)
    return np.asarray(climb, dtype=float).reshape(n)


def _cylinders(dim: int, centers: ArrayLike | None, radii: ArrayLike | None,
               z: ArrayLike | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cylinders as (C, 2) axes, (C,) radii, (C, 2) [bottom, top] arrays (empty: none)."""
    c = np.zeros((0, 2)) if centers is None else np.asarray(centers, float).reshape(-1, 2)
    r = np.zeros(len(c)) if radii is None else np.asarray(radii, float).reshape(-1)
    h = np.zeros((len(c), 2)) if z is None else np.asarray(z, float).reshape(-1, 2)
    if len(r) != len(c) or len(h) != len(c):
        raise ValueError("cylinder_centers, cylinder_radii, cylinder_z: one of each per "
                         "cylinder")
    if len(c) and dim != 3:
        raise ValueError("cylinder_centers: cylinders need a 3D problem")
    return c, r, h
