"""Reinforcement-learning environments on the world of `eospp run`.

- `SwarmEnv(scenario)`: a Gymnasium `Env`, the whole swarm as one agent;
- `parallel_env(scenario)`: a PettingZoo `ParallelEnv`, one agent per UAV;
- `BoxActions(env)`: `SwarmEnv` with a normalised `Box` action and flat observations (for
  Stable-Baselines3 and the like);
- `planner_policy(name)`: eospp and its peers as policies inside either environment;
- `Expert(scenario)`: a planner as `policy(observation) -> action`, from the observation
  rows alone (labels for imitation learning);
- `run_episode(env, policy, seed)`: one SwarmEnv episode, its return and last info.

`scenario` is a built-in name (`"wind"`), a TOML path or a `Scenario`. Obstacles (fixed,
random, moving), wind, faults and limited sensing are those of the world model
(`eospp.world.loop.World`); `reset(seed=S)` is the world of `eospp run --seed S`. Spaces:
`eospp.env.spaces`; observation rows: `eospp.env.observe`; reward: `eospp.env.reward`.
Needs the `env` extra (`pip install "eospp[env]"`: gymnasium, pettingzoo).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from eospp.env.core import ENV_EXTRA

_EXPORTS = {
    "SwarmEnv": "eospp.env.swarm", "run_episode": "eospp.env.swarm",
    "BoxActions": "eospp.env.box", "Control": "eospp.env.box", "Expert": "eospp.env.expert",
    "SwarmParallelEnv": "eospp.env.parallel",
    "PlannerPolicy": "eospp.env.policy", "planner_policy": "eospp.env.policy",
    "ObservationLayout": "eospp.env.observe", "RewardWeights": "eospp.env.reward",
    "GeodesicGuidance": "eospp.env.reward", "GuidanceDistance": "eospp.env.reward",
    "euclidean_guidance": "eospp.env.reward",
}
__all__ = ["BoxActions", "Control", "Expert", "GeodesicGuidance", "GuidanceDistance",
           "ObservationLayout", "PlannerPolicy", "RewardWeights", "SwarmEnv",
           "SwarmParallelEnv", "euclidean_guidance",
           "parallel_env", "planner_policy", "run_episode"]


def _require(module: str) -> None:
    try:
        importlib.import_module(module)
    except ImportError:
        raise ImportError(f"eospp.env needs the {module!r} package: {ENV_EXTRA}") from None


def parallel_env(scenario: Any, **options: Any) -> Any:
    """A `SwarmParallelEnv` of `scenario`; options as for `SwarmParallelEnv` (render_mode,
    neighbors, obstacles, reward, guidance, max_steps)."""
    return __getattr__("SwarmParallelEnv")(scenario, **options)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = _EXPORTS[name]
        if module in ("eospp.env.swarm", "eospp.env.parallel", "eospp.env.box"):
            _require("gymnasium")
        if module == "eospp.env.parallel":
            _require("pettingzoo")
        value = getattr(importlib.import_module(module), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'eospp.env' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from eospp.env.box import BoxActions, Control
    from eospp.env.expert import Expert
    from eospp.env.observe import ObservationLayout
    from eospp.env.parallel import SwarmParallelEnv
    from eospp.env.policy import PlannerPolicy, planner_policy
    from eospp.env.reward import (
        GeodesicGuidance,
        GuidanceDistance,
        RewardWeights,
        euclidean_guidance,
    )
    from eospp.env.swarm import SwarmEnv
