"""eospp: evolutionary online swarm path planning for UAV formation transition.

The public names below are imported on first use (PEP 562), so `import eospp.cli` stays
light: the command line handles a Ctrl-C during its heavy imports (numpy, scipy, numba) as
it does any other (exit 130) instead of dying with a traceback.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "plan": "eospp.api",
    "Budget": "eospp.es", "ESConfig": "eospp.es", "ESResult": "eospp.es",
    "MixedIntegerES": "eospp.es",
    "Metrics": "eospp.metrics", "compute_metrics": "eospp.metrics",
    "Observation": "eospp.planners", "Plan": "eospp.planners", "Planner": "eospp.planners",
    "make_planner": "eospp.planners",
    "CollisionCheck": "eospp.problem", "StepProblem": "eospp.problem",
    "Scenario": "eospp.scenario", "ScenarioError": "eospp.scenario",
    "builtin_names": "eospp.scenario", "builtin_scenario": "eospp.scenario",
    "load_scenario": "eospp.scenario", "parse_scenario": "eospp.scenario",
    "RunResult": "eospp.simulation", "run": "eospp.simulation", "simulate": "eospp.simulation",
}

__all__ = [
    "Budget", "CollisionCheck", "ESConfig", "ESResult", "Metrics", "MixedIntegerES",
    "Observation", "Plan", "Planner", "RunResult", "Scenario", "ScenarioError", "StepProblem",
    "__version__", "builtin_names", "builtin_scenario", "compute_metrics", "load_scenario",
    "make_planner", "parse_scenario", "plan", "run", "simulate",
]
assert set(__all__) == {"__version__", *_EXPORTS}


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'eospp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from eospp.api import plan
    from eospp.es import Budget, ESConfig, ESResult, MixedIntegerES
    from eospp.metrics import Metrics, compute_metrics
    from eospp.planners import Observation, Plan, Planner, make_planner
    from eospp.problem import CollisionCheck, StepProblem
    from eospp.scenario import (
        Scenario,
        ScenarioError,
        builtin_names,
        builtin_scenario,
        load_scenario,
        parse_scenario,
    )
    from eospp.simulation import RunResult, run, simulate
