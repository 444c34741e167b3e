"""Planners behind one protocol; `make_planner` builds one by name."""

from __future__ import annotations

import numpy as np

from eospp.es import Budget
from eospp.planners.base import Observation, Plan, Planner
from eospp.planners.baseline import BaselinePlanner
from eospp.planners.eospp import EOSPPPlanner
from eospp.scenario import Scenario

PLANNER_NAMES = ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt")
PEER_EXTRA = 'pip install "eospp[peers]"'


class PlannerUnavailable(RuntimeError):
    """A planner whose optional dependency is not installed (one line, CLI exit status 2)."""


def require_extra(module: str, planner: str):
    """Import `module` for `planner`, or raise PlannerUnavailable naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise PlannerUnavailable(f"planner {planner!r} needs the {module!r} package: "
                                 f"{PEER_EXTRA}") from None


def default_budget(scenario: Scenario) -> Budget:
    """The scenario's `[planner]` budget, else one planning interval of wall clock."""
    return scenario.planner.budget or Budget(seconds=scenario.limits.tau)


def make_planner(name: str, scenario: Scenario, rng: np.random.Generator,
                 budget: Budget | None = None) -> Planner:
    """A fresh planner for one run of `scenario`."""
    budget = budget or default_budget(scenario)
    if name == "eospp":
        if scenario.planner.preset == "fast":
            from eospp.planners.fast import FastPlanner

            return FastPlanner(scenario.planner, budget, rng)
        return EOSPPPlanner(scenario.planner, budget, rng)
    if name == "baseline":
        return BaselinePlanner(scenario.planner, budget, rng,
                               arrival_tolerance=scenario.run.arrival_tolerance)
    if name in ("orca", "orca-levels"):
        from eospp.planners.orca import ORCAPlanner

        return ORCAPlanner(rng, quantize=name == "orca-levels")
    if name == "cbf":
        from eospp.planners.cbf import CBFPlanner

        return CBFPlanner()
    if name == "capt":
        from eospp.planners.capt import CAPTPlanner

        return CAPTPlanner()
    raise ValueError(f"unknown planner {name!r} (choose from {', '.join(PLANNER_NAMES)})")


__all__ = ["PLANNER_NAMES", "BaselinePlanner", "EOSPPPlanner", "Observation", "Plan",
           "Planner", "PlannerUnavailable", "default_budget", "make_planner", "require_extra"]
