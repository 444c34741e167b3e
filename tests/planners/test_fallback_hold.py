"""The 3D fallback in a drift holds the swarm's ground track still (`fallback.holds`)."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.planners import fallback
from eospp.problem.step import StepProblem

LEVELS = np.array([0.0, 0.75, 1.5, 2.0])  # m/s
TAU = 0.2  # s
DRIFT = np.array([-0.208, -0.176, 0.0])  # m/s, wall-over-1-wind's


def beside_a_building(drift: np.ndarray, climb: float | None = 1.0) -> StepProblem:
    """Four UAVs 1.6 m apart at 17 m, the nearest d_obs = 1 m off a 3 m building
    (below its 18.8 m roof) on the side the drift blows it towards, posed in the frame that
    drifts with the drift (targets and bounds less τ drift, the building moving at −drift)."""
    u = -drift[:2] / np.hypot(*drift[:2])  # from the building towards the UAVs: upwind
    side = np.array([-u[1], u[0]])
    base = np.array([25.8, 30.0]) + (4.0 + 1e-6) * u  # (rounding: a hair outside)
    xy = np.array([base, base + 1.6 * u, base + 1.6 * side, base + 1.6 * (u + side)])
    positions = np.column_stack([xy, np.full(4, 17.0)])
    shift = TAU * drift
    return StepProblem.build(
        positions, positions + np.array([0.0, 20.0, 0.0]) - shift, speed_levels=LEVELS,
        tau=TAU, d_uav=1.5, bounds=np.array([[0.0, 60.0], [0.0, 60.0], [0.0, 35.0]])
        - shift[:, None], cylinder_centers=[[25.8, 30.0]], cylinder_radii=[3.0],
        cylinder_z=[[0.0, 18.772]], cylinder_clearance=1.0, cylinder_velocity=-drift,
        max_vertical_speed=climb, delta=1.0)


def test_hover_is_blown_into_the_margin_and_the_hold_is_not() -> None:
    problem = beside_a_building(DRIFT)
    n = problem.size
    hover = problem.evaluate(np.zeros((1, n), dtype=np.int64), np.zeros((1, n)),
                             np.zeros((1, n)))
    assert not hover.feasible[0]
    levels, headings, elevations = fallback.holds(problem, DRIFT)
    assert levels.shape == (2, n) and (levels == 1).all()  # 0.75 m/s: the slowest that fits
    held = problem.evaluate(levels, headings, elevations)
    assert held.feasible.all()
    moved = problem.tau * problem.achieved_velocities(levels, headings, elevations) + TAU * DRIFT
    np.testing.assert_allclose(moved[..., :2], 0.0, atol=1e-12)  # the ground track holds
    assert moved[0, :, 2] == pytest.approx(TAU * np.sqrt(0.75**2 - np.hypot(*DRIFT[:2])**2))
    assert (moved[1, :, 2] < 0).all()  # the second one sinks


def test_the_fallback_in_a_drift_tries_the_holds() -> None:
    problem = beside_a_building(DRIFT)
    n = problem.size
    toward = np.full(n, np.arctan2(DRIFT[1], DRIFT[0]))  # an ES answer into the building
    calm = fallback.choose(problem, np.full(n, 3), toward, elevations=np.zeros(n))
    held = fallback.choose(problem, np.full(n, 3), toward, elevations=np.zeros(n),
                           drift=DRIFT)
    assert held.feasible
    assert held.fixed == calm.fixed + 2


@pytest.mark.parametrize("drift, climb", [
    (None, 1.0), (np.array([-3.0, 0.0, 0.0]), 1.0),  # none, or faster than every level
    (np.array([-0.1, 0.0, 0.0]), 0.2)])  # no level's climb within max_vertical_speed
def test_no_hold_where_no_level_cancels_the_drift(drift, climb) -> None:
    problem = beside_a_building(DRIFT, climb)
    assert len(fallback.holds(problem, drift)[0]) == 0
