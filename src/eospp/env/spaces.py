"""The action and observation spaces of both environments (Gymnasium spaces).

Action of one UAV: `Dict(level=Discrete(L), heading=Box(0, 2π, (1,), float64))`, the
paper's control (docs/model.md, The problem): a speed level index into `[limits] speed_levels` and a
continuous heading in radians (wrapped into [0, 2π); 2π is 0). The heading is continuous, not
binned, so a planner's plan is an action exactly (`eospp.env.planner_policy`), and float64 so no
digit of it is lost. The swarm's action (`SwarmEnv`) stacks them:
`Dict(level=MultiDiscrete([L] * N), heading=Box(0, 2π, (N,), float64))`.

Observation of one UAV: `Box((F,), float32)`, the row of `eospp.env.observe`; the swarm's:
`Box((N, F), float32)`. Bounds are ±`MAX_MAGNITUDE` (any number a scenario may hold).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from eospp.env.observe import ObservationLayout
from eospp.geometry.heading import TWO_PI
from eospp.observation import MAX_MAGNITUDE


def uav_action_space(n_levels: int) -> spaces.Dict:
    return spaces.Dict({"level": spaces.Discrete(n_levels),
                        "heading": spaces.Box(0.0, TWO_PI, shape=(1,), dtype=np.float64)})


def swarm_action_space(size: int, n_levels: int) -> spaces.Dict:
    return spaces.Dict({"level": spaces.MultiDiscrete(np.full(size, n_levels)),
                        "heading": spaces.Box(0.0, TWO_PI, shape=(size,), dtype=np.float64)})


def uav_observation_space(layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(layout.size,), dtype=np.float32)


def swarm_observation_space(size: int, layout: ObservationLayout) -> spaces.Box:
    return spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE, shape=(size, layout.size),
                      dtype=np.float32)
