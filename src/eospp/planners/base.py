"""The small protocol every planner implements: `plan(observation) -> Plan`, and what the
planners share around it."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Protocol

import numpy as np

from eospp.observation import SEPARATION_MARGIN, Observation, Plan
from eospp.problem.step import StepProblem

PEER_EXTRA = 'pip install "eospp[peers]"'


class PlannerUnavailable(RuntimeError):
    """A planner whose optional dependency is not installed (one line, CLI exit status 2)."""


class NotApplicable(ValueError):
    """A planner that cannot fly a scenario as posed (a mixed swarm for a planner without
    per-UAV speed levels and radii): one line, CLI exit status 2; `eospp compare` reports
    the cell as not applicable."""


def supports_mixed_swarms(planner: object) -> bool:
    """Whether a planner (class or instance) plans with each UAV's own speed levels and
    radius: its class attribute `mixed_swarms` (absent: False)."""
    return bool(getattr(planner, "mixed_swarms", False))


def require_extra(module: str, planner: str, extra: str = PEER_EXTRA) -> ModuleType:
    """Import `module` for `planner`, or raise PlannerUnavailable naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise PlannerUnavailable(f"planner {planner!r} needs the {module!r} package: "
                                 f"{extra}") from None


def commanded_violation(observation: Observation, speeds: np.ndarray, headings: np.ndarray
                        ) -> float:
    """Total hard-constraint violation (swept check, m) of commanded controls, eq. (1).

    For planners that do not solve the step's problem themselves (the held baseline, the
    velocity peers): their plan's `feasible` is whether this is 0. speeds: (N,) m/s, any
    values; headings: (N,) rad.
    """
    lim = observation.limits
    speeds = np.asarray(speeds, dtype=float)
    problem = StepProblem.build(
        observation.positions, observation.targets, speed_table=speeds[:, None],
        tau=lim.tau, d_uav=lim.d_uav, bounds=observation.bounds,
        obstacle_centers=observation.obstacle_centers,
        obstacle_radii=observation.obstacle_radii,
        obstacle_velocities=observation.obstacle_velocities,
        obstacle_clearance=observation.obstacle_clearance, collision_check="swept",
        uav_radii=observation.uav_radii, separation_margin=SEPARATION_MARGIN)
    # Each UAV has one "level", its commanded speed (level 0 of its own row).
    index = np.zeros((1, len(speeds)), dtype=np.int64)
    return float(problem.evaluate(index, np.asarray(headings, dtype=float)[None, :])
                 .violation[0])


class Planner(Protocol):
    """A planner is created for one run and asked once per step."""

    name: str

    def plan(self, observation: Observation) -> Plan: ...
