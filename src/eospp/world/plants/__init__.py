"""Plants: what executes the planner's commands in the world.

A plant takes, once per planning step, the commanded velocity of every UAV and flies it for
τ seconds. `KinematicPlant` is eq. (2) itself, through the `[dynamics]` acceleration limits
when the scenario has them (`eospp.problem.dynamics.achieved_velocity`, the same map the
planner predicts with): every motion within a step is then a straight line. The PyFlyt plant
(`eospp.world.plants.pyflyt`, the `pyflyt` extra) flies simulated quadrotors at the physics
rate and returns the path it sampled within the step, which the world checks instead.

A plant also says which limits the planner should plan with (`planning_limits`): the
scenario's for the kinematic plant; for a physics plant the margins that keep its flown
paths within the scenario's d_uav and d_obs, and the acceleration its vehicles can follow.

In 3D the kinematic plant flies eq. (2) with 3-vectors (the command, the wind), through the
3D acceleration map (an ellipsoid of horizontal and vertical limits) under `[dynamics]`;
the PyFlyt plant flies 3D scenarios from their start positions, and 2D ones at
`[plant] altitude`.
"""

from __future__ import annotations

from eospp.scenario import Instance, PlantKind
from eospp.world.plants.base import (
    PLANT_DEFAULTS,
    Motion,
    Plant,
    PlantDefaults,
    PlantUnavailable,
    planning_limits,
)
from eospp.world.plants.kinematic import KinematicPlant


def make_plant(instance: Instance) -> Plant:
    """The plant of the scenario's `[plant]` table for one run of `instance`; raises
    `PlantUnavailable` (a ValueError) when the plant's optional package is missing."""
    sc = instance.scenario
    if sc.plant.kind == PlantKind.PYFLYT:
        from eospp.world.plants.pyflyt import PyFlytPlant

        return PyFlytPlant(instance, planning_limits(sc.limits, sc.plant))
    return KinematicPlant(sc.limits)


__all__ = ["PLANT_DEFAULTS", "KinematicPlant", "Motion", "Plant", "PlantDefaults",
           "PlantUnavailable", "make_plant", "planning_limits"]
