"""The action and observation spaces of both environments (Gymnasium spaces).

Action of one UAV: `Dict(level=Discrete(L), heading=Box(0, 2π, (1,), float64))`, the
paper's control (docs/model.md, The problem): a speed level index into the UAV's speed
levels (`[limits] speed_levels`, or its class's in a mixed swarm, L the most any class has;
a class with fewer repeats its top speed) and a continuous heading in radians (wrapped into
[0, 2π); 2π is 0). A 3D world adds `elevation=Box(−π/2, π/2, (1,), float64)`, the climb
angle (a plan's elevation). Angles are continuous, not binned, so a planner's plan is an
action exactly (`eospp.env.planner_policy`), and float64 so no digit of it is lost. The
swarm's action (`SwarmEnv`) stacks them: `Dict(level=MultiDiscrete([L] * N),
heading=Box(0, 2π, (N,), float64)[, elevation=Box(−π/2, π/2, (N,), float64)])`.
`eospp.env.BoxActions` maps a normalised `Box` onto it.

Observation of one UAV: `Box((F,), float32)`, the row of `eospp.env.observe`; the swarm's:
`Box((N, F), float32)`. Bounds are ±`MAX_MAGNITUDE` (any number a scenario may hold).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from eospp.env.observe import ObservationLayout
from eospp.geometry.heading import control_angles
from eospp.observation import MAX_MAGNITUDE


def action_keys(dimension: int) -> tuple[str, ...]:
    """An action's keys in `dimension` (2 or 3) dimensions: level, heading[, elevation]."""
    return ("level", *(a.name for a in control_angles(dimension)))


def quoted_keys(keys: tuple[str, ...]) -> str:
    """Keys as an error message lists them: 'level', 'heading' and 'elevation'."""
    quoted = [f"'{k}'" for k in keys]
    return f"{', '.join(quoted[:-1])} and {quoted[-1]}"


def _angle_boxes(dimension: int, shape: tuple[int, ...]) -> dict[str, spaces.Box]:
    return {a.name: spaces.Box(a.low, a.high, shape=shape, dtype=np.float64)
            for a in control_angles(dimension)}


def uav_action_space(n_levels: int, dimension: int = 2) -> spaces.Dict:
    return spaces.Dict({"level": spaces.Discrete(n_levels), **_angle_boxes(dimension, (1,))})


def swarm_action_space(size: int, n_levels: int, dimension: int = 2) -> spaces.Dict:
    return spaces.Dict({"level": spaces.MultiDiscrete(np.full(size, n_levels)),
                        **_angle_boxes(dimension, (size,))})


def uav_observation_space(layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(layout.size,), dtype=np.float32)


def swarm_observation_space(size: int, layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(size, layout.size),
                      dtype=np.float32)
