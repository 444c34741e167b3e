"""`SwarmEnv`: the whole swarm as one Gymnasium agent (spaces: `eospp.env.spaces`).

One step is one planning interval τ of the world of `eospp run`: every UAV's level and
heading are executed with eq. (2) (wind unobserved), the motion is checked swept. The
reward is the sum of the UAVs' rewards (`eospp.env.reward`). The episode terminates on
arrival (every UAV still flying within the arrival tolerance: the run's success), on a
collision, or when every UAV has dropped out; it is truncated at `max_steps`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from eospp.env.core import RENDER_MODES, action_of_plan, open_core
from eospp.env.reward import GuidanceDistance, RewardWeights
from eospp.env.spaces import action_keys, quoted_keys, swarm_action_space, swarm_observation_space
from eospp.observation import Plan
from eospp.scenario import Scenario
from eospp.world.record import Outcome

SEED_LIMIT = 2**31  # episode seeds drawn when reset() is given none: [0, SEED_LIMIT)
ENV_ID = "eospp/Swarm-v0"  # gymnasium.make("eospp.env.swarm:eospp/Swarm-v0", scenario=...)


class SwarmEnv(gymnasium.Env):
    """The swarm of `scenario` (a built-in name, a TOML path or a Scenario) as one agent.

    observation: (N, F) float32, one row per UAV (`eospp.env.observe`); action:
    {"level": (N,) int, "heading": (N,) float64 rad} and, in 3D, "elevation": (N,) float64
    rad. `info` holds the episode `seed` (the `eospp run --seed` of the same world), the
    `step` and, at the end, the `outcome`. render_mode: None (the default), "rgb_array"
    (`render()` returns the current frame) or "human" (a matplotlib window drawn at every
    reset and step; `eospp.env.render`).
    """

    # an instance attribute, as gymnasium.Env declares it (__init__ sets render_fps), so not
    # a ClassVar
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": list(RENDER_MODES), "render_fps": 5}
    # render_fps: 1 / τ of the scenario, set per instance

    def __init__(self, scenario: str | os.PathLike | Scenario, *,
                 render_mode: str | None = None, neighbors: int = 6,
                 obstacles: int = 4, cylinders: int = 4, reward: RewardWeights | None = None,
                 guidance: GuidanceDistance | None = None,
                 max_steps: int | None = None) -> None:
        self.core = open_core(scenario, render_mode, neighbors=neighbors,
                              obstacles=obstacles, cylinders=cylinders, reward=reward,
                              guidance=guidance, max_steps=max_steps)
        self.render_mode = render_mode
        n = self.core.size
        self.action_space = swarm_action_space(n, self.core.n_levels, self.core.dimension)
        self.observation_space = swarm_observation_space(n, self.core.layout)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.scenario.limits.tau}

    @property
    def scenario(self) -> Scenario:
        return self.core.scenario

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(SEED_LIMIT))
        self.core.reset(episode_seed)
        self.core.show()
        return self.core.features(), {"seed": episode_seed, "step": 0}

    def step(self, action: dict[str, np.ndarray]
             ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        keys = action_keys(self.core.dimension)
        try:
            levels, headings, *elevations = [action[k] for k in keys]
        except (KeyError, TypeError, IndexError):
            raise ValueError(f"action: must be a dict with {quoted_keys(keys)}, got "
                             f"{action!r:.80}") from None
        outcome, rewards = self.core.step(levels, headings, *elevations)
        self.core.show()
        world = self.core.world
        assert world is not None  # reset before step
        info: dict[str, Any] = {"seed": self.core.seed, "step": world.step_index}
        terminated = truncated = False
        if outcome.done:
            info["outcome"] = str(outcome.outcome)
            truncated = outcome.outcome == Outcome.TIMEOUT and bool(world.active.any())
            terminated = not truncated
        return self.core.features(), float(rewards.sum()), terminated, truncated, info

    def action_from_plan(self, plan: Plan) -> dict[str, np.ndarray]:
        """A planner's plan of this step as this environment's action, exactly."""
        return action_of_plan(plan, self.core.live_world().observe().ids(), self.core.size,
                              self.core.dimension)

    def render(self) -> np.ndarray | None:
        """(H, W, 3) uint8, the current step (UAVs, obstacles, targets), in "rgb_array"
        mode; None in the others ("human" draws as it steps)."""
        return self.core.render()

    def close(self) -> None:
        """Close the human window, if one is open."""
        self.core.close()


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="eospp.env.swarm:SwarmEnv")


def run_episode(env: SwarmEnv, policy: Callable[[SwarmEnv], dict[str, np.ndarray]],
                seed: int) -> tuple[float, dict[str, Any]]:
    """Fly one episode of `env` from `reset(seed=seed)` with `policy(env) -> action` until
    it terminates or is truncated: its return and the last `info` (outcome, step, seed)."""
    env.reset(seed=seed)
    total, done = 0.0, False
    info: dict[str, Any] = {}
    while not done:
        _, reward, terminated, truncated, info = env.step(policy(env))
        total += float(reward)
        done = terminated or truncated
    return total, info
