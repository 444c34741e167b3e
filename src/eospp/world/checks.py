"""The checks of an executed motion (`eospp.world.loop.World.step`): each UAV's least
separation from the others and gap to every obstacle boundary over the whole step (swept
along the straight line, or segment by segment along a physics plant's sampled path), the
spheres moving linearly over the step, the buildings (vertical cylinders) static. Above
`DENSE_CHECK_UP_TO` UAVs the pairs come from a k-d tree broad phase instead of all pairs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.observation import required_separation
from eospp.scenario import Instance

DENSE_CHECK_UP_TO = 64  # UAVs; above this the executed-motion check uses a k-d tree


@functools.cache
def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def _pair_candidates(start: np.ndarray, within: float) -> tuple[np.ndarray, np.ndarray]:
    n = len(start)
    if n <= DENSE_CHECK_UP_TO:
        return _all_pairs(n)
    pairs = cKDTree(start).query_pairs(within, output_type="ndarray")
    return pairs[:, 0], pairs[:, 1]


def executed_separations(start: np.ndarray, end: np.ndarray, horizon: float,
                         radii: np.ndarray | None = None, unit: float = 1.0) -> np.ndarray:
    """Each UAV's minimum distance to any other over the executed straight-line motion.

    start, end: (N, D) float, m (D = 2 or 3). Returns (N,) float, m. For large swarms only
    pairs that start within `horizon` plus twice the largest displacement are examined; a
    UAV with no such pair gets inf, and a minimum above `horizon` may be larger than the
    true one, which is all that matters for safety. radii: (N,) float, m, a mixed swarm's:
    each pair's distance is then scaled to unit / required_separation(r_i, r_j) (unit =
    d_uav: the default class's metres).
    """
    n = len(start)
    per_uav = np.full(n, np.inf)
    if n < 2:
        return per_uav
    reach = float(np.max(np.linalg.norm(end - start, axis=1)))
    i, j = _pair_candidates(start, horizon + 2.0 * reach)
    if len(i) == 0:
        return per_uav
    rel0 = start[i] - start[j]
    d = min_distance_over_step(rel0, (end[i] - end[j]) - rel0)
    if radii is not None:
        d = d * (unit / required_separation(radii[i], radii[j]))
    np.minimum.at(per_uav, i, d)
    np.minimum.at(per_uav, j, d)
    return per_uav


def executed_separation(start: np.ndarray, end: np.ndarray, horizon: float) -> float:
    """Minimum distance between any two UAVs over the executed straight-line motion, m
    (inf for fewer than two UAVs); see `executed_separations`."""
    return float(executed_separations(start, end, horizon).min(initial=np.inf))


@dataclass(frozen=True, eq=False)
class Cylinders:
    """The static vertical cylinders of a 3D world (C = 0 in 2D)."""

    centers: np.ndarray  # (C, 2) float, m, the axes (x, y)
    radii: np.ndarray  # (C,) float, m
    z: np.ndarray  # (C, 2) float, m, [bottom, top]

    @classmethod
    def of(cls, instance: Instance) -> Cylinders:
        return cls(instance.cylinder_centers, instance.cylinder_radii, instance.cylinder_z)

    def __len__(self) -> int:
        return len(self.radii)

    def gaps(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """(N, C) float, m: each UAV's minimum signed distance to each cylinder (side and
        caps) over its straight motion start -> end ((N, 3) m each); negative: inside."""
        axis = np.column_stack([self.centers, np.zeros(len(self))])  # (C, 3)
        rel0 = start[:, None, :] - axis[None, :, :]
        move = (end - start)[:, None, :]
        return min_distance_to_cylinder(rel0, move, self.radii[None, :], self.z[None, :, 0],
                                        self.z[None, :, 1])


NO_CYLINDERS = Cylinders(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))


def _obstacle_gaps(start: np.ndarray, end: np.ndarray, centers0: np.ndarray,
                   centers1: np.ndarray, radii: np.ndarray,
                   cylinders: Cylinders = NO_CYLINDERS) -> np.ndarray:
    """(N, M + C) float, m: each UAV's minimum distance to each obstacle boundary over the
    step, the M discs or spheres first, then the C cylinders (3D)."""
    rel0 = start[:, None, :] - centers0[None, :, :]
    rel1 = end[:, None, :] - centers1[None, :, :]
    gap = min_distance_over_step(rel0, rel1 - rel0) - radii[None, :]
    if len(cylinders) == 0:
        return gap
    return np.concatenate([gap, cylinders.gaps(start, end)], axis=1)


def executed_clearance(start: np.ndarray, end: np.ndarray, centers0: np.ndarray,
                       centers1: np.ndarray, radii: np.ndarray) -> tuple[float, int, int]:
    """Minimum distance from any UAV to any obstacle boundary over the step, and who."""
    if len(centers0) == 0 or len(start) == 0:
        return float("inf"), -1, -1
    gap = _obstacle_gaps(start, end, centers0, centers1, radii)
    u, o = np.unravel_index(int(np.argmin(gap)), gap.shape)
    return float(gap[u, o]), int(u), int(o)


def executed_checks(start: np.ndarray, end: np.ndarray, path: np.ndarray | None,
                    centers0: np.ndarray, centers1: np.ndarray, radii: np.ndarray,
                    horizon: float, cylinders: Cylinders = NO_CYLINDERS, *,
                    uav_radii: np.ndarray | None = None, unit: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray | None]:
    """Each UAV's min separation (N,) and gap to each obstacle boundary (N, M + C; None
    without obstacles) over the step's motion: the straight line start → end, or segment by
    segment along a sampled path (K + 1, N, D), the spheres moving linearly over the step,
    the cylinders static. uav_radii, unit: a mixed swarm's, see `executed_separations`."""
    count = len(radii) + len(cylinders)
    if path is None:
        sep = executed_separations(start, end, horizon, uav_radii, unit)
        gap = _obstacle_gaps(start, end, centers0, centers1, radii, cylinders) if count \
            else None
        return sep, gap
    k = len(path) - 1
    sep = np.full(len(start), np.inf)
    gap = np.full((len(start), count), np.inf)
    for j in range(k):
        np.minimum(sep, executed_separations(path[j], path[j + 1], horizon, uav_radii, unit),
                   out=sep)
        if count:
            c0 = centers0 + (centers1 - centers0) * (j / k)
            c1 = centers0 + (centers1 - centers0) * ((j + 1) / k)
            np.minimum(gap, _obstacle_gaps(path[j], path[j + 1], c0, c1, radii, cylinders),
                       out=gap)
    return sep, (gap if count else None)
