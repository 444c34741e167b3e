"""What every plant shares: the `Plant` protocol, the `Motion` it returns, the margins and
limits it has the planner plan with (`planning_limits`), and its error."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from eospp.observation import Limits
from eospp.problem.dynamics import Dynamics
from eospp.scenario import PlantKind, PlantSettings, ScenarioError


class PlantUnavailable(ScenarioError):
    """A plant whose optional package is not installed, or that cannot fly the scenario
    (one line naming the field, CLI exit status 2)."""


@dataclass(frozen=True, eq=False)
class Motion:
    """One step as a plant flew it. N UAVs of the start formation."""

    positions: np.ndarray  # (N, D) float, m, at the end of the step
    velocities: np.ndarray  # (N, D) float, m/s, ground velocity over the step (displacement
    # / τ; 0 for UAVs no longer flying)
    flown: np.ndarray  # (N, D) float, m/s, the velocity the planner observes next: the
    # plant's own state (kinematic: v' without the wind; physics: the measured velocity)
    setpoints: np.ndarray  # (N, D) float, m/s, the velocity the plant was set to fly
    path: np.ndarray | None = None  # (K + 1, N, D) float, m, positions sampled within the
    # step, from the start to the end; None: straight lines


class Plant(Protocol):
    """What the world executes commands with."""

    name: str

    def planning_limits(self, limits: Limits) -> Limits:
        """The limits the planner plans with on this plant, from the scenario's."""
        ...

    def step(self, step: int, positions: np.ndarray, flown: np.ndarray,
             commanded: np.ndarray, wind: np.ndarray, active: np.ndarray) -> Motion:
        """Fly one step. positions, flown (the last Motion's), commanded: (N, D) float (m,
        m/s, m/s); wind: (D,) float, m/s; active: (N,) bool (the others hover for good)."""
        ...

    def close(self) -> None:
        """Release what the plant holds (a physics client); called once the run ends."""
        ...


@dataclass(frozen=True)
class PlantDefaults:
    """A plant kind's defaults for the `[plant]` keys a scenario leaves out."""

    separation_margin: float  # m, added to d_uav in what the planner observes
    clearance_margin: float  # m, added to d_obs
    max_acceleration: float | None  # m/s², the planner's limit when there is no [dynamics]


# Measured in docs/dynamics.md ("PyFlyt plant"): with these the flown paths of calm, obstacle
# and wind keep d_uav and d_obs.
PLANT_DEFAULTS = {
    PlantKind.KINEMATIC: PlantDefaults(0.0, 0.0, None),
    PlantKind.PYFLYT: PlantDefaults(separation_margin=0.25, clearance_margin=0.25,
                                    max_acceleration=1.0),
}


def planning_limits(limits: Limits, settings: PlantSettings) -> Limits:
    """The scenario's limits with the plant's margins added and, when the scenario has no
    `[dynamics]`, the plant's acceleration limit (the kinematic plant: `limits` itself)."""
    d = PLANT_DEFAULTS[settings.kind]
    sep = d.separation_margin if settings.separation_margin is None \
        else settings.separation_margin
    clear = d.clearance_margin if settings.clearance_margin is None \
        else settings.clearance_margin
    accel = d.max_acceleration if settings.max_acceleration is None \
        else settings.max_acceleration
    dynamics = limits.dynamics
    if dynamics is None and accel is not None:
        dynamics = Dynamics(max_acceleration=accel)
    if sep == 0.0 and clear == 0.0 and dynamics is limits.dynamics:
        return limits
    return replace(limits, d_uav=limits.d_uav + sep, d_obs=limits.d_obs + clear,
                   dynamics=dynamics)
