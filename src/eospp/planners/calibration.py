"""The set-up cost model's first units, measured once per process at warm-up.

A field of CALIBRATION_DISCS discs (a wall with a gap, like narrow-gap's) with PAIRS_UAVS
UAVs below it and their targets above it is built, its targets' shortest paths solved, the
target set re-solved on it and a swap pass run, three times; the least of each (caches warm
as in a run, no preemption) on both budget clocks gives `units(clock)`: "build" s per
disc², "solve" s per target and disc², "resolve" s and "swaps" s for PAIRS_UAVS UAVs
(`eospp.planners.schedule` scales them). The same warm-up also compiles the guidance
kernels and touches the filling's scipy calls, so the first real step pays for neither.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from eospp.planners.filling import clusters as filling_clusters
from eospp.planners.schedule import PAIRS_UAVS
from eospp.planners.stages.assign import ASSIGNMENT, guidance_costs, swap_costs
from eospp.problem.assignment import assign, improve_by_swaps
from eospp.problem.guidance import GuidanceField
from eospp.problem.step import StepProblem

CALIBRATION_DISCS = 24  # discs of the field timed at warm-up (the per-disc cost model)

_UNITS: dict[Callable[[], float], dict[str, float]] = {}  # clock -> the model's units


def units(clock: Callable[[], float]) -> dict[str, float]:
    """The warm-up model's units on `clock` (perf_counter's for another clock); measured
    on the first call of the process."""
    _warm_up()
    return dict(_UNITS.get(clock, _UNITS[time.perf_counter]))


def _warm_up() -> None:
    if _UNITS:
        return
    f = GuidanceField.build([[9.0, 5.0]], [[5.0, 5.0]], [1.0], [[0.0, 10.0], [0.0, 10.0]],
                            inflation=0.5, eager=False)
    f.cost_and_direction(np.array([[1.0, 5.0]]))
    f = GuidanceField.build([[9.0, 5.0]], [[5.0, 5.0]], [1.0], [[0.0, 10.0], [0.0, 10.0]],
                            inflation=0.5, eager=False, like=f)
    f.solve(f.unsolved())
    f.solve_all()
    filling_clusters(StepProblem.build(
        np.array([[1.0, 1.0], [3.0, 1.0]]), np.array([[1.0, 3.0], [1.5, 3.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 10.0], [0.0, 10.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2))))
    side = round(math.sqrt(PAIRS_UAVS))
    grid = 3.0 * np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)
    positions, targets = grid + np.array([27.0, 7.0]), grid + np.array([27.0, 47.0])
    m = CALIBRATION_DISCS
    centers = np.column_stack([np.linspace(1.0, 59.0, m), np.full(m, 30.0)])
    centers = centers[np.abs(centers[:, 0] - 30.0) > 3.0]

    def straight(i: np.ndarray, k: np.ndarray) -> np.ndarray:
        return np.linalg.norm(positions[i] - targets[k], axis=1)

    clocks = (time.perf_counter, time.process_time)
    times = []
    for _ in range(3):  # the least of three: caches warm as in a run, no preemption
        marks = [[c() for c in clocks]]
        f = GuidanceField.build(targets, centers, np.full(len(centers), 2.0),
                                [[0.0, 60.0], [0.0, 60.0]], inflation=0.25, eager=False)
        marks.append([c() for c in clocks])
        f.solve_all()
        marks.append([c() for c in clocks])
        base = assign(ASSIGNMENT, positions, targets,
                      cost=guidance_costs(f, positions, targets))
        marks.append([c() for c in clocks])
        improve_by_swaps(positions, targets, base, hysteresis=0.8, bound=straight,
                         cost=swap_costs(f, positions))
        marks.append([c() for c in clocks])
        times.append(np.diff(np.array(marks), axis=0))  # (pieces, clocks) s
    least = np.min(times, axis=0)
    m2 = len(centers) ** 2
    for j, c in enumerate(clocks):
        build, solve, resolve, swaps = least[:, j]
        _UNITS[c] = {"build": float(build / m2), "solve": float(solve / (len(targets) * m2)),
                     "resolve": float(resolve), "swaps": float(swaps)}
