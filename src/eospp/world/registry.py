"""Build a planner by name for a run of a scenario: the registry the simulator, the
experiments and the command line share.

A planner says which workspaces it flies with a class attribute `dimensions` (`(2, 3)`:
2D and 3D; absent means `(2,)`); `make_planner` refuses a scenario of another dimension
with `NotApplicable`, one line naming the planner and the scenario; so does a mixed swarm
for a planner without a true class attribute `mixed_swarms`."""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable, Planner, PlannerUnavailable, supports_mixed_swarms
from eospp.planners.baseline import BaselinePlanner
from eospp.planners.presets import eospp_planner
from eospp.scenario import Scenario

PLANNER_NAMES = ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt", "nav-hl",
                 "nav-hrvo", "nav-sf", "nav-orca")


def planner_dimensions(planner: Planner) -> tuple[int, ...]:
    """The workspace dimensions `planner` flies: its `dimensions` attribute, else (2,)."""
    return tuple(getattr(planner, "dimensions", (2,)))


def default_budget(scenario: Scenario) -> Budget:
    """The scenario's `[planner]` budget, else one planning interval of wall clock."""
    return scenario.planner.budget or Budget(seconds=scenario.limits.tau)


def make_planner(name: str, scenario: Scenario, rng: np.random.Generator,
                 budget: Budget | None = None) -> Planner:
    """A fresh planner for one run of `scenario`; raises ValueError for an unknown name,
    PlannerUnavailable when its optional dependency is missing and NotApplicable when it
    cannot fly the scenario: another dimension, or a mixed swarm for a planner without
    `mixed_swarms`."""
    planner = _build(name, scenario, rng, budget or default_budget(scenario))
    if scenario.dimensions not in planner_dimensions(planner):
        raise NotApplicable(f"planner {name!r} is {_only(planner_dimensions(planner))}: not "
                            f"applicable to the {scenario.dimensions}D scenario "
                            f"{scenario.name!r}")
    if scenario.classes and not supports_mixed_swarms(planner):
        raise NotApplicable(f"planner {name!r} does not support mixed swarms (per-UAV speed "
                            "levels)")
    return planner


def applicable(name: str, scenario: Scenario) -> bool:
    """Whether planner `name` flies `scenario` (its dimension and its classes);
    PlannerUnavailable for a missing extra and ValueError for an unknown name, as
    `make_planner`."""
    try:
        make_planner(name, scenario, np.random.default_rng(0))
    except NotApplicable:
        return False
    return True


def _only(dimensions: tuple[int, ...]) -> str:
    return " and ".join(f"{d}D" for d in dimensions) + " only"


def _build(name: str, scenario: Scenario, rng: np.random.Generator, budget: Budget
           ) -> Planner:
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


__all__ = ["PLANNER_NAMES", "NotApplicable", "PlannerUnavailable", "applicable",
           "default_budget", "make_planner", "planner_dimensions"]
