"""The closed loop in 3D: eq. (2) with 3D wind, the swept checks against spheres and
cylinders (held against dense sampling of the step), 3D observations, CAPT to arrival."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.geometry.distance import cylinder_distance
from eospp.observation import Plan
from eospp.planners.capt import CAPTPlanner
from eospp.scenario import Faults, Wind, builtin_scenario, parse_scenario
from eospp.world.loop import Cylinders, World, _obstacle_gaps, run, simulate
from eospp.world.record import Outcome
from eospp.world.registry import NotApplicable, make_planner

TINY = """
name = "tiny-3d"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[swarm]
start = { kind = "points", points = [[5.0, 5.0, 5.0], [5.0, 30.0, 5.0]] }
target = { kind = "points", points = [[35.0, 5.0, 5.0], [35.0, 30.0, 5.0]] }
[limits]
speed_levels = [0.0, 1.0, 2.0]
[run]
max_steps = 40
[[obstacles]]
center = [20.0, 5.0, 5.0]
radius = 2.0
[[obstacles]]
kind = "cylinder"
center = [20.0, 30.0]
radius = 2.0
z = [0.0, 10.0]
"""


def _tiny(**changes) -> World:
    sc = dataclasses.replace(parse_scenario(TINY), **changes)
    # CAPT's rule: the default assignment takes 3D points once the planner side lands
    return World(sc.instantiate(np.random.default_rng(0)), np.random.default_rng(0),
                 assign=CAPTPlanner.assign)


def _plan(speeds, headings, elevations=None) -> Plan:
    speeds = np.asarray(speeds, dtype=float)
    return Plan(levels=np.zeros(len(speeds), dtype=int), headings=np.asarray(headings, float),
                speeds=speeds, feasible=True,
                elevations=None if elevations is None else np.asarray(elevations, float))


def _dense_gap(start, end, c0, c1, radii, cyl: Cylinders, samples: int = 4001):
    """(N, M + C) m: the same gaps by sampling the step at `samples` instants."""
    s = np.linspace(0.0, 1.0, samples)[:, None, None]
    p = start[None] + s * (end - start)[None]  # (S, N, 3)
    out = []
    for k, r in enumerate(radii):
        c = c0[k] + s * (c1[k] - c0[k])  # (S, 1, 3)
        out.append((np.linalg.norm(p - c, axis=2) - r).min(axis=0))
    for (cx, cy), r, (lo, hi) in zip(cyl.centers, cyl.radii, cyl.z, strict=True):
        out.append(cylinder_distance(p - [cx, cy, 0.0], r, lo, hi).min(axis=0))
    return np.stack(out, axis=1)


def test_the_executed_gaps_to_spheres_and_cylinders_match_dense_sampling() -> None:
    rng = np.random.default_rng(7)
    n = 200
    start = rng.uniform([0, 0, 0], [20, 20, 12], (n, 3))
    end = start + rng.normal(0.0, 4.0, (n, 3))
    c0 = np.array([[10.0, 10.0, 6.0], [4.0, 15.0, 3.0]])
    c1 = c0 + np.array([[0.4, -0.2, 0.1], [0.0, 0.0, 0.0]])
    radii = np.array([2.5, 1.5])
    cyl = Cylinders(np.array([[14.0, 6.0], [5.0, 5.0]]), np.array([2.0, 3.0]),
                    np.array([[0.0, 8.0], [2.0, 6.0]]))
    got = _obstacle_gaps(start, end, c0, c1, radii, cyl)
    want = _dense_gap(start, end, c0, c1, radii, cyl)
    assert got.shape == (n, 4)
    assert np.all(got <= want + 1e-9)  # never above the sampled minimum
    assert np.allclose(got, want, atol=2e-3)  # and the sampling is within its resolution
    assert (got[:, 2:] < 0.0).any() and (got[:, :2] < 0.0).any()  # both kinds are hit


def test_a_sphere_crossed_between_two_safe_end_points_is_a_collision() -> None:
    world = _tiny()
    world.positions = world.positions.copy()
    world.positions[0] = [17.5, 5.0, 5.0]  # 0.5 m before the sphere's boundary, on its axis
    # one step at 2 m/s would end inside; 25 m/s (a test plan, no level) ends 2.5 m past it
    out = world.step(_plan([25.0, 0.0], [0.0, 0.0], [0.0, 0.0]))
    end = world.positions[0]
    assert np.linalg.norm(end - [20.0, 5.0, 5.0]) > 2.0  # the end point is outside
    assert out.outcome == Outcome.COLLISION and "obstacle 0" in out.collision
    assert out.clearance[0] == pytest.approx(-2.0)


def test_climbing_into_a_building_and_flying_over_it() -> None:
    world = _tiny()
    world.positions = world.positions.copy()
    world.positions[1] = [20.0, 30.0, 10.5]  # 0.5 m above the roof
    out = world.step(_plan([0.0, 2.0], [0.0, 0.0], [0.0, -np.pi / 2]))  # sink 0.4 m
    assert out.outcome is None and out.clearance[1] == pytest.approx(0.1)
    out = world.step(_plan([0.0, 2.0], [0.0, 0.0], [0.0, -np.pi / 2]))  # 0.3 m into the roof
    assert out.outcome == Outcome.COLLISION and "cylinder 0" in out.collision
    assert out.clearance[1] == pytest.approx(-0.3)


def test_a_2d_plan_flies_level_and_the_wind_in_3d_moves_z() -> None:
    world = _tiny(wind=Wind(velocity=(0.0, 0.0, 0.5)))
    z0 = world.positions[:, 2].copy()
    world.step(_plan([1.0, 1.0], [0.0, 0.0]))  # no elevations: level
    assert np.allclose(world.positions[:, 2], z0 + 0.2 * 0.5)
    assert np.allclose(world.positions[:, 0], 5.0 + 0.2)
    assert np.allclose(world.velocities[:, 2], 0.5) and np.allclose(world.flown[:, 2], 0.0)


def test_observations_are_3d_and_carry_the_cylinders() -> None:
    obs = _tiny().observe()
    assert obs.dimension == 3 and obs.positions.shape == (2, 3)
    assert obs.obstacle_centers.shape == (1, 3) and obs.velocities.shape == (2, 3)
    assert np.array_equal(obs.cylinder_centers, [[20.0, 30.0]])
    assert np.array_equal(obs.cylinder_z, [[0.0, 10.0]])
    far = _tiny(faults=Faults(sensing_range=5.0)).observe()  # 15 m from both
    assert len(far.cylinder_radii) == 0 and len(far.obstacle_radii) == 0


def test_capt_flies_3d_calm_to_arrival() -> None:
    result = run(builtin_scenario("3d-calm"), "capt", seed=0)
    assert result.outcome == Outcome.SUCCESS
    assert result.positions.shape[1:] == (27, 3) and result.wind.shape[1] == 3
    final = result.positions[-1]
    goal = result.target_points[result.assignment[-1]]
    assert np.linalg.norm(final - goal, axis=1).max() <= 0.25
    assert result.min_separation.min() >= 1.5
    # the block's top and bottom layers climb and sink: the elevations are recorded
    assert np.nanmax(result.elevations) > 0.1 and np.nanmin(result.elevations) < -0.1
    assert np.all(np.abs(np.diff(result.positions[:, :, 2], axis=0)) <= 0.2 * 1.0 + 1e-9)


def test_capt_has_no_obstacle_avoidance_and_3d_city_catches_it() -> None:
    result = simulate(builtin_scenario("3d-city").instantiate(np.random.default_rng(0)),
                      CAPTPlanner())
    assert result.outcome == Outcome.COLLISION and "cylinder" in result.collision
    assert result.min_clearance[-1] < 0.0 and result.cylinder_radii.shape == (7,)


def test_a_2d_only_planner_is_refused_for_a_3d_scenario_in_one_line() -> None:
    pytest.importorskip("pyrvo")  # orca: RVO2 is planar
    with pytest.raises(NotApplicable) as err:
        make_planner("orca", builtin_scenario("3d-city"), np.random.default_rng(0))
    assert str(err.value) == ("planner 'orca' is 2D only: not applicable to the 3D scenario "
                              "'3d-city'")
    assert "\n" not in str(err.value)


def test_the_kinematic_plant_flies_3d_acceleration_limits() -> None:
    """A 3D scenario with [dynamics] gets the kinematic plant through the 3D map: from
    rest, a command of 2 m/s straight up reaches a τ = 0.2 m/s at 1 m/s² (the map itself
    is tested in tests/problem/test_dynamics3d.py)."""
    from eospp.problem.dynamics import Dynamics
    from eospp.world.plants import make_plant

    sc = builtin_scenario("3d-calm")
    accel = dataclasses.replace(sc, limits=dataclasses.replace(
        sc.limits, dynamics=Dynamics(max_acceleration=1.0)))
    plant = make_plant(accel.instantiate(np.random.default_rng(0)))
    n = sc.size
    up = np.tile([0.0, 0.0, 2.0], (n, 1))
    motion = plant.step(0, np.zeros((n, 3)), np.zeros((n, 3)), up, np.zeros(3),
                        np.ones(n, dtype=bool))
    np.testing.assert_allclose(motion.flown, np.tile([0.0, 0.0, sc.limits.tau], (n, 1)))


def test_a_dropout_in_3d_hovers_as_a_3d_obstacle() -> None:
    from eospp.scenario import Dropout

    world = _tiny(faults=Faults(dropouts=(Dropout(uav=1, step=0),)))
    obs = world.observe()
    assert obs.positions.shape == (1, 3) and obs.obstacle_centers.shape == (2, 3)
    out = world.step(_plan([1.0], [0.0], [0.3]))
    assert out.outcome is None and np.isnan(out.record["elevations"][1])
    assert out.record["elevations"][0] == pytest.approx(0.3)
