"""The result of one optimisation, whichever optimiser produced it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """Best-so-far controls of one step (field names after scipy.optimize.OptimizeResult).

    `state` is the optimiser's own final state (an `ESState`, a `CoevolutionState`): for
    inspection, and what a planner hands back as the next step's warm start.
    """

    levels: np.ndarray  # (N,) int, best-so-far speed levels
    headings: np.ndarray  # (N,) float, rad
    fun: float  # objective of the best-so-far candidate (log fitness for the paper ES)
    violation: float  # m, its total constraint violation (0 when feasible)
    nit: int  # generations
    nfev: int  # candidate evaluations
    wall_time: float  # s, on the budget's clock
    message: str  # which budget limit stopped it
    state: Any = None
    elevations: np.ndarray | None = None  # (N,) float, rad, 3D only: best-so-far elevations
    speeds: np.ndarray | None = None  # (N,) float, m/s, continuous speeds commanded instead
    # of the levels' (a stage's set lines, `planners.stages.straight`; None: the levels')

    @property
    def feasible(self) -> bool:
        return self.violation <= 0.0

    success = feasible
