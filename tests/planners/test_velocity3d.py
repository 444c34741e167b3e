"""Velocity plans in 3D: elevations from the velocities, and the commanded check of the
velocity peers (separation, spheres, cylinders, workspace in z, vertical speed)."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.observation import Limits, Observation
from eospp.planners.base import commanded_violation
from eospp.planners.velocity import velocity_plan

BOUNDS = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]


def _obs(positions, **more) -> Observation:
    positions = np.asarray(positions, dtype=float)
    return Observation(step=0, positions=positions, targets=positions + 5.0,
                       obstacle_centers=more.pop("centers", np.zeros((0, 3))),
                       obstacle_radii=more.pop("radii", np.zeros(0)),
                       obstacle_velocities=more.pop("velocities", np.zeros((0, 3))),
                       obstacle_clearance=1.0, bounds=BOUNDS,
                       limits=Limits(max_vertical_speed=1.0), **more)


def test_a_3d_velocity_plan_carries_elevations_and_flies_the_velocities() -> None:
    v = np.array([[1.0, 0.0, 0.5], [0.0, -1.0, -0.5], [0.0, 0.0, 0.0]])
    plan = velocity_plan(v, _obs([[5.0, 5.0, 5.0], [15.0, 15.0, 5.0], [25.0, 5.0, 5.0]]))
    assert plan.elevations is not None and plan.elevations[0] == pytest.approx(np.arctan(0.5))
    assert np.allclose(plan.velocities, v) and plan.feasible


@pytest.mark.parametrize("case", ["clear", "pair", "sphere", "cylinder", "ceiling", "climb"])
def test_the_commanded_check_in_3d_flags_each_constraint(case) -> None:
    pos = [[5.0, 5.0, 10.0], [25.0, 25.0, 10.0]]
    v = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    more = {}
    if case == "pair":
        pos[1] = [6.6, 5.0, 10.0]  # 1.6 m ahead, 0.4 m closed in the step: below d_uav
    elif case == "sphere":
        more = {"centers": [[7.5, 5.0, 10.0]], "radii": [1.5], "velocities": [[0.0, 0, 0]]}
    elif case == "cylinder":
        more = {"cylinder_centers": [[7.0, 5.0]], "cylinder_radii": [0.8],
                "cylinder_z": [[0.0, 12.0]]}
    elif case == "ceiling":
        pos[0] = [5.0, 5.0, 19.9]
        v[0] = [0.0, 0.0, 1.0]
    elif case == "climb":
        v[0] = [0.0, 0.0, 1.5]  # faster than max_vertical_speed = 1 m/s
    obs = _obs(pos, **more)
    plan = velocity_plan(v, obs)
    violation = commanded_violation(obs, plan.speeds, plan.headings, plan.elevations)
    assert (violation > 0.0) == (case != "clear") and plan.feasible == (case == "clear")
