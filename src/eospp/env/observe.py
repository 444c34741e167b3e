"""What a learning agent observes: one fixed-length feature row per UAV, built from the
world's own observation O(t) (faults and limited sensing applied, as the planners see it).

Row layout (`ObservationLayout`, all float32, SI units, world frame; D = 2 or 3 axes, so
"position" is x, y or x, y, z):

- self (3 + 3D): active flag, position (m, as observed: with position noise), velocity
  (m/s, as the plant flew it over the last step, without the wind: O(t)'s velocity; 0 at
  the start), offset to the assigned target (m), radius (m: d_uav / 2 for one class) and top
  speed (m/s, the UAV's class's in a mixed swarm);
- the k nearest other UAVs still flying (2D + 2 each): relative position (m), relative
  velocity (m/s), radius (m), mask (1 real, 0 padding), nearest first;
- the k nearest obstacles of O(t) by distance to their boundary (2D + 3 each): relative
  position of the centre (m), relative velocity (m/s), radius (m), clearance to keep (m:
  d_obs, or the separation from a dropped-out UAV hovering as an obstacle of radius 0),
  mask, nearest first;
- 3D only, the k nearest static vertical cylinders (buildings) of O(t) by signed distance
  (7 each): axis offset dx, dy (m), bottom and top relative to the UAV's height (m), radius
  (m), clearance to keep (m, d_obs), mask, nearest first.

Padding rows and a dropped-out UAV's whole row are zeros. The rows hold every number of
O(t) a planner needs but the obstacles beyond the k nearest of each UAV
(`eospp.env.expert` rebuilds an Observation from them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import cylinder_distance
from eospp.world.loop import World

DENSE_UP_TO = 64  # UAVs; above this the nearest UAVs come from a k-d tree
AXES = ("x", "y", "z")
CYLINDER_FEATURES = ("dx", "dy", "bottom_dz", "top_dz", "radius", "clearance", "mask")


def self_features(dimension: int) -> tuple[str, ...]:
    axes = AXES[:dimension]
    return ("active", *axes, *(f"v{a}" for a in axes), *(f"target_d{a}" for a in axes),
            "radius", "top_speed")


def neighbor_features(dimension: int) -> tuple[str, ...]:
    axes = AXES[:dimension]
    return (*(f"d{a}" for a in axes), *(f"dv{a}" for a in axes), "radius", "mask")


def obstacle_features(dimension: int) -> tuple[str, ...]:
    axes = AXES[:dimension]
    return (*(f"d{a}" for a in axes), *(f"dv{a}" for a in axes), "radius", "clearance",
            "mask")


@dataclass(frozen=True)
class ObservationLayout:
    """Where each feature sits in a UAV's row: self, then `neighbors` UAV blocks, then
    `obstacles` obstacle blocks, then (3D) `cylinders` cylinder blocks."""

    neighbors: int = 6  # k nearest UAVs observed
    obstacles: int = 4  # k nearest obstacles (discs, spheres) observed
    cylinders: int = 0  # k nearest cylinders observed (3D only; 0 in 2D)
    dimension: int = 2  # the workspace's axes, 2 or 3

    def __post_init__(self) -> None:
        for name in ("neighbors", "obstacles", "cylinders"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name}: must be an integer >= 0, got {value!r}")
        if self.dimension not in (2, 3):
            raise ValueError(f"dimension: must be 2 or 3, got {self.dimension!r}")
        if self.dimension == 2 and self.cylinders:
            raise ValueError("cylinders: a 2D workspace has none (use 0)")

    @classmethod
    def of(cls, dimension: int, neighbors: int = 6, obstacles: int = 4, cylinders: int = 4
           ) -> ObservationLayout:
        """The layout of a `dimension`-D world's rows, with `cylinders` blocks in 3D (a 2D
        row has none, whatever `cylinders` says)."""
        return cls(neighbors, obstacles, cylinders if dimension == 3 else 0, dimension)

    @property
    def self_features(self) -> tuple[str, ...]:
        return self_features(self.dimension)

    @property
    def neighbor_features(self) -> tuple[str, ...]:
        return neighbor_features(self.dimension)

    @property
    def obstacle_features(self) -> tuple[str, ...]:
        return obstacle_features(self.dimension)

    @property
    def neighbor_start(self) -> int:
        return len(self.self_features)

    @property
    def obstacle_start(self) -> int:
        return self.neighbor_start + self.neighbors * len(self.neighbor_features)

    @property
    def cylinder_start(self) -> int:
        return self.obstacle_start + self.obstacles * len(self.obstacle_features)

    @property
    def size(self) -> int:
        """Length of one UAV's row."""
        return self.cylinder_start + self.cylinders * len(CYLINDER_FEATURES)

    def self_block(self, rows: np.ndarray) -> np.ndarray:
        """(..., 3 + 3D) view of the self features of `rows` (..., size)."""
        return rows[..., :self.neighbor_start]

    def neighbor_block(self, rows: np.ndarray) -> np.ndarray:
        """(..., neighbors, 2D + 2) view of the UAV blocks of `rows` (..., size)."""
        block = rows[..., self.neighbor_start:self.obstacle_start]
        return block.reshape(*rows.shape[:-1], self.neighbors, len(self.neighbor_features))

    def obstacle_block(self, rows: np.ndarray) -> np.ndarray:
        """(..., obstacles, 2D + 3) view of the obstacle blocks of `rows` (..., size)."""
        block = rows[..., self.obstacle_start:self.cylinder_start]
        return block.reshape(*rows.shape[:-1], self.obstacles, len(self.obstacle_features))

    def cylinder_block(self, rows: np.ndarray) -> np.ndarray:
        """(..., cylinders, 7) view of the cylinder blocks of `rows` (..., size)."""
        block = rows[..., self.cylinder_start:]
        return block.reshape(*rows.shape[:-1], self.cylinders, len(CYLINDER_FEATURES))


def features(world: World, layout: ObservationLayout) -> np.ndarray:
    """(N, layout.size) float32: every UAV's row (dropped-out UAVs: zeros)."""
    n = len(world.positions)
    out = np.zeros((n, layout.size), dtype=np.float32)
    if not world.active.any():
        return out
    obs = world.observe()
    ids = obs.ids()
    seen = obs.positions  # (A, D) m, as observed
    vel = np.asarray(obs.velocities)  # (A, D) m/s, flown (without the wind)
    radii = obs.radii()  # (A,) m
    a = len(seen)
    own = np.column_stack([np.ones(a), seen, vel, obs.targets - seen, radii,
                           obs.speed_table().max(axis=1)])
    uavs = np.zeros((a, layout.neighbors, len(layout.neighbor_features)))
    _nearest_uavs(uavs, seen, vel, radii, layout.neighbors)
    obstacles = np.zeros((a, layout.obstacles, len(layout.obstacle_features)))
    _nearest_obstacles(obstacles, seen, vel, obs.obstacle_centers, obs.obstacle_radii,
                       obs.obstacle_velocities, obs.obstacle_clearance, layout.obstacles)
    blocks = [own, uavs.reshape(a, -1), obstacles.reshape(a, -1)]
    if layout.cylinders:
        cylinders = np.zeros((a, layout.cylinders, len(CYLINDER_FEATURES)))
        _nearest_cylinders(cylinders, seen, np.asarray(obs.cylinder_centers),
                           np.asarray(obs.cylinder_radii), np.asarray(obs.cylinder_z),
                           obs.limits.d_obs, layout.cylinders)
        blocks.append(cylinders.reshape(a, -1))
    out[ids] = np.concatenate(blocks, axis=1)
    return out


def _nearest_uavs(block: np.ndarray, seen: np.ndarray, vel: np.ndarray, radii: np.ndarray,
                  k: int) -> None:
    """Fill block (A, k, 2D + 2) with the k nearest other UAVs of each, nearest first (all
    pairs for a small swarm, a k-d tree query for a large one)."""
    a, d = seen.shape
    count = min(k, a - 1)
    if count <= 0:
        return
    if a <= DENSE_UP_TO:
        d2 = np.square(seen[:, None, :] - seen[None, :, :]).sum(axis=2)
        np.fill_diagonal(d2, np.inf)
        other = np.argsort(d2, axis=1, kind="stable")[:, :count]
    else:
        _, idx = cKDTree(seen).query(seen, k=list(range(1, count + 2)))
        # Drop each UAV itself (normally the first hit; a UAV at the very same position
        # may come first instead, so look for it, else drop the farthest hit).
        is_self = idx == np.arange(a)[:, None]
        is_self[~is_self.any(axis=1), -1] = True
        keep = np.argsort(is_self, axis=1, kind="stable")[:, :count]
        other = np.take_along_axis(idx, keep, axis=1)
    block[:, :count, 0:d] = seen[other] - seen[:, None, :]
    block[:, :count, d:2 * d] = vel[other] - vel[:, None, :]
    block[:, :count, 2 * d] = radii[other]
    block[:, :count, 2 * d + 1] = 1.0


def _nearest_obstacles(block: np.ndarray, seen: np.ndarray, vel: np.ndarray,
                       centers: np.ndarray, radii: np.ndarray, velocities: np.ndarray,
                       clearance: np.ndarray, k: int) -> None:
    """Fill block (A, k, 2D + 3) with the k obstacles nearest to each UAV by boundary
    distance."""
    count = min(k, len(radii))
    if count == 0:
        return
    d = seen.shape[1]
    rel = centers[None, :, :] - seen[:, None, :]  # (A, M, D)
    gap = np.linalg.norm(rel, axis=2) - radii[None, :]
    nearest = np.argsort(gap, axis=1, kind="stable")[:, :count]  # (A, count), nearest first
    rows = np.arange(len(seen))[:, None]
    block[:, :count, 0:d] = rel[rows, nearest]
    block[:, :count, d:2 * d] = velocities[nearest] - vel[:, None, :]
    block[:, :count, 2 * d] = radii[nearest]
    block[:, :count, 2 * d + 1] = clearance[nearest]
    block[:, :count, 2 * d + 2] = 1.0


def _nearest_cylinders(block: np.ndarray, seen: np.ndarray, centers: np.ndarray,
                       radii: np.ndarray, z: np.ndarray, clearance: float, k: int) -> None:
    """Fill block (A, k, 7) with the k cylinders nearest to each UAV (3D positions
    (A, 3)) by signed distance to the solid."""
    count = min(k, len(radii))
    if count == 0:
        return
    axis = np.column_stack([centers, np.zeros(len(radii))])
    gap = cylinder_distance(seen[:, None, :] - axis[None, :, :], radii, z[:, 0], z[:, 1])
    nearest = np.argsort(gap, axis=1, kind="stable")[:, :count]
    block[:, :count, 0:2] = centers[nearest] - seen[:, None, :2]
    block[:, :count, 2] = z[nearest, 0] - seen[:, 2:3]
    block[:, :count, 3] = z[nearest, 1] - seen[:, 2:3]
    block[:, :count, 4] = radii[nearest]
    block[:, :count, 5] = clearance
    block[:, :count, 6] = 1.0
