"""A `Scenario` as the TOML tables `scenario_from_dict` reads back: what `eospp scenarios
show` prints, and how a scenario built or changed in code is held to a file's rules
(`check_scenario`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from eospp.comms.model import Comms
from eospp.observation import Limits
from eospp.planners.keys import table_of
from eospp.planners.settings import PlannerSettings
from eospp.scenario.errors import ScenarioError
from eospp.scenario.formations import FORMATION_KEYS, FORMATION_KEYS_3D, Formation
from eospp.scenario.model import (
    Dropout,
    Faults,
    Gust,
    Landing,
    Obstacle,
    ObstacleKind,
    PlantSettings,
    RandomObstacles,
    RunSettings,
    Scenario,
    ShowSettings,
    Takeoff,
    UAVClass,
    Waypoint,
    Wind,
)

# The Scenario fields that hold a part, the part's type and its table in a file
_PARTS = {"start": (Formation, "swarm.start"), "target": (Formation, "swarm.target"),
          "limits": (Limits, "limits"), "run": (RunSettings, "run"),
          "planner": (PlannerSettings, "planner"), "faults": (Faults, "faults"),
          "plant": (PlantSettings, "plant")}
_OPTIONAL_PARTS = {"wind": (Wind, "wind"), "comms": (Comms, "comms"),
                   "random_obstacles": (RandomObstacles, "random_obstacles"),
                   "show": (ShowSettings, "show")}
_SEQUENCES = {"obstacles": (Obstacle, "obstacles"), "classes": (UAVClass, "swarm.classes"),
              "waypoints": (Waypoint, "swarm.waypoints")}


def scenario_tables(s: Scenario) -> dict[str, Any]:
    """The TOML tables of a scenario, as `scenario_from_dict` reads them. A part of the
    wrong type is refused here (ScenarioError naming its table); a value of the wrong kind
    is passed on as it is, for the reader to name."""
    for name, (kind, table) in (_PARTS | _OPTIONAL_PARTS).items():
        if getattr(s, name) is not None or name in _PARTS:
            _require(getattr(s, name), kind, table)
    for name, (kind, table) in _SEQUENCES.items():
        items = getattr(s, name)
        if not isinstance(items, tuple | list):
            raise ScenarioError(f"{table}: must be a tuple of {kind.__name__}, got "
                                f"{type(items).__name__}")
        for k, item in enumerate(items):
            _require(item, kind, f"{table}[{k}]")
    for k, d in enumerate(s.faults.dropouts):
        _require(d, Dropout, f"faults.dropouts[{k}]")
    for k, g in enumerate(() if s.wind is None else s.wind.gusts):
        _require(g, Gust, f"wind.gusts[{k}]")
    dims = len(s.bounds) if isinstance(s.bounds, tuple | list) else 2
    lim = s.limits
    limits: dict[str, Any] = {"tau": lim.tau, "speed_levels": lim.speed_levels,
                              "d_uav": lim.d_uav, "d_obs": lim.d_obs}
    if lim.max_vertical_speed is not None:
        limits["max_vertical_speed"] = lim.max_vertical_speed
    swarm: dict[str, Any] = {"assignment": str(s.assignment)}
    if s.show is None or s.show.takeoff is None:
        swarm["start"] = _formation_table(s.start, dims)
    if s.waypoints:
        swarm["waypoints"] = [{**_formation_table(w.formation, dims), "hold": w.hold,
                               **_light_table(w.colors)} for w in s.waypoints]
    else:
        swarm["target"] = _formation_table(s.target, dims)
    if s.classes:
        swarm["classes"] = [_class_table(c) for c in s.classes]
    tables: dict[str, Any] = {
        "name": s.name, "description": s.description, "workspace": {"bounds": s.bounds},
        "swarm": swarm, "limits": limits, "plant": _plant_table(s.plant),
        "run": {"max_steps": s.run.max_steps, "arrival_tolerance": s.run.arrival_tolerance,
                "collision_distance": s.run.collision_distance, "offline": s.run.offline},
        "planner": _planner_table(s.planner), "faults": _faults_table(s.faults),
        "obstacles": [_obstacle_table(o) for o in s.obstacles],
    }
    if lim.dynamics is not None:
        dyn = lim.dynamics
        tables["dynamics"] = {"max_acceleration": getattr(dyn, "max_acceleration", dyn)}
        if getattr(dyn, "max_turn_rate", None) is not None:
            tables["dynamics"]["max_turn_rate"] = dyn.max_turn_rate
        if getattr(dyn, "max_vertical_acceleration", None) is not None:
            tables["dynamics"]["max_vertical_acceleration"] = dyn.max_vertical_acceleration
    if s.random_obstacles is not None:
        r = s.random_obstacles
        tables["random_obstacles"] = {"count": r.count, "radius": r.radius,
                                      "placement": r.placement}
    if s.wind is not None:
        tables["wind"] = _wind_table(s.wind)
    if s.show is not None:
        tables["show"] = _show_table(s.show)
    if s.comms is not None:
        tables["comms"] = s.comms.table()
    return _plain(tables)


def _show_table(show: ShowSettings) -> dict[str, Any]:
    table: dict[str, Any] = {key: getattr(show, key) for key in (
        "min_distance", "max_horizontal_speed", "max_vertical_speed", "max_acceleration",
        "start_time")}
    if show.altitude is not None:
        table["altitude"] = show.altitude
    grid = ("rows", "cols", "spacing", "center", "rotation")
    if show.takeoff is not None:
        _require(show.takeoff, Takeoff, "show.takeoff")
        table["takeoff"] = {k: getattr(show.takeoff, k) for k in (*grid, "altitude")}
    if show.landing is not None:
        _require(show.landing, Landing, "show.landing")
        table["landing"] = "homes" if show.landing.homes else {
            k: getattr(show.landing, k) for k in grid}
    return table


def _require(value: Any, kind: type, name: str) -> None:
    if not isinstance(value, kind):
        raise ScenarioError(f"{name}: must be an eospp {kind.__name__}, got "
                            f"{type(value).__name__}")


def _plain(value: Any) -> Any:
    """TOML's values: tuples and arrays as lists, numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _formation_table(f: Formation, dims: int) -> dict[str, Any]:
    if not isinstance(f, Formation):
        raise ScenarioError(f"formation: must be an eospp Formation, got {type(f).__name__}")
    if f.kind == "points":
        return {"kind": f.kind, "points": f.points}
    keys = FORMATION_KEYS.get(f.kind, ())
    if dims == 3:
        keys = (*keys, *FORMATION_KEYS_3D.get(f.kind, ()))
    table = {"kind": f.kind}
    table.update({k: getattr(f, k) for k in keys if getattr(f, k) is not None})
    return table


def _class_table(c: UAVClass) -> dict[str, Any]:
    table = {"count": c.count, "radius": c.radius, "speed_levels": c.speed_levels}
    if c.max_vertical_speed is not None:
        table["max_vertical_speed"] = c.max_vertical_speed
    return table


def _plant_table(p: PlantSettings) -> dict[str, Any]:
    table = {"kind": str(p.kind), "altitude": p.altitude}
    for key in ("separation_margin", "clearance_margin", "max_acceleration"):
        if getattr(p, key) is not None:
            table[key] = getattr(p, key)
    return table


def _planner_table(p: PlannerSettings) -> dict[str, Any]:
    return table_of(p)


def _faults_table(f: Faults) -> dict[str, Any]:
    table: dict[str, Any] = {"position_noise": f.position_noise,
                             "dropouts": [{"uav": d.uav, "step": d.step} for d in f.dropouts]}
    if f.sensing_range is not None:
        table["sensing_range"] = f.sensing_range
    return table


def _obstacle_table(o: Obstacle) -> dict[str, Any]:
    if o.kind == ObstacleKind.CYLINDER:
        table = {"kind": str(o.kind), "center": o.center, "radius": o.radius, "z": o.z}
        if any(o.velocity):
            table["velocity"] = o.velocity  # for the reader to refuse: a cylinder is static
        return table
    table = {"kind": str(o.kind), "center": o.center, "radius": o.radius,
             "velocity": o.velocity}
    if o.z is not None:
        table["z"] = o.z
    return table


def _wind_table(w: Wind) -> dict[str, Any]:
    table: dict[str, Any] = {"velocity": w.velocity,
                             "gusts": [{"step": g.step, "velocity": g.velocity}
                                       for g in w.gusts]}
    if w.onset_range is not None:
        table["onset_range"] = w.onset_range
    elif w.onset_step is not None:
        table["onset_step"] = w.onset_step
    return table


def _light_table(colors: tuple[str, ...]) -> dict[str, Any]:
    """A waypoint's light keys in a file: none, `color`, or `colors`."""
    return {} if not colors else {"color": colors[0]} if len(colors) == 1 \
        else {"colors": list(colors)}
