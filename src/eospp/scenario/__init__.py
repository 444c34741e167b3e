"""Scenarios: the model (`model`, `formations`: no I/O), the TOML reader (`reader`) and
the built-in files (`builtins`). The public names are re-exported here, each imported on
first use (PEP 562): listing the built-ins (`builtin_names`, `builtin_description`) imports
neither the model nor numpy."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "builtin_description": "eospp.scenario.builtins",
    "builtin_names": "eospp.scenario.builtins", "builtin_scenario": "eospp.scenario.builtins",
    "builtin_text": "eospp.scenario.builtins", "ScenarioError": "eospp.scenario.errors",
    "Formation": "eospp.scenario.formations", "Dropout": "eospp.scenario.model",
    "Faults": "eospp.scenario.model", "Gust": "eospp.scenario.model",
    "Instance": "eospp.scenario.model", "Obstacle": "eospp.scenario.model",
    "ObstacleKind": "eospp.scenario.model", "PlantKind": "eospp.scenario.model",
    "PlantSettings": "eospp.scenario.model", "RandomObstacles": "eospp.scenario.model",
    "RunSettings": "eospp.scenario.model", "Scenario": "eospp.scenario.model",
    "UAVClass": "eospp.scenario.model", "Waypoint": "eospp.scenario.model",
    "ShowSettings": "eospp.scenario.model", "Takeoff": "eospp.scenario.model",
    "Landing": "eospp.scenario.model",
    "Wind": "eospp.scenario.model", "require_2d": "eospp.scenario.model",
    "require_single_class": "eospp.scenario.model", "load_scenario": "eospp.scenario.files",
    "parse_scenario": "eospp.scenario.reader", "scenario_from_dict": "eospp.scenario.reader",
}

__all__ = [
    "Dropout", "Faults", "Formation", "Gust", "Instance", "Landing", "Obstacle", "ObstacleKind",
    "PlantKind", "PlantSettings", "RandomObstacles", "RunSettings", "Scenario", "ScenarioError",
    "ShowSettings", "Takeoff", "UAVClass", "Waypoint", "Wind", "builtin_description",
    "builtin_names", "builtin_scenario",
    "builtin_text", "load_scenario", "parse_scenario", "require_2d", "require_single_class",
    "scenario_from_dict",
]
assert set(__all__) == set(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'eospp.scenario' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from eospp.scenario.builtins import (
        builtin_description,
        builtin_names,
        builtin_scenario,
        builtin_text,
    )
    from eospp.scenario.errors import ScenarioError
    from eospp.scenario.files import load_scenario
    from eospp.scenario.formations import Formation
    from eospp.scenario.model import (
        Dropout,
        Faults,
        Gust,
        Instance,
        Landing,
        Obstacle,
        ObstacleKind,
        PlantKind,
        PlantSettings,
        RandomObstacles,
        RunSettings,
        Scenario,
        ShowSettings,
        Takeoff,
        UAVClass,
        Waypoint,
        Wind,
        require_2d,
        require_single_class,
    )
    from eospp.scenario.reader import parse_scenario, scenario_from_dict
