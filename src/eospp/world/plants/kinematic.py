"""Eq. (2) as a plant, through the `[dynamics]` acceleration limits when given."""

from __future__ import annotations

import numpy as np

from eospp.observation import Limits
from eospp.problem.dynamics import achieved_velocity
from eospp.world.plants.base import Motion


class KinematicPlant:
    """Eq. (2): p(t+1) = p(t) + τ (v' + v_g), v' the command through the acceleration limits
    (the command itself without `[dynamics]`); a UAV no longer flying stays where it is.
    Dimension-free without `[dynamics]`: (N, 2) or (N, 3) positions, commands and wind."""

    name = "kinematic"

    def __init__(self, limits: Limits) -> None:
        self.tau = limits.tau
        self.dynamics = limits.dynamics

    def planning_limits(self, limits: Limits) -> Limits:
        return limits

    def step(self, step: int, positions: np.ndarray, flown: np.ndarray,
             commanded: np.ndarray, wind: np.ndarray, active: np.ndarray) -> Motion:
        velocity = np.where(active[:, None],
                            achieved_velocity(flown, commanded, self.dynamics, self.tau), 0.0)
        moving = np.where(active[:, None], velocity + wind, 0.0)
        return Motion(positions=positions + self.tau * moving, velocities=moving,
                      flown=velocity, setpoints=velocity)

    def close(self) -> None:
        pass
