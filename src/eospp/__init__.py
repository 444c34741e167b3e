"""eospp: evolutionary online swarm path planning for UAV formation transition."""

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

__version__ = "0.1.0"

__all__ = [
    "Budget", "CollisionCheck", "ESConfig", "ESResult", "Metrics", "MixedIntegerES",
    "Observation", "Plan", "Planner", "RunResult", "Scenario", "ScenarioError", "StepProblem",
    "__version__", "builtin_names", "builtin_scenario", "compute_metrics", "load_scenario",
    "make_planner", "parse_scenario", "plan", "run", "simulate",
]
