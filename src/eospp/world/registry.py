"""Build a planner by name for a run of a scenario: the registry the simulator, the
experiments and the command line share."""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable, Planner, PlannerUnavailable, supports_mixed_swarms
from eospp.planners.baseline import BaselinePlanner
from eospp.planners.presets import eospp_planner
from eospp.scenario import Scenario

PLANNER_NAMES = ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt", "nav-hl",
                 "nav-hrvo", "nav-sf", "nav-orca")


def default_budget(scenario: Scenario) -> Budget:
    """The scenario's `[planner]` budget, else one planning interval of wall clock."""
    return scenario.planner.budget or Budget(seconds=scenario.limits.tau)


def make_planner(name: str, scenario: Scenario, rng: np.random.Generator,
                 budget: Budget | None = None) -> Planner:
    """A fresh planner for one run of `scenario`; raises ValueError for an unknown name,
    PlannerUnavailable when its optional dependency is missing and NotApplicable when it
    cannot fly the scenario (a mixed swarm, for a planner without `mixed_swarms`)."""
    planner = _make(name, scenario, rng, budget)
    if scenario.classes and not supports_mixed_swarms(planner):
        raise NotApplicable(f"planner {name!r} does not support mixed swarms (per-UAV speed "
                            "levels)")
    return planner


def _make(name: str, scenario: Scenario, rng: np.random.Generator,
          budget: Budget | None) -> Planner:
    budget = budget or default_budget(scenario)
    if name == "eospp":
        return eospp_planner(scenario.planner, budget, rng)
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
    if name.startswith("nav-"):
        from eospp.planners.navground import NavgroundPlanner

        return NavgroundPlanner(name)
    raise ValueError(f"unknown planner {name!r} (choose from {', '.join(PLANNER_NAMES)})")


__all__ = ["PLANNER_NAMES", "NotApplicable", "PlannerUnavailable", "default_budget",
           "make_planner"]
