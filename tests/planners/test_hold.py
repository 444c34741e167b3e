"""Holds that hold: during a show's hold every UAV is commanded to stay where the hold
began (hover without wind, the level that cancels a measured wind), unless that breaks a
hard constraint of the step."""

from __future__ import annotations

import dataclasses

import numpy as np

import eospp
from eospp.observation import Limits, Observation, Plan
from eospp.planners.hold import (
    HOLD_DRIFT,
    HOLD_SPEED,
    HoldingPlanner,
    hold_controls,
    settle_controls,
)
from eospp.problem.dynamics import Dynamics, achieved_velocity
from eospp.results.holds import hold_report
from eospp.scenario import parse_scenario

LIMITS = Limits(tau=0.5, speed_levels=(0.0, 0.2, 0.5, 0.95), d_uav=1.5, d_obs=1.0)


def _observation(positions, step: int = 0, velocities=None, holding: bool = True,
                 obstacles=None, obstacle_velocities=None) -> Observation:
    positions = np.asarray(positions, dtype=float)
    centers = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, float)
    moving = np.zeros_like(centers) if obstacle_velocities is None else \
        np.asarray(obstacle_velocities, float)
    return Observation(step=step, positions=positions, targets=positions,
                       obstacle_centers=centers, obstacle_radii=np.full(len(centers), 0.5),
                       obstacle_velocities=moving, obstacle_clearance=np.ones(len(centers)),
                       limits=LIMITS, bounds=[[0.0, 50.0], [0.0, 50.0]],
                       velocities=velocities, holding=holding)


class Counting:
    """A planner that flies straight up the y axis and counts its calls."""

    name = "counting"

    def __init__(self) -> None:
        self.calls = 0

    def plan(self, observation: Observation) -> Plan:
        self.calls += 1
        n = len(observation.positions)
        return Plan(levels=np.ones(n, dtype=np.int64), headings=np.full(n, np.pi / 2),
                    speeds=np.full(n, 0.2), feasible=True)


def test_without_wind_every_uav_hovers_at_its_point() -> None:
    obs = _observation([[10.0, 10.0], [20.0, 10.0]])
    levels, _, elevations = hold_controls(obs, obs.positions, None)
    assert levels.tolist() == [0, 0] and elevations is None


def test_under_wind_the_level_that_cancels_it_is_commanded_against_it() -> None:
    obs = _observation([[10.0, 10.0]])
    levels, headings, _ = hold_controls(obs, obs.positions, np.array([0.45, 0.0]))
    assert levels.tolist() == [2]  # 0.5 m/s cancels 0.45 m/s best of 0, 0.2, 0.5, 0.95
    np.testing.assert_allclose(headings, [np.pi])
    # a UAV blown off its point is brought back: 0.2 m off over τ = 0.5 s needs 0.4 m/s
    levels, headings, _ = hold_controls(obs, obs.positions + np.array([[0.0, 0.2]]), None)
    assert levels.tolist() == [2]
    np.testing.assert_allclose(headings, [np.pi / 2])


def test_the_wrapper_plans_outside_holds_and_holds_inside_them() -> None:
    inner = Counting()
    planner = HoldingPlanner(inner)
    assert planner.name == "counting"  # every other attribute is the wrapped planner's
    planner.plan(_observation([[10.0, 10.0]], step=0, holding=False))
    assert inner.calls == 1
    plan = planner.plan(_observation([[10.0, 10.1]], step=1, velocities=[[0.0, 0.2]]))
    assert inner.calls == 1 and plan.message == "hold" and plan.feasible
    assert plan.levels.tolist() == [0]  # moved exactly as flown: no wind, hover


def test_a_hold_that_would_break_a_constraint_is_left_to_the_planner() -> None:
    inner = Counting()
    planner = HoldingPlanner(inner)
    # an obstacle moving onto the hovering UAV: hover would break the clearance
    plan = planner.plan(_observation([[10.0, 10.0]], obstacles=[[10.0, 12.5]],
                                     obstacle_velocities=[[0.0, -4.0]]))
    assert inner.calls == 1 and plan.message != "hold"


WINDY = """
name = "windy-hold"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 4.0, center = [10.0, 10.0] }
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 2
spacing = 4.0
center = [20.0, 20.0]
hold = 3.0
[limits]
tau = 0.5
speed_levels = [0.0, 0.25, 0.5, 1.0]
[wind]
velocity = [0.25, 0.0]
[run]
arrival_tolerance = 0.2
"""


def test_a_hold_in_a_steady_wind_holds_within_the_goal() -> None:
    sc = parse_scenario(WINDY)
    result = eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=3))
    assert result.success
    report = hold_report(result)
    (hold,) = report["holds"]
    assert hold["steps"] == 6 and report["ok"]
    assert hold["max_drift"] <= HOLD_DRIFT and hold["max_speed"] <= HOLD_SPEED
    # commanded against the wind: level 1 (0.25 m/s) at heading π for every UAV
    steps = np.flatnonzero(result.holding)
    assert (result.levels[steps] == 1).all()
    np.testing.assert_allclose(result.headings[steps], np.pi)
    # without wind every UAV hovers through the hold
    calm = dataclasses.replace(sc, wind=None)
    still = eospp.run(calm, "eospp", seed=0, budget=eospp.Budget(generations=3))
    assert (still.levels[np.flatnonzero(still.holding)] == 0).all()


BRAKING = """
name = "braking-hold"
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0]]
[swarm]
start = { kind = "grid", rows = 3, cols = 3, spacing = 4.0, center = [15.0, 15.0] }
[[swarm.waypoints]]
kind = "circle"
radius = 10.0
center = [35.0, 35.0]
hold = 2.0
[[swarm.waypoints]]
kind = "grid"
rows = 3
cols = 3
spacing = 4.0
center = [20.0, 40.0]
hold = 2.0
[dynamics]
max_acceleration = 1.5
"""


def test_under_acceleration_limits_a_hold_begins_at_rest_and_holds_within_the_goal() -> None:
    result = eospp.run(parse_scenario(BRAKING), "eospp", seed=0,
                       budget=eospp.Budget(generations=3))
    assert result.success
    report = hold_report(result)
    assert [h["leg"] for h in report["holds"]] == [0, 1] and report["ok"], report
    for h in report["holds"]:
        assert h["max_drift"] <= HOLD_DRIFT and h["max_speed"] <= HOLD_SPEED
        first = round(h["t_start"] / result.tau)  # the step before moved no faster either
        step = np.linalg.norm(result.positions[first] - result.positions[first - 1], axis=1)
        assert step.max() / result.tau <= HOLD_SPEED


def test_settling_brakes_onto_the_target_and_leaves_the_far_uavs_to_the_planner() -> None:
    limits = Limits(tau=0.2, speed_levels=(0.0, 0.75, 1.5, 2.0), dynamics=Dynamics(1.5))
    positions = np.array([[10.0, 10.0], [20.0, 10.0], [30.0, 10.0]])
    obs = Observation(step=0, positions=positions,
                      targets=positions + np.array([[0.0, 0.0], [0.75, 0.0], [20.0, 0.0]]),
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                      limits=limits, bounds=[[0.0, 60.0], [0.0, 60.0]],
                      velocities=np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 0.0]]), settle=True)
    near, levels, headings, _ = settle_controls(obs, None)
    assert near.tolist() == [True, True, False]
    assert levels[0] == 0  # on its target at rest: stays
    # 1.5 m/s with 0.75 m to go (a full stop takes 1.05 m): brakes
    speed = np.asarray(limits.speed_levels)[levels[1]]
    command = speed * np.array([np.cos(headings[1]), np.sin(headings[1])])
    flown = achieved_velocity(obs.velocities[1], command, limits.dynamics, limits.tau)
    assert np.linalg.norm(flown) < 1.3 and flown[0] > 0.0
