"""Planners behind one protocol; `make_planner` builds one by name."""

from __future__ import annotations

import numpy as np

from eospp.es import Budget
from eospp.planners.base import Observation, Plan, Planner
from eospp.planners.baseline import BaselinePlanner
from eospp.planners.eospp import EOSPPPlanner
from eospp.scenario import Scenario

PLANNER_NAMES = ("eospp", "baseline")


def default_budget(scenario: Scenario) -> Budget:
    """The scenario's `[planner]` budget, else one planning interval of wall clock."""
    return scenario.planner.budget or Budget(seconds=scenario.limits.tau)


def make_planner(name: str, scenario: Scenario, rng: np.random.Generator,
                 budget: Budget | None = None) -> Planner:
    """A fresh planner for one run of `scenario`."""
    budget = budget or default_budget(scenario)
    if name == "eospp":
        return EOSPPPlanner(scenario.planner, budget, rng)
    if name == "baseline":
        return BaselinePlanner(scenario.planner, budget, rng,
                               arrival_tolerance=scenario.run.arrival_tolerance)
    raise ValueError(f"unknown planner {name!r} (choose from {', '.join(PLANNER_NAMES)})")


__all__ = ["PLANNER_NAMES", "BaselinePlanner", "EOSPPPlanner", "Observation", "Plan",
           "Planner", "default_budget", "make_planner"]
