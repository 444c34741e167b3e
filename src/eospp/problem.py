"""The one-step constrained problem of paper §III-A, vectorised over a population.

A candidate assigns every UAV a speed level and a heading. `StepProblem.evaluate` predicts
the next positions with eq. (1), measures the hard constraints (separation, clearance,
workspace) and the fitness of §III-C.4 in the log domain (SPEC §1), for a whole population
at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry import min_distance_xy

DENSE_PAIRS_UP_TO = 64  # UAVs; above this, candidate pairs come from a k-d tree


class CollisionCheck(StrEnum):
    """How the hard constraints are measured over a step."""

    SWEPT = "swept"  # minimum distance over the whole straight-line motion
    ENDPOINT = "endpoint"  # predicted end points only, as in the paper's formulation


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Scores of a population of P candidates."""

    log_fitness: np.ndarray  # (P,) float, log f = log(J + w_p P)
    violation: np.ndarray  # (P,) float, m, total amount by which hard constraints fail
    mean_distance: np.ndarray  # (P,) float, m, mean predicted distance to the targets

    @property
    def feasible(self) -> np.ndarray:
        """(P,) bool."""
        return self.violation <= 0.0


@dataclass(frozen=True, eq=False)
class StepProblem:
    """One planning step: minimise the predicted distance to the targets subject to safety.

    Obstacles carry their own clearance (d_obs for real obstacles; d_uav for a hovering UAV
    treated as an obstacle) and a velocity that is extrapolated linearly over the step.
    Only pairs that can come within their threshold plus delta during the step are kept:
    the others contribute neither violation nor penalty, so the pruning is exact.
    """

    positions: np.ndarray  # (N, 2) float, m
    targets: np.ndarray  # (N, 2) float, m, the assigned target of each UAV
    speed_levels: np.ndarray  # (L,) float, m/s
    tau: float  # s
    d_uav: float  # m
    bounds: np.ndarray  # (2, 2) float, m: [[xmin, xmax], [ymin, ymax]]
    obstacle_centers: np.ndarray  # (M, 2) float, m
    obstacle_radii: np.ndarray  # (M,) float, m
    obstacle_velocities: np.ndarray  # (M, 2) float, m/s
    obstacle_clearance: np.ndarray  # (M,) float, m
    collision_check: CollisionCheck
    penalty_weight: float
    delta: float  # m
    pair_i: np.ndarray  # (K,) int, UAV pairs that may interact this step (i < j)
    pair_j: np.ndarray  # (K,) int
    near_uav: np.ndarray  # (Ko,) int, UAV/obstacle pairs that may interact this step
    near_obstacle: np.ndarray  # (Ko,) int

    @classmethod
    def build(
        cls,
        positions: np.ndarray,
        targets: np.ndarray,
        *,
        speed_levels: np.ndarray,
        tau: float,
        d_uav: float,
        bounds: np.ndarray,
        obstacle_centers: np.ndarray | None = None,
        obstacle_radii: np.ndarray | None = None,
        obstacle_velocities: np.ndarray | None = None,
        obstacle_clearance: np.ndarray | float = 1.0,
        collision_check: CollisionCheck | str = CollisionCheck.SWEPT,
        penalty_weight: float = 1.0,
        delta: float = 1.0,
    ) -> StepProblem:
        positions = np.asarray(positions, dtype=float)
        n = len(positions)
        centers = np.zeros((0, 2)) if obstacle_centers is None else np.asarray(
            obstacle_centers, dtype=float).reshape(-1, 2)
        m = len(centers)
        radii = np.zeros(m) if obstacle_radii is None else np.asarray(obstacle_radii, float)
        vel = np.zeros((m, 2)) if obstacle_velocities is None else np.asarray(
            obstacle_velocities, dtype=float).reshape(-1, 2)
        clearance = np.broadcast_to(np.asarray(obstacle_clearance, float), (m,)).copy()
        levels = np.asarray(speed_levels, dtype=float)
        reach = float(levels.max()) * tau  # m, farthest a UAV moves in one step

        pair_radius = d_uav + delta + 2.0 * reach
        if n <= DENSE_PAIRS_UP_TO:
            i, j = np.triu_indices(n, k=1)
            gap = np.linalg.norm(positions[i] - positions[j], axis=1)
            keep = gap < pair_radius
            pair_i, pair_j = i[keep], j[keep]
        else:
            pairs = cKDTree(positions).query_pairs(pair_radius, output_type="ndarray")
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            pair_i, pair_j = pairs[:, 0], pairs[:, 1]

        if m:
            gap = np.linalg.norm(positions[:, None, :] - centers[None, :, :], axis=2)
            obstacle_reach = radii + clearance + delta + reach + np.linalg.norm(vel, axis=1) * tau
            near_uav, near_obstacle = np.nonzero(gap < obstacle_reach[None, :])
        else:
            near_uav = near_obstacle = np.zeros(0, dtype=np.intp)

        return cls(
            positions=positions,
            targets=np.asarray(targets, dtype=float),
            speed_levels=levels,
            tau=float(tau),
            d_uav=float(d_uav),
            bounds=np.asarray(bounds, dtype=float).reshape(2, 2),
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
        )

    @property
    def size(self) -> int:
        return len(self.positions)

    def displacements(self, levels: np.ndarray, headings: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Predicted displacement over the step, eq. (1): two (P, N) float arrays, m."""
        step = self.speed_levels[levels] * self.tau
        return step * np.cos(headings), step * np.sin(headings)

    def evaluate(self, levels: np.ndarray, headings: np.ndarray) -> Evaluation:
        """Score P candidates. levels: (P, N) int; headings: (P, N) float, rad."""
        dx, dy = self.displacements(levels, headings)
        px = self.positions[:, 0] + dx
        py = self.positions[:, 1] + dy

        # Objective J = exp(mean_i d_i), kept as its logarithm mean_i d_i.
        ex = self.targets[:, 0] - px
        ey = self.targets[:, 1] - py
        mean_d = np.sqrt(ex * ex + ey * ey).mean(axis=1)

        # Workspace: predicted end points inside the bounds (a convex set, so the whole
        # straight-line motion is then inside too).
        (x0, x1), (y0, y1) = self.bounds
        violation = (np.maximum(x0 - px, 0.0) + np.maximum(px - x1, 0.0)
                     + np.maximum(y0 - py, 0.0) + np.maximum(py - y1, 0.0)).sum(axis=1)
        penalty = np.zeros(len(levels))
        endpoint = self.collision_check is CollisionCheck.ENDPOINT

        if len(self.pair_i):
            i, j = self.pair_i, self.pair_j
            rx = self.positions[i, 0] - self.positions[j, 0]
            ry = self.positions[i, 1] - self.positions[j, 1]
            rdx = dx[:, i] - dx[:, j]
            rdy = dy[:, i] - dy[:, j]
            swept = min_distance_xy(rx, ry, rdx, rdy)
            check = np.hypot(rx + rdx, ry + rdy) if endpoint else swept
            violation = violation + np.maximum(self.d_uav - check, 0.0).sum(axis=1)
            warn = np.maximum(self.d_uav + self.delta - swept, 0.0)
            penalty = penalty + (warn * warn).sum(axis=1)

        if len(self.near_uav):
            u, o = self.near_uav, self.near_obstacle
            rx = self.positions[u, 0] - self.obstacle_centers[o, 0]
            ry = self.positions[u, 1] - self.obstacle_centers[o, 1]
            rdx = dx[:, u] - self.obstacle_velocities[o, 0] * self.tau
            rdy = dy[:, u] - self.obstacle_velocities[o, 1] * self.tau
            swept = min_distance_xy(rx, ry, rdx, rdy)
            check = np.hypot(rx + rdx, ry + rdy) if endpoint else swept
            need = self.obstacle_radii[o] + self.obstacle_clearance[o]
            violation = violation + np.maximum(need - check, 0.0).sum(axis=1)
            warn = np.maximum(need + self.delta - swept, 0.0)
            penalty = penalty + (warn * warn).sum(axis=1)

        # log f = log(exp(mean_d) + w_p P) without overflow (SPEC §1); log 0 = -inf.
        with np.errstate(divide="ignore"):
            log_penalty = np.log(self.penalty_weight * penalty)
        return Evaluation(
            log_fitness=np.logaddexp(mean_d, log_penalty),
            violation=violation,
            mean_distance=mean_d,
        )
