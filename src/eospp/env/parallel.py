"""`SwarmParallelEnv`: a PettingZoo `ParallelEnv` with one agent per UAV ("uav_0", ...).

The same world and step as `SwarmEnv` (`eospp.env.core`); each agent gets its own row of
the observation and its own reward. When the run ends (arrival of the swarm, a collision,
or `max_steps`), every live agent is terminated (truncated at `max_steps`); a UAV that drops
out (`[[faults.dropouts]]`) is terminated as its dropout takes effect and hovers for good.
`state()` is the whole swarm's observation, flattened, for centralised critics.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from eospp.env.core import (
    RENDER_MODES,
    action_arrays,
    action_of_plan,
    elevation_array,
    open_core,
)
from eospp.env.reward import GuidanceDistance, RewardWeights
from eospp.env.spaces import action_keys, quoted_keys, uav_action_space, uav_observation_space
from eospp.env.swarm import SEED_LIMIT
from eospp.observation import MAX_MAGNITUDE, Plan
from eospp.scenario import Scenario
from eospp.world.record import Outcome


class SwarmParallelEnv(ParallelEnv):
    """One agent per UAV of `scenario` (a built-in name, a TOML path or a Scenario).

    observation of an agent: (F,) float32 (`eospp.env.observe`); action:
    {"level": int, "heading": (1,) float64 rad} and, in 3D, "elevation": (1,) float64 rad.
    Each agent's `info` is empty; the episode `seed` (the `eospp run --seed` of the same
    world) is `self.seed`, the run's outcome `self.outcome`. render_mode as for `SwarmEnv`.
    """

    # an instance attribute, as in gymnasium.Env (__init__ sets render_fps), so not a ClassVar
    metadata: dict[str, Any] = {  # noqa: RUF012
        "name": "eospp_swarm_v0", "render_modes": list(RENDER_MODES), "render_fps": 5,
        "is_parallelizable": True}  # render_fps: 1 / τ of the scenario, set per instance

    def __init__(self, scenario: str | os.PathLike | Scenario, *,
                 render_mode: str | None = None, neighbors: int = 6,
                 obstacles: int = 4, cylinders: int = 4, reward: RewardWeights | None = None,
                 guidance: GuidanceDistance | None = None,
                 max_steps: int | None = None) -> None:
        self.core = open_core(scenario, render_mode, neighbors=neighbors,
                              obstacles=obstacles, cylinders=cylinders, reward=reward,
                              guidance=guidance, max_steps=max_steps)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.scenario.limits.tau}
        n, levels, dimension = self.core.size, self.core.n_levels, self.core.dimension
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        # One space object per agent, so each can be seeded on its own.
        self._action_spaces = {a: uav_action_space(levels, dimension) for a in self.possible_agents}
        self._observation_spaces = {a: uav_observation_space(self.core.layout)
                                    for a in self.possible_agents}
        self.state_space = spaces.Box(-MAX_MAGNITUDE, MAX_MAGNITUDE,
                                      shape=(n * self.core.layout.size,), dtype=np.float32)
        self._np_random: np.random.Generator | None = None

    @property
    def scenario(self) -> Scenario:
        return self.core.scenario

    @property
    def seed(self) -> int | None:
        return self.core.seed

    @property
    def outcome(self) -> str | None:
        world = self.core.world
        return None if world is None or world.outcome is None else str(world.outcome)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Dict:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
            episode_seed = seed
        else:
            if self._np_random is None:
                self._np_random = np.random.default_rng()
            episode_seed = int(self._np_random.integers(SEED_LIMIT))
        self.core.reset(episode_seed)
        assert self.core.world is not None  # reset makes it
        active = self.core.world.active
        self.agents = [a for a in self.possible_agents if active[self._index[a]]]
        rows = self.core.features()
        self.core.show()
        return ({a: rows[self._index[a]] for a in self.agents},
                {a: {} for a in self.agents})

    def step(self, actions: dict[str, dict[str, Any]]
             ) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool],
                        dict[str, bool], dict[str, dict]]:
        n, live = self.core.size, self.agents
        try:
            chosen = [actions[a] for a in live]
        except KeyError as missing:
            raise ValueError(f"actions: no action for live agent {missing}") from None
        except TypeError:
            raise ValueError(f"actions: must be a dict of agent actions, got "
                             f"{type(actions).__name__}") from None
        index = np.array([self._index[a] for a in live], dtype=np.intp)
        keys = action_keys(self.core.dimension)
        given = [[_one(a, c, k, keys) for k in keys] for a, c in zip(live, chosen, strict=True)]
        columns = [[g[j] for g in given] for j in range(len(keys))]
        # the environments' one check of an action (no level truncated, no heading cut)
        lv, hd = action_arrays(columns[0], columns[1], len(live))
        levels = np.zeros(n, dtype=np.int64)
        headings = np.zeros(n)
        levels[index], headings[index] = lv, hd
        elevations = None
        for column in columns[2:]:  # the elevations, when the world's controls have them
            elevations = np.zeros(n)
            elevations[index] = elevation_array(column, len(live))
        outcome, rewards = self.core.step(levels, headings, elevations)
        self.core.show()
        world = self.core.world
        assert world is not None  # reset before step
        rows = self.core.features()
        truncate = outcome.outcome == Outcome.TIMEOUT and bool(world.active.any())
        ended = outcome.done and not truncate
        gone = ~world.active[index]  # dropped out as the next step begins
        observations = dict(zip(live, rows[index], strict=True))
        reward = dict(zip(live, rewards[index].tolist(), strict=True))
        terminations = dict(zip(live, (ended | gone).tolist(), strict=True))
        truncations = dict.fromkeys(live, truncate)
        infos: dict[str, dict] = {a: {} for a in live}
        self.agents = [] if outcome.done else [a for a, g in zip(live, gone, strict=True)
                                               if not g]
        return observations, reward, terminations, truncations, infos

    def action_from_plan(self, plan: Plan) -> dict[str, dict[str, Any]]:
        """A planner's plan of this step as this environment's actions, exactly."""
        swarm = action_of_plan(plan, self.core.live_world().observe().ids(), self.core.size,
                               self.core.dimension)
        return {a: {key: (int(values[i]) if key == "level" else values[i:i + 1])
                    for key, values in swarm.items()}
                for a in self.agents for i in (self._index[a],)}

    def state(self) -> np.ndarray:
        """(N · F,) float32: every UAV's observation row, flattened."""
        return self.core.features().reshape(-1)

    def render(self) -> np.ndarray | None:
        """(H, W, 3) uint8, the current step (UAVs, obstacles, targets), in "rgb_array"
        mode; None in the others ("human" draws as it steps)."""
        return self.core.render()

    def close(self) -> None:
        """Close the human window, if one is open."""
        self.core.close()


def _one(agent: str, action: Any, key: str, keys: tuple[str, ...]) -> Any:
    """An agent's `level`, `heading` or `elevation` (one of the world's action `keys`):
    one value, a number or a (1,) array (the space's angles), returned as it is for
    `action_arrays` to check; ValueError otherwise."""
    try:
        value = np.asarray(action[key])
    except (KeyError, TypeError, IndexError):
        raise ValueError(f"actions[{agent!r}]: must be a dict with {quoted_keys(keys)}, "
                         f"got {action!r:.80}") from None
    if value.shape not in ((), (1,)):
        raise ValueError(f"actions[{agent!r}]['{key}']: must be one number or a (1,) array, "
                         f"got shape {value.shape}")
    return value.reshape(())
