"""The reward of one step, per UAV: progress along the guidance distance to the assigned
target, minus penalties for executed margin violations, collisions and time.

r_i = w_progress (g_i(t) − g_i(t+1)) − w_margin (max(0, d_uav − s_i) + max(0, d_obs − c_i))
      − w_collision [s_i < collision_distance or c_i < 0] − w_time

with g_i the guidance distance of UAV i to its assigned target, s_i its minimum distance to
another UAV and c_i to an obstacle boundary over the executed (swept) motion of the step.
The swarm's reward is the sum over the UAVs flying during the step.

The guidance distance is a hook (`GuidanceDistance`): by default the geodesic cost-to-go
around the static obstacles in 2D (`GeodesicGuidance`, the planners' guidance field) and
the straight-line distance in 3D; pass `guidance=euclidean_guidance` for straight lines
in 2D too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from eospp.scenario import Instance

if TYPE_CHECKING:
    from eospp.problem.guidance import GuidanceField


class GuidanceDistance(Protocol):
    """The distance left to fly: (instance, positions (A, D) m, target index (A,) int into
    `instance.targets`) -> (A,) float, m. Built per call from the instance, so a field can
    be cached per instance (its obstacles are sampled per episode)."""

    def __call__(self, instance: Instance, positions: np.ndarray, targets: np.ndarray
                 ) -> np.ndarray: ...


def euclidean_guidance(instance: Instance, positions: np.ndarray, targets: np.ndarray
                       ) -> np.ndarray:
    """Straight-line distance to the assigned target point, m (the default in 3D)."""
    return np.linalg.norm(positions - instance.targets[targets], axis=1)


class GeodesicGuidance:
    """The cost-to-go around the instance's static obstacles (`problem.guidance`, discs
    inflated by d_obs), per UAV to its target point: the default guidance distance. The
    field is planar: a 3D instance gets the straight-line distance (`euclidean_guidance`).

    One field per instance (a new episode has a new instance), built lazily: a target's
    shortest paths are computed on the first query that needs them.
    """

    def __init__(self) -> None:
        self._instance: Instance | None = None
        self._field: GuidanceField | None = None

    def __call__(self, instance: Instance, positions: np.ndarray, targets: np.ndarray
                 ) -> np.ndarray:
        if instance.scenario.dimensions == 3:  # the field is planar: 3D is straight
            return euclidean_guidance(instance, positions, targets)
        if instance is not self._instance:
            from eospp.problem.guidance import GuidanceField

            static = ~np.any(instance.obstacle_velocities != 0.0, axis=1)
            self._field = GuidanceField.build(
                instance.targets, instance.obstacle_centers[static],
                instance.obstacle_radii[static], np.asarray(instance.scenario.bounds),
                inflation=instance.scenario.limits.d_obs, eager=False)
            self._instance = instance
        assert self._field is not None  # built above
        return self._field.cost_to_go_one(np.asarray(positions, dtype=float),
                                          np.asarray(targets, dtype=np.int64))


@dataclass(frozen=True)
class RewardWeights:
    """The weights of the reward terms (module docstring)."""

    progress: float = 1.0  # per m of progress along the guidance distance
    margin: float = 1.0  # per m of executed margin violation (d_uav, d_obs), per step
    collision: float = 10.0  # per UAV in a collision (the episode ends there)
    time: float = 0.01  # per UAV per step

    def __post_init__(self) -> None:
        for name in ("progress", "margin", "collision", "time"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"reward.{name}: must be a finite number >= 0, got {value!r}")


def step_rewards(weights: RewardWeights, before: np.ndarray, after: np.ndarray,
                 separation: np.ndarray, clearance: np.ndarray, *, d_uav: float,
                 d_obs: float, collision_distance: float) -> np.ndarray:
    """(A,) float: the reward of each UAV flying during the step.

    before, after: (A,) m, guidance distance at the start and end of the step; separation,
    clearance: (A,) m, over the executed motion (inf: nobody near, no obstacle).
    """
    violation = np.maximum(0.0, d_uav - separation) + np.maximum(0.0, d_obs - clearance)
    collided = (separation < collision_distance) | (clearance < 0.0)
    return (weights.progress * (before - after) - weights.margin * violation
            - weights.collision * collided - weights.time)
