"""The small protocol every planner implements: `plan(observation) -> Plan`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from eospp.scenario import Limits


@dataclass(frozen=True, eq=False)
class Observation:
    """What a planner sees at the start of a step (paper Fig. 1, "observe").

    The wind is never part of it (paper eq. 2). Obstacles are the observed set O(t); a UAV
    that has dropped out appears here as an obstacle of radius 0 with clearance d_uav.
    """

    step: int
    positions: np.ndarray  # (N, 2) float, m, of the UAVs still flying
    targets: np.ndarray  # (N, 2) float, m, the target assigned to each of them
    obstacle_centers: np.ndarray  # (M, 2) float, m
    obstacle_radii: np.ndarray  # (M,) float, m
    obstacle_velocities: np.ndarray  # (M, 2) float, m/s
    obstacle_clearance: np.ndarray  # (M,) float, m
    limits: Limits
    bounds: np.ndarray  # (2, 2) float, m


@dataclass(frozen=True, eq=False)
class Plan:
    """Controls for one step and how they were found."""

    levels: np.ndarray  # (N,) int, speed level index
    headings: np.ndarray  # (N,) float, rad in [0, 2π)
    speeds: np.ndarray  # (N,) float, m/s
    feasible: bool  # the controls satisfy every hard constraint of the step
    generations: int = 0
    evaluations: int = 0
    message: str = ""

    @property
    def velocities(self) -> np.ndarray:
        """Commanded velocities: (N, 2) float, m/s."""
        return self.speeds[:, None] * np.column_stack([np.cos(self.headings),
                                                       np.sin(self.headings)])


class Planner(Protocol):
    """A planner is created for one run and asked once per step."""

    name: str

    def plan(self, observation: Observation) -> Plan: ...
