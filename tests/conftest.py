"""Shared fixtures: seeded generators, the paper's setup, a dense-sampling oracle and a fake
clock."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import eospp
from eospp.problem.assignment import assign_targets
from eospp.problem.step import StepProblem

DENSE_SAMPLES = 201  # samples of s per refinement level of the dense-sampling oracle
DENSE_LEVELS = 3


class FakeClock:
    """A clock that advances `tick` seconds every time it is read: the cost of any work is
    its readings, so deadlines are deterministic."""

    def __init__(self, tick: float) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


@pytest.fixture
def fake_clock() -> type[FakeClock]:
    """`FakeClock`, to build with a tick: `fake_clock(1e-6)`."""
    return FakeClock


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with a fixed seed for every test."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def paper_scenario() -> eospp.Scenario:
    """The paper's formation transition (built-in `calm`): 3x3 grid to a circle of 9."""
    return eospp.builtin_scenario("calm")


@pytest.fixture(scope="session")
def paper_start_and_targets(paper_scenario: eospp.Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (9, 2) and their Hungarian-assigned targets (9, 2), m."""
    start = paper_scenario.start_positions()
    points = paper_scenario.target_positions()
    return start, points[assign_targets(start, points)]


@pytest.fixture
def paper_problem(paper_scenario: eospp.Scenario,
                  paper_start_and_targets: tuple[np.ndarray, np.ndarray]) -> StepProblem:
    """The one-step problem at t = 0 of the paper's setup, with one static obstacle nearby."""
    start, targets = paper_start_and_targets
    lim = paper_scenario.limits
    return StepProblem.build(
        start, targets, speed_levels=np.asarray(lim.speed_levels), tau=lim.tau,
        d_uav=lim.d_uav, bounds=np.asarray(paper_scenario.bounds),
        obstacle_centers=[[36.0, 30.0]], obstacle_radii=[2.5], obstacle_clearance=lim.d_obs)


@pytest.fixture(scope="session")
def dense_min_distance() -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Oracle: min over sampled s in [0, 1] of |rel_start + s rel_displacement|.

    201 samples of [0, 1], then twice 201 samples around the best one so far (the distance
    is convex in s, so the minimiser lies within one spacing of the best sample). The result
    is an upper bound of the true minimum, within |rel_displacement| * 1e-6 m of it.
    rel_start, rel_displacement: (..., 2) float, broadcastable; returns the broadcast shape.
    """

    def oracle(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
        r0, d = np.broadcast_arrays(np.asarray(rel_start, float),
                                    np.asarray(rel_displacement, float))
        r0, d = r0[..., None, :], d[..., None, :]
        center = np.full((*r0.shape[:-2], 1), 0.5)
        half = 0.5
        best = np.full(r0.shape[:-2], np.inf)
        for _ in range(DENSE_LEVELS):
            s = np.clip(center + np.linspace(-half, half, DENSE_SAMPLES), 0.0, 1.0)
            dist = np.linalg.norm(r0 + s[..., None] * d, axis=-1)
            k = np.argmin(dist, axis=-1)
            best = np.minimum(best, np.take_along_axis(dist, k[..., None], -1)[..., 0])
            center = np.take_along_axis(s, k[..., None], -1)
            half = 2.0 * half / (DENSE_SAMPLES - 1)
        return best

    return oracle
