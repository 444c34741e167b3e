"""One planning step from plain arrays: the entry point for a flight stack.

`plan(positions, targets, ...)` builds an `Observation`, validates it (a `ValueError` names
the bad argument; a NaN never reaches the planner) and returns the EOSPP planner's `Plan`:
finite speed levels in range, headings in [0, 2π), and whether every hard constraint holds.
For a planner kept across steps (its ES object and warm-up reused), build one with
`eospp.planners.presets.eospp_planner` and call its `plan(Observation)` every step;
this function is the one-shot form.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Sequence

import numpy as np

from eospp.observation import Limits, Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.planners.eospp import deadline_warning
from eospp.planners.presets import eospp_planner
from eospp.planners.settings import PlannerSettings
from eospp.scenario import Obstacle, Scenario


def plan(positions: np.ndarray | Sequence[Sequence[float]],
         targets: np.ndarray | Sequence[Sequence[float]], *,
         obstacles: Sequence[Obstacle] = (),
         limits: Limits | None = None,
         bounds: np.ndarray | Sequence[Sequence[float]] | None = None,
         budget: Budget | None = None,
         settings: PlannerSettings | None = None,
         seed: int | np.random.Generator = 0,
         step: int = 0) -> Plan:
    """Controls for one step of an N-UAV swarm.

    positions, targets: (N, 2) float, m, the target already assigned to each UAV (see
    `eospp.problem.assignment.assign_targets`). obstacles: discs with optional velocity,
    observed now. limits: τ, speed levels, d_uav, d_obs (default: the paper's). bounds:
    [[xmin, xmax], [ymin, ymax]], m (default: the paper's [0, 60]²). budget: default one
    planning interval τ of wall clock; pass `Budget(generations=G)` for reproducible output.
    """
    limits = Limits() if limits is None else limits
    settings = PlannerSettings() if settings is None else settings
    if not isinstance(limits, Limits):
        raise ValueError(f"limits: must be an eospp.Limits, got {type(limits).__name__}")
    if not isinstance(settings, PlannerSettings):
        raise ValueError(f"settings: must be an eospp.PlannerSettings, got "
                         f"{type(settings).__name__}")
    budget = budget or settings.budget or Budget(seconds=limits.tau)
    if not isinstance(budget, Budget):
        raise ValueError(f"budget: must be an eospp.Budget, got {type(budget).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral | np.random.Generator) \
            or (isinstance(seed, numbers.Integral) and seed < 0):
        raise ValueError(f"seed: must be an integer >= 0 or a numpy Generator, got {seed!r}")
    if isinstance(step, bool) or not isinstance(step, numbers.Integral) or step < 0:
        raise ValueError(f"step: must be an integer >= 0, got {step!r}")
    if obstacles is None or isinstance(obstacles, str | bytes | Obstacle):
        raise ValueError(f"obstacles: must be a sequence of eospp.scenario.Obstacle "
                         f"(() for none), got {type(obstacles).__name__}")
    obstacles = tuple(obstacles)
    for k, o in enumerate(obstacles):
        if not isinstance(o, Obstacle):
            raise ValueError(f"obstacles[{k}]: must be an eospp.scenario.Obstacle, "
                             f"got {type(o).__name__}")
        for name, shape in (("center", (2,)), ("radius", ()), ("velocity", (2,))):
            value = np.asarray(getattr(o, name), dtype=object)
            if value.shape != shape or not all(
                    isinstance(x, numbers.Real) and not isinstance(x, bool)
                    for x in value.reshape(-1)):
                want = "a number" if not shape else "2 numbers [x, y]"
                raise ValueError(f"obstacles[{k}].{name}: must be {want}, "
                                 f"got {getattr(o, name)!r}")
    m = len(obstacles)
    observation = Observation(
        step=step,
        positions=positions,
        targets=targets,
        obstacle_centers=np.array([o.center for o in obstacles], dtype=float).reshape(m, 2)
        if m else np.zeros((0, 2)),
        obstacle_radii=np.array([o.radius for o in obstacles], dtype=float),
        obstacle_velocities=np.array([o.velocity for o in obstacles],
                                     dtype=float).reshape(m, 2) if m else np.zeros((0, 2)),
        obstacle_clearance=np.full(m, limits.d_obs),
        limits=limits,
        bounds=Scenario.bounds if bounds is None else bounds,
    )
    if (warning := deadline_warning(len(observation.positions), budget)) is not None:
        warnings.warn(warning, RuntimeWarning, stacklevel=2)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    return eospp_planner(settings, budget, rng).plan(observation)
