"""An expert that labels observations: `Expert(scenario)(rows) -> action`, a planner run on
the Observation rebuilt from an environment's observation rows alone (no world, no
environment), for imitation learning (behaviour cloning, DAgger).

What the rows give (`eospp.env.observe`) and the planner's Observation takes:

- the UAVs still flying (active flag), their positions, velocities (as flown, without the
  wind) and assigned targets (position + offset): exactly, but for float32 rounding;
- the obstacles (discs, spheres, a dropped-out UAV hovering as one of radius 0, with each
  one's clearance to keep) and, in 3D, the cylinders: the union over the UAVs of each UAV's
  k nearest (centre = position + offset; the same obstacle seen by several UAVs is one, to
  1 cm). An obstacle that is no UAV's k nearest is not in the rebuilt Observation; with k at
  least the obstacles in the world (`obstacles=` of the environment) none is missing;
- from the scenario, built once: the bounds, the limits the plant plans with, and a mixed
  swarm's per-UAV radii, speed levels and vertical limits (a row's index is its UAV's).

By default (`memory=False`) each call plans with a fresh planner and the same generator
(`seed`), so a label depends on the rows only: the same rows give the same action in any
order, in or out of an episode. The planner's memory of earlier steps (its last best plan as
a seed of the search, its stall escapes and swap hysteresis) is then not used. With
`memory=True` one planner answers every call until `reset()` (call it as each episode
begins), as `planner_policy` does: a label then depends on the rows seen since the reset,
in order, and the same sequence gives the same labels. The budget must be counted
(generations) for labels to repeat. Positions arrive rounded to float32 (a few µm at
100 m), to which the planner is not always indifferent (docs/environments.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eospp.env.core import action_of_plan, resolve_scenario
from eospp.env.observe import CYLINDER_FEATURES, ObservationLayout
from eospp.observation import Observation
from eospp.optimizers.budget import Budget
from eospp.planners.base import Planner
from eospp.scenario import Scenario
from eospp.world.loop import class_fields
from eospp.world.plants.base import planning_limits
from eospp.world.registry import lookup, make_planner

SAME_TO = 1e-2  # m: two obstacle blocks whose centres (and radii) agree this closely are
# one obstacle seen by two UAVs


class Expert:
    """The planner `planner` as a function of observation rows (module docstring).

    scenario: a built-in name, a TOML path or a Scenario (the environment's); layout: the
    environment's `ObservationLayout` (`env.core.layout`; default: 6 UAVs, 4 obstacles, in
    3D 4 cylinders); budget: per call, counted (default 20 generations); seed: of the
    planner's generator, the same for every call (with memory: for every episode); memory:
    keep one planner across calls until `reset()`.
    """

    def __init__(self, scenario: Any, layout: ObservationLayout | None = None, *,
                 planner: str = "eospp", budget: Budget | None = None, seed: int = 0,
                 memory: bool = False) -> None:
        self.scenario: Scenario = resolve_scenario(scenario)
        sc = self.scenario
        self.layout = layout if layout is not None else ObservationLayout.of(sc.dimensions)
        if self.layout.dimension != sc.dimensions:
            raise ValueError(f"layout: {self.layout.dimension}D rows for a "
                             f"{sc.dimensions}D scenario")
        try:
            lookup(planner)
        except ValueError as exc:
            raise ValueError(f"planner: {exc}") from None
        self.budget = budget if budget is not None else Budget(generations=20)
        if self.budget.seconds is not None:
            raise ValueError("budget: must be counted (generations or evaluations, no "
                             "seconds), so that a label depends on the observation alone")
        self.planner, self.seed, self.memory = planner, seed, bool(memory)
        self._planner: Planner | None = None  # with memory: the episode's planner
        self.limits = planning_limits(sc.limits, sc.plant)
        self.bounds = np.asarray(sc.bounds, dtype=float)

    def reset(self) -> None:
        """Begin a new episode: with memory, the next call plans with a fresh planner."""
        self._planner = None

    @classmethod
    def of(cls, env: Any, **options: Any) -> Expert:
        """The expert of an eospp environment's scenario and observation layout (wrapped or
        not); options as for `Expert`."""
        core = getattr(env, "unwrapped", env).core
        return cls(core.scenario, core.layout, **options)

    def __call__(self, observation: Any) -> Any:
        """The action for `observation`: a `SwarmEnv` observation (N, F) (or flattened,
        (N · F,), unnormalised) gives a `SwarmEnv` action; a parallel environment's dict
        of agent rows ("uav_i": (F,)) gives a dict of agent actions, one for each agent
        whose row is active (a UAV that has just dropped out gets none)."""
        if isinstance(observation, dict):
            rows = np.zeros((self.scenario.size, self.layout.size), dtype=np.float32)
            for agent, row in observation.items():
                rows[_agent_index(agent, self.scenario.size)] = row
            swarm = self(rows)
            return {agent: {key: (int(values[i]) if key == "level" else values[i:i + 1])
                            for key, values in swarm.items()}
                    for agent in observation
                    for i in (_agent_index(agent, self.scenario.size),) if rows[i, 0] > 0.5}
        obs = self.observation(observation)
        planner = self._planner
        if planner is None:
            planner = make_planner(self.planner, self.scenario,
                                   np.random.default_rng(self.seed), self.budget)
            if self.memory:
                self._planner = planner
        return action_of_plan(planner.plan(obs), obs.ids(), self.scenario.size,
                              self.scenario.dimensions)

    def observation(self, rows: Any) -> Observation:
        """The Observation the rows (N, F) or (N · F,) describe (module docstring)."""
        sc, layout = self.scenario, self.layout
        rows = np.asarray(rows, dtype=np.float64)
        if rows.shape not in ((sc.size, layout.size), (sc.size * layout.size,)):
            raise ValueError(f"observation: must have shape ({sc.size}, {layout.size}) or "
                             f"({sc.size * layout.size},), got {rows.shape}")
        rows = rows.reshape(sc.size, layout.size)
        d = sc.dimensions
        active = rows[:, 0] > 0.5
        if not active.any():
            raise ValueError("observation: no UAV is flying (every active flag is 0)")
        live = rows[active]
        own = layout.self_block(live)
        pos, vel = own[:, 1:1 + d], own[:, 1 + d:1 + 2 * d]
        targets = pos + own[:, 1 + 2 * d:1 + 3 * d]
        obstacles = layout.obstacle_block(live)  # (A, k, 2D + 3)
        seen = obstacles[..., -1] > 0.5
        owner = np.nonzero(seen)[0]
        blocks = obstacles[seen]
        centers = pos[owner] + blocks[:, :d]
        keep = _distinct(np.column_stack([centers, blocks[:, 2 * d]]))
        centers = centers[keep]
        velocities = (vel[owner] + blocks[:, d:2 * d])[keep]
        radii, clearance = blocks[keep, 2 * d], blocks[keep, 2 * d + 1]
        cylinders: dict[str, Any] = {}
        if layout.cylinders:  # the rows' buildings (a 2D layout has no cylinder blocks)
            cyl = layout.cylinder_block(live)
            seen = cyl[..., len(CYLINDER_FEATURES) - 1] > 0.5
            owner = np.nonzero(seen)[0]
            blocks = cyl[seen]
            axes = pos[owner, :2] + blocks[:, 0:2]
            z = pos[owner, 2:3] + blocks[:, 2:4]
            keep = _distinct(np.column_stack([axes, z, blocks[:, 4]]))
            cylinders = {"cylinder_centers": axes[keep], "cylinder_z": z[keep],
                         "cylinder_radii": blocks[keep, 4]}
        return Observation(
            step=0, positions=pos, targets=targets, obstacle_centers=centers.reshape(-1, d),
            obstacle_radii=radii, obstacle_velocities=velocities.reshape(-1, d),
            obstacle_clearance=clearance, limits=self.limits, bounds=self.bounds,
            uav_ids=np.flatnonzero(active), velocities=vel, **cylinders,
            **class_fields(sc, active, self.limits))


def _distinct(keys: np.ndarray) -> np.ndarray:
    """Indices of the first row of each group of rows of `keys` (K, C) that agree to
    SAME_TO, in the order of their first appearance."""
    if len(keys) == 0:
        return np.zeros(0, dtype=np.intp)
    _, first = np.unique(np.round(keys / SAME_TO).astype(np.int64), axis=0,
                         return_index=True)
    return np.sort(first)


def _agent_index(agent: str, size: int) -> int:
    """The UAV index of a parallel environment's agent name ("uav_3": 3)."""
    prefix, _, number = str(agent).partition("_")
    if prefix != "uav" or not number.isdigit() or int(number) >= size:
        raise ValueError(f"observation: {agent!r} is no agent of this swarm (uav_0 .. "
                         f"uav_{size - 1})")
    return int(number)
