"""The episode both environments share: the scenario, the seeding, the `World` (the same
world model as `eospp run`), the features, the rewards, the record and the frame.

2D and 3D workspaces, one airframe or a mixed swarm: an action gives each UAV a speed level
(an index into its own class's speed levels, `Scenario.speed_table`), a heading and, in 3D,
an elevation, as a planner's `Plan` does.

Seeding is `eospp.run`'s: an episode seed spawns the world, planner and fault streams
(`SeedSequence(seed).spawn(3)`), so `reset(seed=S)` flies the world of `eospp run --seed S`
and a planner policy draws the planner stream of that run.
"""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Any

import numpy as np

from eospp import portable
from eospp.env.observe import ObservationLayout, features
from eospp.env.render import FrameRenderer, RenderMode, render_mode_of
from eospp.env.reward import GeodesicGuidance, GuidanceDistance, RewardWeights, step_rewards
from eospp.geometry.heading import level_elevations, wrap_heading
from eospp.observation import Plan
from eospp.scenario import Scenario, builtin_scenario, load_scenario
from eospp.world.loop import SPEED_TOLERANCE, StepOutcome, World, run_result
from eospp.world.record import RunResult, StepRecord

ENV_EXTRA = 'pip install "eospp[env]"'
POLICY_NAME = "policy"  # the planner named in an episode's RunResult
ACTION_MESSAGE = "an environment action (constraints not checked)"


def resolve_scenario(scenario: str | os.PathLike | Scenario,
                     max_steps: int | None = None) -> Scenario:
    """A Scenario from a built-in name, a TOML path or a Scenario; `max_steps` overrides
    the scenario's `[run] max_steps` (the truncation step)."""
    if isinstance(scenario, Scenario):
        scenario.validate()  # one built or changed in code: the rules of a file
        sc = scenario
    elif isinstance(scenario, os.PathLike) or (
            isinstance(scenario, str) and (scenario.endswith(".toml") or os.sep in scenario)):
        sc = load_scenario(scenario)
    elif isinstance(scenario, str):
        sc = builtin_scenario(scenario)
    else:
        raise ValueError(f"scenario: must be a built-in name, a TOML path or a Scenario, "
                         f"got {type(scenario).__name__}")
    if max_steps is not None:
        if not isinstance(max_steps, int) or isinstance(max_steps, bool) or max_steps < 1:
            raise ValueError(f"max_steps: must be an integer >= 1, got {max_steps!r}")
        sc = replace(sc, run=replace(sc.run, max_steps=max_steps))
    return sc


RENDER_MODES = tuple(str(m) for m in RenderMode)


def open_core(scenario: str | os.PathLike | Scenario, render_mode: str | None, *,
              neighbors: int, obstacles: int, cylinders: int, reward: RewardWeights | None,
              guidance: GuidanceDistance | None, max_steps: int | None) -> SwarmCore:
    """The core both environments (Gymnasium and PettingZoo) build from their arguments;
    ValueError for a render mode other than None, 'rgb_array' or 'human'. `cylinders` is
    the number of cylinder blocks of a 3D row (ignored in 2D, which has none)."""
    mode = render_mode_of(render_mode)
    sc = resolve_scenario(scenario, max_steps)
    layout = ObservationLayout.of(sc.dimensions, neighbors, obstacles, cylinders)
    return SwarmCore(sc, layout=layout, reward=reward, guidance=guidance, render_mode=mode)


class SwarmCore:
    """One environment's state: the scenario, the current episode's World and its record.

    N UAVs; actions arrive as levels (N,) int, headings (N,) rad and, in 3D, elevations
    (N,) rad for every UAV (those of dropped-out UAVs are ignored).
    """

    def __init__(self, scenario: Scenario, *, layout: ObservationLayout,
                 reward: RewardWeights | None, guidance: GuidanceDistance | None,
                 render_mode: RenderMode | None = None) -> None:
        self.scenario = scenario
        self.layout = layout
        self.reward = reward if reward is not None else RewardWeights()
        self.guidance = guidance if guidance is not None else GeodesicGuidance()
        self.size = self.scenario.size
        self.dimension = self.scenario.dimensions  # 2 or 3
        self.speed_table = self.scenario.speed_table()  # (N, L) m/s, each UAV's levels
        self.n_levels = self.speed_table.shape[1]
        self.world: World | None = None
        self.seed: int | None = None
        self.episode = 0  # counts resets, so a policy sees a new episode begin
        self.records: list[StepRecord] = []
        self._planner_seed: np.random.SeedSequence | None = None
        self.renderer = (None if render_mode is None
                         else FrameRenderer(render_mode, 1.0 / scenario.limits.tau))

    def reset(self, seed: int) -> None:
        """Begin the episode of `seed`: the world of `eospp run --seed seed`."""
        world_ss, planner_ss, fault_ss = np.random.SeedSequence(seed).spawn(3)
        instance = self.scenario.instantiate(np.random.default_rng(world_ss))
        self.world = World(instance, np.random.default_rng(fault_ss))
        self._planner_seed = planner_ss
        self.seed = seed
        self.episode += 1
        self.records = []

    def planner_rng(self) -> np.random.Generator:
        """The planner stream of this episode's seed (as `eospp.run` gives its planner)."""
        if self._planner_seed is None:
            raise RuntimeError("reset the environment before asking for its planner stream")
        return np.random.default_rng(self._planner_seed)

    def live_world(self) -> World:
        if self.world is None:
            raise RuntimeError("reset the environment before stepping it")
        if self.world.done:
            raise RuntimeError("the episode has ended: reset the environment")
        return self.world

    def step(self, levels: np.ndarray, headings: np.ndarray,
             elevations: np.ndarray | None = None) -> tuple[StepOutcome, np.ndarray]:
        """Fly one step; returns the world's outcome and each UAV's reward, (N,) float
        (0 for UAVs not flying during the step). elevations: (N,) rad, 3D only (required
        there)."""
        world = self.live_world()
        flying = world.active.copy()
        if (elevations is None) != (self.dimension == 2):
            raise ValueError("action elevation: a 3D world needs one per UAV, a 2D world "
                             "takes none")
        levels, headings = action_arrays(levels, headings, self.size)
        if elevations is not None:
            elevations = elevation_array(elevations, self.size)
        plan = self._plan(world, levels, headings, elevations)
        targets = world.assignment[flying]
        before = self.guidance(world.instance, world.positions[flying], targets)
        outcome = world.step(plan)
        after = self.guidance(world.instance, world.positions[flying], targets)
        lim, run = self.scenario.limits, self.scenario.run
        rewards = np.zeros(self.size)
        rewards[flying] = step_rewards(
            self.reward, before, after, outcome.separation[flying], outcome.clearance[flying],
            d_uav=lim.d_uav, d_obs=lim.d_obs, collision_distance=run.collision_distance)
        self.records.append(outcome.record)
        return outcome, rewards

    def _plan(self, world: World, levels: np.ndarray, headings: np.ndarray,
              elevations: np.ndarray | None) -> Plan:
        """The Plan of an action (`action_arrays`' levels and headings, (N,) each, and the
        elevations of a 3D action) for the UAVs still flying. An elevation steeper than the
        UAV's vertical speed limit allows at its speed (`limits.max_vertical_speed`, or its
        class's) is flattened to the limit, as the airframe would saturate."""
        active = world.active
        lv, hd = levels[active], headings[active]
        if lv.min() < 0 or lv.max() >= self.n_levels:
            raise ValueError(f"action level: must be integers in 0..{self.n_levels - 1}"
                             f", got {lv.tolist()}")
        if not np.isfinite(hd).all():
            raise ValueError("action heading: must be finite (rad)")
        speeds = self.speed_table[active, lv]
        el = None
        if elevations is not None:
            el = elevations[active]
            climb = world.observe().vertical_speeds()
            if climb is not None:
                vertical = speeds * np.abs(portable.sin(el))
                steep = vertical > np.asarray(climb) * (1.0 + SPEED_TOLERANCE)
                if steep.any():
                    limit = portable.arcsin(np.minimum(1.0, np.broadcast_to(climb, el.shape)
                                                 / np.maximum(speeds, 1e-300)))
                    el = np.where(steep, np.sign(el) * limit, el)
        return Plan(levels=lv, headings=wrap_heading(hd), speeds=speeds, feasible=False,
                    message=ACTION_MESSAGE, elevations=el)

    def features(self) -> np.ndarray:
        """(N, layout.size) float32, the observation rows (`eospp.env.observe`)."""
        if self.world is None:
            raise RuntimeError("reset the environment before observing it")
        return features(self.world, self.layout)

    def result(self) -> RunResult:
        """The episode so far as a run record (the schema of `eospp run`); an action's plan
        metadata is recorded as such: feasible False, 0 generations, 0 s planning."""
        if self.world is None:
            raise RuntimeError("reset the environment before asking for its record")
        return run_result(self.world, self.records, planner=POLICY_NAME, seed=self.seed)

    def render(self) -> np.ndarray | None:
        """The environments' `render()`: (H, W, 3) uint8, the current step, in rgb_array
        mode; None otherwise (no rendering, or human mode, which draws as it steps)."""
        if self.renderer is None or self.renderer.mode == RenderMode.HUMAN:
            return None
        if self.world is None:
            raise RuntimeError("reset the environment before rendering it")
        return self.renderer.frame(self.world)

    def show(self) -> None:
        """Human mode: draw the current step in the window (called by reset and step)."""
        if (self.renderer is not None and self.renderer.mode == RenderMode.HUMAN
                and self.world is not None):
            self.renderer.show(self.world)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def action_arrays(levels: Any, headings: Any, count: int) -> tuple[np.ndarray, np.ndarray]:
    """An action's levels and headings, one each for `count` UAVs, as (count,) int64 and
    float64 arrays: the one check of both environments' actions. Levels must be integers
    (Python or numpy; a float, however whole, a string or a boolean is refused, not
    truncated) and headings real numbers (a complex heading is refused, not cut to its real
    part); ValueError naming which."""
    lv, hd = np.asarray(levels), np.asarray(headings)
    if lv.shape != (count,) or hd.shape != (count,):
        raise ValueError(f"action: need one level and one heading per UAV ({count}), got "
                         f"shapes {lv.shape} and {hd.shape}")
    if lv.dtype.kind not in "iu":
        raise ValueError(f"action level: must be integers, got {_shown(lv)}")
    if hd.dtype.kind not in "iuf":
        raise ValueError(f"action heading: must be real numbers (rad), got {_shown(hd)}")
    return lv.astype(np.int64), hd.astype(float)


def elevation_array(elevations: Any, count: int) -> np.ndarray:
    """A 3D action's elevations, one per UAV, as (count,) float64 rad in [−π/2, π/2]
    (real numbers only, as `action_arrays` checks headings); ValueError naming them."""
    el = np.asarray(elevations)
    if el.shape != (count,):
        raise ValueError(f"action elevation: need one per UAV ({count}), got shape {el.shape}")
    if el.dtype.kind not in "iuf":
        raise ValueError(f"action elevation: must be real numbers (rad), got {_shown(el)}")
    el = el.astype(float)
    if not (np.isfinite(el).all() and (np.abs(el) <= 0.5 * np.pi).all()):
        raise ValueError("action elevation: must be finite, within [-pi/2, pi/2] rad")
    return el


def _shown(values: np.ndarray) -> str:
    """A short description of refused action values: their kind and the first few."""
    kind = {"f": "floats", "U": "strings", "S": "bytes", "b": "booleans", "c": "complex "
            "numbers", "O": "objects"}.get(values.dtype.kind, str(values.dtype))
    first = ", ".join(repr(v) for v in values.reshape(-1)[:4].tolist())
    return f"{kind} ({first}{', ...' if values.size > 4 else ''})"


def action_of_plan(plan: Plan, ids: np.ndarray, size: int, dimension: int
                   ) -> dict[str, np.ndarray]:
    """A planner's Plan as a swarm action: levels (size,) int64, headings (size,) float64
    and, in 3D, elevations (size,) float64 for every UAV (0 for the UAVs not flying; a 2D
    plan in 3D flies level), exactly the plan's values."""
    levels = np.zeros(size, dtype=np.int64)
    headings = np.zeros(size)
    levels[ids] = plan.levels
    headings[ids] = plan.headings
    action = {"level": levels, "heading": headings}
    flown = level_elevations(plan.elevations, len(ids), dimension)
    if flown is not None:
        action["elevation"] = np.zeros(size)
        action["elevation"][ids] = flown
    return action
