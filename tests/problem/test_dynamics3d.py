"""Acceleration limits in 3D (`eospp.problem.dynamics`): the plant map's ellipsoid of
horizontal and vertical limits, the braking check of the 3D step problem flown to a stop,
and a 3D show whose `[show] max_acceleration` sets the limit: it flies with no show limit
broken, and the accelerations read back from its exported files keep the limit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import eospp
from eospp.cli.run import show_limits
from eospp.problem.dynamics import Dynamics, achieved_velocity, braking_change
from eospp.problem.step import StepProblem
from eospp.results.export import POSITION_DECIMALS, export_run, read_csv_dir, show_safety
from eospp.scenario import parse_scenario
from eospp.scenario.model import EXPORT_ROUNDING, show_dynamics

TAU = 0.5  # s

SHOW = """
name = "show-3d-accel"
description = "a 3 x 3 take-off grid, a cube of 9 held 2 s, landing on the homes, 2 m/s²"
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0], [0.0, 40.0]]
[[swarm.waypoints]]
kind = "grid"
rows = 3
cols = 3
spacing = 7.0
center = [30.0, 30.0, 15.0]
hold = 2.0
[show]
max_acceleration = 2.0
landing = "homes"
[show.takeoff]
rows = 3
cols = 3
spacing = 7.0
center = [30.0, 30.0]
altitude = 3.0
[limits]
tau = 1.0
speed_levels = [0.0, 0.1, 0.5, 1.0, 1.9]
d_uav = 3.1
d_obs = 1.0
max_vertical_speed = 1.9
[run]
max_steps = 400
arrival_tolerance = 0.1
collision_distance = 1.0
"""


def test_the_exports_rounding_is_the_one_the_show_margin_allows_for() -> None:
    assert EXPORT_ROUNDING == 0.5 * 10.0 ** -POSITION_DECIMALS


def test_a_show_acceleration_limit_binds_the_planner_only_where_the_levels_could_break_it(
        ) -> None:
    sc = parse_scenario(SHOW)
    dyn = sc.limits.dynamics
    assert dyn is not None and 1.99 < dyn.max_acceleration < 2.0  # 2 x 1.9 / 1 s > 2
    loose = parse_scenario(SHOW.replace("max_acceleration = 2.0", "max_acceleration = 4.0"))
    assert loose.limits.dynamics is None  # 3.8 m/s² at most: the limit holds by itself
    assert show_dynamics(None, sc.limits) is None


def test_the_max_acceleration_flag_moves_the_limit_it_set_and_not_a_dynamics_table(
        ) -> None:
    import argparse

    from eospp.cli.run import _SHOW_FLAGS, _show_from_args

    def flag(sc, value: float):
        args = argparse.Namespace(**{**dict.fromkeys(_SHOW_FLAGS), "max_acceleration": value})
        return _show_from_args(sc, args).limits.dynamics

    sc = parse_scenario(SHOW)
    assert flag(sc, 4.0) is None  # 3.8 m/s² at most: no longer binds
    assert 2.9 < flag(sc, 3.0).max_acceleration < 3.0
    own = parse_scenario(SHOW + "[dynamics]\nmax_acceleration = 1.0\n")
    assert own.limits.dynamics == Dynamics(1.0)
    assert flag(own, 3.0) == Dynamics(1.0)  # the file's [dynamics] stands


@pytest.mark.parametrize("planner", ["eospp", "eospp:fast"])
def test_a_3d_show_at_2_m_s2_flies_within_every_show_limit_and_exports_within_it(
        planner: str, tmp_path: Path) -> None:
    sc = parse_scenario(SHOW)
    result = eospp.run(sc, planner, seed=0, budget=eospp.Budget(generations=2))
    assert result.success and result.dimension == 3
    report = show_safety(result, show_limits(sc))
    assert report["ok"], report["failures"]
    assert all(c["violations"] == 0 for c in report["checks"].values())
    assert 1.0 < report["checks"]["max_acceleration"]["value"] <= 2.0  # it binds
    export_run(result, tmp_path, "csv")
    back = read_csv_dir(tmp_path / "csv")
    xyz = back.positions  # (K, N, 3) m, as written (0.1 mm)
    vel = np.diff(xyz, axis=0) / sc.limits.tau
    rest = np.zeros((1, *vel.shape[1:]))
    acc = np.linalg.norm(np.diff(np.concatenate([rest, vel, rest]), axis=0), axis=2) \
        / sc.limits.tau
    assert acc.max() <= 2.0


def twenty_drone_show(max_acceleration: float):
    """show-1000-3d at 20 drones (a 4 x 5 home grid, the sphere, a 2 x 2 x 5 block, a
    4 x 5 carpet, the landing on the homes; benchmarks/dynamics3d_show.py flies it too), its [show]
    max_acceleration set with the limit it implies."""
    import dataclasses

    from eospp.scenario import Formation, Takeoff, builtin_scenario

    full = builtin_scenario("show-1000-3d")
    sphere, block, carpet = full.waypoints
    show = dataclasses.replace(full.show, max_acceleration=max_acceleration, takeoff=Takeoff(
        rows=4, cols=5, spacing=7.0, center=(150.0, 150.0), altitude=3.0))
    return dataclasses.replace(
        full, show=show, start=Formation(kind="grid"),
        waypoints=(sphere,
                   dataclasses.replace(block, formation=dataclasses.replace(
                       block.formation, rows=2, cols=2, layers=5)),
                   dataclasses.replace(carpet, formation=dataclasses.replace(
                       carpet.formation, rows=4, cols=5))),
        limits=dataclasses.replace(full.limits, dynamics=show_dynamics(show, full.limits)))


@pytest.mark.parametrize("planner", ["eospp", "eospp:fast"])
def test_a_calm_3d_show_under_a_limit_that_barely_binds_flies_nearly_as_fast_as_without(
        planner: str) -> None:
    """At 2 m/s² (τ = 1 s: the velocity may change by 2 m/s a step, the top level is
    1.9 m/s) both presets solve a calm 3D step by the coevolution, judged by the braking
    check: 178 and 181 steps against 174 and 177 without a limit (the joint ES took 193
    and 224), with no show limit broken."""
    limited, free = twenty_drone_show(2.0), twenty_drone_show(4.0)
    assert limited.limits.dynamics is not None and free.limits.dynamics is None
    slow, fast = (eospp.run(sc, planner, seed=0, budget=eospp.Budget(generations=2))
                  for sc in (limited, free))
    assert slow.success and fast.success
    assert slow.steps <= 1.05 * fast.steps, (slow.steps, fast.steps)
    report = show_safety(slow, show_limits(limited))
    assert report["ok"], report["failures"]
    assert all(c["violations"] == 0 for c in report["checks"].values())
    assert 1.9 < report["checks"]["max_acceleration"]["value"] <= 2.0


# --- the plant map and the braking check in 3D ------------------------------------------

_vec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(current=_vec, command=_vec, accel=st.floats(0.05, 5.0),
       vertical=st.one_of(st.none(), st.floats(0.05, 5.0)))
def test_the_3d_plant_keeps_the_ellipsoid_and_brakes_straight(current, command, accel,
                                                              vertical) -> None:
    dyn = Dynamics(accel, max_vertical_acceleration=vertical)
    new = achieved_velocity(current, command, dyn, TAU)
    change = new - current
    a, z = dyn.change(TAU), dyn.vertical_change(TAU)
    assert (change[0] ** 2 + change[1] ** 2) / a ** 2 + change[2] ** 2 / z ** 2 \
        <= 1.0 + 1e-9
    assert np.linalg.norm(new) <= max(np.linalg.norm(current), np.linalg.norm(command)) \
        * (1 + 1e-12) + 1e-12
    # a zero command brakes along v at braking_change's rate, or stops it
    brake = achieved_velocity(current, np.zeros(3), dyn, TAU)
    speed = float(np.linalg.norm(current))
    rate = float(braking_change(current, dyn, TAU))
    want = current * max(speed - rate, 0.0) / speed if speed > 0 else current
    np.testing.assert_allclose(brake, want, rtol=1e-9, atol=1e-12)


def test_a_3d_candidate_clear_for_the_step_but_not_for_the_stop_is_infeasible() -> None:
    """Sinking at 2 m/s towards the floor 2 m below (τ = 0.5 s, 1 m/s²): the step ends 1 m
    above it but the stop 0.5 m below it; braking (hover) ends 1.25 m above it and stops
    0.5 m above it: feasible. With a 0.5 m/s² vertical limit even braking stops 1.5 m
    below the floor: the limit the problem flies straight down is the vertical one."""
    def verdict(vertical: float | None):
        dyn = Dynamics(1.0, max_vertical_acceleration=vertical)
        problem = StepProblem.build(
            [[5.0, 5.0, 2.0]], [[5.0, 5.0, 0.0]], speed_levels=np.array([0.0, 2.0]),
            tau=TAU, d_uav=1.0, bounds=[[0.0, 10.0], [0.0, 10.0], [0.0, 10.0]],
            velocities=[[0.0, 0.0, -2.0]], dynamics=dyn)
        down = -0.5 * math.pi
        return problem.evaluate(np.array([[1], [0]]), np.zeros((2, 1)),
                                np.array([[down], [down]])).feasible

    assert verdict(None).tolist() == [False, True]
    assert verdict(0.5).tolist() == [False, False]


def _flown_to_a_stop(problem: StepProblem, levels, headings, elevations):
    """The positions (K, N, 3) the plant flies: the step, then braking until at rest."""
    dyn, tau = problem.dynamics, problem.tau
    v = problem.achieved_velocities(levels[None], headings[None], elevations[None])[0]
    points = [problem.positions, problem.positions + tau * v]
    while np.linalg.norm(v, axis=1).max() > 0.0:
        v = achieved_velocity(v, np.zeros(3), dyn, tau)
        points.append(points[-1] + tau * v)
    return np.array(points)


def _closest(a0, a1, b0, b1) -> float:
    """m: closest approach of two points flying straight from a0 to a1 and b0 to b1."""
    r, d = a0 - b0, (a1 - a0) - (b1 - b0)
    t = min(max(-(r @ d) / max(d @ d, 1e-300), 0.0), 1.0)
    return float(np.linalg.norm(r + t * d))


@settings(max_examples=60, derandomize=True, database=None, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), accel=st.floats(0.3, 3.0),
       vertical=st.one_of(st.none(), st.floats(0.3, 3.0)))
def test_a_feasible_3d_step_under_limits_can_brake_to_a_stop_keeping_every_margin(
        seed: int, accel: float, vertical: float | None) -> None:
    """Random 3 to 5 UAVs in motion near a sphere, the floor and the ceiling: every
    candidate the 3D step problem finds feasible, flown through the plant and then braked
    to a stop step by step, keeps d_uav between every pair, the sphere's clearance and the
    workspace (the braking guarantee of docs/dynamics.md, in 3D)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 6))
    positions = rng.uniform([0.0, 0.0, 0.5], [12.0, 12.0, 5.5], size=(n, 3))
    dyn = Dynamics(accel, max_vertical_acceleration=vertical)
    problem = StepProblem.build(
        positions, rng.uniform(0.0, 12.0, size=(n, 3)), speed_levels=np.array([0, 0.5, 1, 2]),
        tau=TAU, d_uav=1.0, bounds=[[-1.0, 13.0], [-1.0, 13.0], [0.0, 6.0]],
        obstacle_centers=[[6.0, 6.0, 3.0]], obstacle_radii=[1.0], obstacle_clearance=0.5,
        velocities=rng.normal(size=(n, 3)) * 0.8, dynamics=dyn)
    p = 64
    levels = rng.integers(0, 4, size=(p, n))
    headings = rng.uniform(0.0, 2 * math.pi, size=(p, n))
    elevations = rng.uniform(-0.6 * math.pi, 0.6 * math.pi, size=(p, n))
    verdict = problem.evaluate(levels, headings, elevations)
    for c in np.flatnonzero(verdict.feasible):
        path = _flown_to_a_stop(problem, levels[c], headings[c], elevations[c])
        assert np.all(path >= problem.bounds[:, 0] - 1e-9)
        assert np.all(path <= problem.bounds[:, 1] + 1e-9)
        for k in range(len(path) - 1):
            for i in range(n):
                gap = _closest(path[k, i], path[k + 1, i], problem.obstacle_centers[0],
                               problem.obstacle_centers[0])
                assert gap >= 1.5 - 1e-9
                for j in range(i + 1, n):
                    assert _closest(path[k, i], path[k + 1, i], path[k, j],
                                    path[k + 1, j]) >= 1.0 - 1e-9
