"""The one-step constrained problem of paper §III-A, vectorised over a population.

A candidate assigns every UAV a speed level and a heading. `StepProblem.evaluate` predicts
the next positions with eq. (1), measures the hard constraints (separation, clearance,
workspace) and the fitness of §III-C.4 in the log domain (SPEC §1), for a whole population
at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry import min_distance_xy

DENSE_PAIRS_UP_TO = 64  # UAVs; above this, candidate pairs come from a k-d tree
MATMUL_GATHER_UP_TO = 16_384  # N × (pairs + obstacle pairs); above, gather by fancy indexing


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
    _cache: _StepConstants = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cache", _StepConstants.of(self))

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
        step = self._cache.step_length.take(levels)
        return step * np.cos(headings), step * np.sin(headings)

    def evaluate(self, levels: np.ndarray, headings: np.ndarray) -> Evaluation:
        """Score P candidates. levels: (P, N) int; headings: (P, N) float, rad."""
        mean_d, violation, penalty = self.terms(levels, headings)
        if penalty is None:
            return Evaluation(log_fitness=mean_d, violation=violation, mean_distance=mean_d)
        # log f = log(exp(mean_d) + w_p P) without overflow (SPEC §1); log 0 = -inf.
        penalty = penalty * self.penalty_weight
        with np.errstate(divide="ignore"):
            np.log(penalty, out=penalty)
        return Evaluation(
            log_fitness=np.logaddexp(mean_d, penalty, out=penalty),
            violation=violation,
            mean_distance=mean_d,
        )

    def terms(self, levels: np.ndarray, headings: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The parts of the fitness of P candidates: mean distance to the targets (m),
        total violation (m) and the penalty P (m², None when no pair can interact).

        Every pair term (UAV–UAV and UAV–obstacle) is computed in one set of (P, K + Ko)
        arrays; the sums are taken per kind and added in the order of the definition, so
        the result does not depend on how the terms were batched.
        """
        k = self._cache
        p, n = levels.shape
        step = k.step_length.take(levels)
        disp = np.empty((2, p, n))
        dx, dy = disp
        np.cos(headings, out=dx)
        dx *= step
        np.sin(headings, out=dy)
        dy *= step
        px = k.x + dx
        py = k.y + dy

        # Objective J = exp(mean_i d_i), kept as its logarithm mean_i d_i.
        ex = k.tx - px
        ey = k.ty - py
        ex *= ex
        ey *= ey
        ex += ey
        mean_d = np.sqrt(ex, out=ex).sum(axis=1)
        mean_d /= n

        violation = None
        if not k.inside:
            # Workspace: predicted end points inside the bounds (a convex set, so the whole
            # straight-line motion is then inside too). Skipped when every UAV is farther
            # than one step from the boundary: then it is exactly zero.
            (x0, x1), (y0, y1) = self.bounds
            violation = (np.maximum(x0 - px, 0.0) + np.maximum(px - x1, 0.0)
                         + np.maximum(y0 - py, 0.0) + np.maximum(py - y1, 0.0)).sum(axis=1)
        penalty = None

        if k.terms:
            # Relative displacement of each pair over the step (an obstacle moves linearly).
            if k.gather is not None:
                rel = (disp.reshape(2 * p, n) @ k.gather).reshape(2, p, -1)
            else:
                rel = disp[:, :, k.first] - disp[:, :, k.second] if k.n_pairs else None
                if k.n_near:
                    near = disp[:, :, k.near]
                    rel = near if rel is None else np.concatenate([rel, near], axis=2)
            if k.obstacle_shift is not None:
                rel -= k.obstacle_shift
            rdx, rdy = rel
            swept = min_distance_xy(k.rx, k.ry, rdx, rdy)
            if self.collision_check is CollisionCheck.ENDPOINT:
                check = np.hypot(k.rx + rdx, k.ry + rdy)
            else:
                check = swept
            terms = np.empty((2, p, k.terms))
            lack, warn = terms
            np.subtract(k.need, check, out=lack)
            np.maximum(lack, 0.0, out=lack)
            np.subtract(k.warn, swept, out=warn)
            np.maximum(warn, 0.0, out=warn)
            warn *= warn
            for part in (slice(0, k.n_pairs), slice(k.n_pairs, k.terms)):
                if part.stop > part.start:
                    v, pen = terms[:, :, part].sum(axis=2)
                    violation = v if violation is None else violation + v
                    penalty = pen if penalty is None else penalty + pen

        if violation is None:
            violation = np.zeros(p)
        return mean_d, violation, penalty


@dataclass(frozen=True, eq=False)
class _StepConstants:
    """What `StepProblem.evaluate` needs that does not change within a step.

    Pair terms are laid out as K UAV pairs followed by Ko UAV/obstacle pairs: relative start
    position (rx, ry), the thresholds of the violation (need) and of the penalty (warn), and
    how to get each term's relative displacement from the (2, P, N) displacements: a ±1
    incidence matrix (`gather`, a matrix product, exact since each column has at most two
    non-zero entries) for small problems, index arrays for large ones.
    """

    step_length: np.ndarray  # (L,) float, m, speed level times tau
    x: np.ndarray  # (N,) float, m
    y: np.ndarray
    tx: np.ndarray  # (N,) float, m, targets
    ty: np.ndarray
    inside: bool  # every UAV is more than one step from the workspace boundary
    n_pairs: int  # K
    n_near: int  # Ko
    terms: int  # K + Ko
    rx: np.ndarray  # (K + Ko,) float, m
    ry: np.ndarray
    need: np.ndarray  # (K + Ko,) float, m, d_uav or r_o + clearance
    warn: np.ndarray  # (K + Ko,) float, m, need + delta
    gather: np.ndarray | None  # (N, K + Ko) float
    first: np.ndarray  # (K,) int
    second: np.ndarray  # (K,) int
    near: np.ndarray  # (Ko,) int
    obstacle_shift: np.ndarray | None  # (2, 1, K + Ko) float, m; None when all are static

    @classmethod
    def of(cls, pb: StepProblem) -> _StepConstants:
        pos, tgt = pb.positions, pb.targets
        n = len(pos)
        i, j = np.asarray(pb.pair_i, dtype=np.intp), np.asarray(pb.pair_j, dtype=np.intp)
        u, o = np.asarray(pb.near_uav, dtype=np.intp), np.asarray(pb.near_obstacle, np.intp)
        kp, ko = len(i), len(u)
        reach = float(np.max(pb.speed_levels)) * pb.tau if len(pb.speed_levels) else 0.0
        (x0, x1), (y0, y1) = pb.bounds
        margin = 1e-9 * (1.0 + max(abs(x0), abs(x1), abs(y0), abs(y1)))
        inside = bool(n == 0 or (
            np.all(pos[:, 0] - reach > x0 + margin) and np.all(pos[:, 0] + reach < x1 - margin)
            and np.all(pos[:, 1] - reach > y0 + margin)
            and np.all(pos[:, 1] + reach < y1 - margin)))
        need_o = pb.obstacle_radii[o] + pb.obstacle_clearance[o]
        vel_shift = None
        if ko:
            sx = pb.obstacle_velocities[o, 0] * pb.tau
            sy = pb.obstacle_velocities[o, 1] * pb.tau
            if np.any(sx != 0.0) or np.any(sy != 0.0):
                vel_shift = np.zeros((2, 1, kp + ko))
                vel_shift[0, 0, kp:] = sx
                vel_shift[1, 0, kp:] = sy
        gather = None
        if kp + ko and n * (kp + ko) <= MATMUL_GATHER_UP_TO:
            gather = np.zeros((n, kp + ko))
            cols = np.arange(kp)
            gather[i, cols] = 1.0
            gather[j, cols] = -1.0
            gather[u, kp + np.arange(ko)] = 1.0
        return cls(
            step_length=pb.speed_levels * pb.tau,
            x=np.ascontiguousarray(pos[:, 0]),
            y=np.ascontiguousarray(pos[:, 1]),
            tx=np.ascontiguousarray(tgt[:, 0]),
            ty=np.ascontiguousarray(tgt[:, 1]),
            inside=inside,
            n_pairs=kp,
            n_near=ko,
            terms=kp + ko,
            rx=np.concatenate([pos[i, 0] - pos[j, 0], pos[u, 0] - pb.obstacle_centers[o, 0]]),
            ry=np.concatenate([pos[i, 1] - pos[j, 1], pos[u, 1] - pb.obstacle_centers[o, 1]]),
            need=np.concatenate([np.full(kp, pb.d_uav), need_o]),
            warn=np.concatenate([np.full(kp, pb.d_uav + pb.delta), need_o + pb.delta]),
            gather=gather,
            first=i,
            second=j,
            near=u,
            obstacle_shift=vel_shift,
        )
