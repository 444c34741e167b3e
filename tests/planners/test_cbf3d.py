"""The CBF filter in 3D (issue 12): the QP in (vx, vy, vz), spheres and cylinders (side and
caps) as barriers, the speed polyhedron, the floor and ceiling and max_vertical_speed."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.geometry.distance import cylinder_distance, min_distance_over_step
from eospp.observation import Limits, Observation
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import run

pytest.importorskip("qpsolvers")

from eospp.planners.cbf import CBFPlanner, speed_faces_3d, speed_rows_3d

# One UAV at a building's side, one at a sphere, one climbing over a pillar's top (each a
# little off-centre: a filter stalls head-on); no wind, so the barriers' guarantee holds
# for the executed motion too.
BLOCK = """
name = "cbf-3d"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[swarm]
start = { kind = "points", points = [[4.0, 5.0, 5.0], [4.0, 20.0, 6.0], [4.0, 33.0, 2.0]] }
target = { kind = "points", points = [[36.0, 5.0, 5.0], [36.0, 20.0, 6.0], [36.0, 33.0, 9.0]] }
[limits]
speed_levels = [0.0, 1.0, 2.0]
max_vertical_speed = 0.5
[run]
max_steps = 200
[[obstacles]]
kind = "cylinder"
center = [20.0, 6.0]
radius = 3.0
z = [0.0, 12.0]
[[obstacles]]
center = [20.0, 21.0, 7.0]
radius = 2.5
[[obstacles]]
kind = "cylinder"
center = [20.0, 33.0]
radius = 2.0
z = [0.0, 5.0]
"""


def test_the_speed_polyhedron_lies_within_the_speed_sphere_and_loses_little() -> None:
    faces, inscribed = speed_faces_3d()
    assert 0.96 < inscribed < 1.0
    rng = np.random.default_rng(0)
    v = rng.normal(size=(20000, 3))
    v *= rng.uniform(0.0, 1.1, (20000, 1)) / np.linalg.norm(v, axis=1, keepdims=True)
    inside = (v @ faces.T <= inscribed).all(axis=1)
    assert np.linalg.norm(v[inside], axis=1).max() <= 1.0  # s_max = 1: never above it
    assert (np.linalg.norm(v, axis=1) <= inscribed)[~inside].sum() == 0  # a ball inside it


def test_speed_rows_3d_bound_each_uavs_speed_and_vertical_speed() -> None:
    g, h = speed_rows_3d(2, np.array([2.0, 1.0]), np.array([-0.5, 0.0]), np.array([0.5, 0.3]))
    u = np.array([1.9, 0.0, 0.0, 0.0, 0.0, 0.3])
    assert np.all(g @ u <= h + 1e-12)
    for bad in ([0, 0, 0.6, 0, 0, 0], [0, 0, 0, 0, 0, -0.1], [0, 0, 0, 1.0, 0, 0]):
        assert np.any(g @ np.asarray(bad, float) > h)


def test_cbf_flies_3d_calm_at_the_step_bound_within_the_vertical_speed() -> None:
    result = run(builtin_scenario("3d-calm"), "cbf", seed=0)
    assert result.success and result.steps == 53  # the climb at 1 m/s sets the pace
    climb = np.abs(np.diff(result.positions[..., 2], axis=0)) / result.tau
    assert climb.max() <= result.max_vertical_speed * (1 + 1e-9)
    assert result.min_separation.min() >= result.d_uav - 1e-6


def test_cbf_keeps_the_clearance_of_cylinders_and_spheres_in_3d() -> None:
    sc = parse_scenario(BLOCK)
    result = run(sc, "cbf", seed=0)
    assert result.success, result.collision
    assert result.min_clearance.min() >= sc.limits.d_obs - 1e-6
    # the swept motion, checked here as well: the straight step between recorded positions
    p = result.positions
    s = np.linspace(0.0, 1.0, 51)[:, None, None, None]
    path = p[:-1][None] + s * (p[1:] - p[:-1])[None]  # (S, T, N, 3)
    building = cylinder_distance(path - np.array([20.0, 6.0, 0.0]), 3.0, 0.0, 12.0)
    assert 1.0 - 1e-6 <= building[..., 0].min() < 1.1  # at the margin, round the side
    pillar = cylinder_distance(path - np.array([20.0, 33.0, 0.0]), 2.0, 0.0, 5.0)
    assert 1.0 - 1e-6 <= pillar[..., 2].min() < 1.1  # over the top: the cap's barrier
    sphere = min_distance_over_step(p[:-1, 1] - [20.0, 21.0, 7.0], p[1:, 1] - p[:-1, 1])
    assert sphere.min() >= 2.5 + 1.0 - 1e-6
    climb = np.abs(np.diff(p[..., 2], axis=0)) / result.tau
    assert climb.max() <= 0.5 * (1 + 1e-9)


def _one_uav(position, target, **limits) -> Observation:
    return Observation(step=0, positions=[position], targets=[target],
                       obstacle_centers=np.zeros((0, 3)), obstacle_radii=[],
                       obstacle_velocities=np.zeros((0, 3)), obstacle_clearance=[],
                       limits=Limits(**limits), bounds=[[0, 40], [0, 40], [0, 20.0]])


def test_cbf_3d_stops_at_the_ceiling_and_climbs_no_faster_than_allowed() -> None:
    planner = CBFPlanner()
    near = planner.plan(_one_uav([10.0, 10.0, 19.9], [10.0, 10.0, 30.0]))  # above the box
    v = near.velocities[0]
    assert v[2] == pytest.approx(2.5 * 0.1, abs=1e-3)  # γ (z_max − z): the ceiling barrier
    steep = planner.plan(_one_uav([10.0, 10.0, 2.0], [12.0, 10.0, 12.0],
                                  max_vertical_speed=0.8))
    v = steep.velocities[0]
    assert v[2] == pytest.approx(0.8, abs=1e-3) and v[2] <= 0.8 and steep.feasible
    assert v[0] / v[2] == pytest.approx(2.0 / 10.0, rel=1e-4)  # scaled along its line


def test_cbf_3d_mixed_swarm_uses_each_classes_vertical_speed() -> None:
    obs = Observation(step=0, positions=[[10.0, 10.0, 2.0], [20.0, 10.0, 2.0]],
                      targets=[[10.0, 10.0, 12.0], [20.0, 10.0, 12.0]],
                      obstacle_centers=np.zeros((0, 3)), obstacle_radii=[],
                      obstacle_velocities=np.zeros((0, 3)), obstacle_clearance=[],
                      limits=Limits(max_vertical_speed=1.0),
                      bounds=[[0, 40], [0, 40], [0, 20.0]], uav_radii=[0.5, 1.0],
                      uav_speed_levels=[[0, 1, 2, 3.0], [0, 0.5, 1, 1.5]],
                      uav_vertical_speeds=[2.5, 0.6])
    plan = CBFPlanner().plan(obs)
    assert plan.velocities[:, 2] == pytest.approx([2.5, 0.6], abs=1e-3) and plan.feasible
