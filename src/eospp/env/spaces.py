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
from eospp.geometry.heading import TWO_PI
from eospp.observation import MAX_MAGNITUDE

HALF_PI = 0.5 * np.pi


def uav_action_space(n_levels: int, dimension: int = 2) -> spaces.Dict:
    parts = {"level": spaces.Discrete(n_levels),
             "heading": spaces.Box(0.0, TWO_PI, shape=(1,), dtype=np.float64)}
    if dimension == 3:
        parts["elevation"] = spaces.Box(-HALF_PI, HALF_PI, shape=(1,), dtype=np.float64)
    return spaces.Dict(parts)


def swarm_action_space(size: int, n_levels: int, dimension: int = 2) -> spaces.Dict:
    parts = {"level": spaces.MultiDiscrete(np.full(size, n_levels)),
             "heading": spaces.Box(0.0, TWO_PI, shape=(size,), dtype=np.float64)}
    if dimension == 3:
        parts["elevation"] = spaces.Box(-HALF_PI, HALF_PI, shape=(size,), dtype=np.float64)
    return spaces.Dict(parts)


def uav_observation_space(layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(layout.size,), dtype=np.float32)


def swarm_observation_space(size: int, layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(size, layout.size),
                      dtype=np.float32)
