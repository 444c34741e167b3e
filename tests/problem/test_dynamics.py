"""Acceleration limits, plants and show sequences (issue 13).

- the plant map the world executes and the one the planner predicts with are one map:
  the world's flown displacement equals the planner's predicted one, bit for bit;
- the velocity change of a step never exceeds a·τ, the turn ω·τ, the speed the levels';
- braking (hover command) decelerates at a·τ per step along the velocity, and the stopping
  distance is what the map flies;
- with limits so large that they never bind, the numpy path scores candidates as the
  compiled eq. (1) path does;
- the acceleration-aware lower bound is the plant's fastest profile;
- show sequences re-assign at each transition and are measured per leg;
- the reader rejects a bad [dynamics], [plant] or [[swarm.waypoints]] with one line naming
  the field; old run records still load.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.eospp import EOSPPPlanner
from eospp.planners.hold import HOLD_SPEED
from eospp.planners.settings import PlannerSettings
from eospp.problem.dynamics import (
    Dynamics,
    achieved_velocity,
    braking_change,
    braking_steps,
    min_steps,
    stopping_distance,
)
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics, leg_metrics, lower_bounds
from eospp.scenario import ScenarioError, builtin_scenario, parse_scenario
from eospp.world.loop import World, run
from eospp.world.plants import KinematicPlant

TAU = 0.2
LEVELS = np.array([0.0, 0.75, 1.5, 2.0])

vectors = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))


# --- the plant map -------------------------------------------------------------------------


@given(current=vectors, commanded=vectors, accel=st.floats(0.1, 5.0),
       turn=st.one_of(st.none(), st.floats(5.0, 720.0)))
@settings(max_examples=300, deadline=None, derandomize=True, database=None)
def test_the_velocity_change_never_exceeds_a_tau(current, commanded, accel, turn) -> None:
    dyn = Dynamics(max_acceleration=accel, max_turn_rate=turn)
    v, c = np.array(current), np.array(commanded)
    new = achieved_velocity(v, c, dyn, TAU)
    assert np.linalg.norm(new - v) <= accel * TAU * (1.0 + 1e-12) + 1e-15
    assert np.linalg.norm(new) <= max(np.linalg.norm(v), np.linalg.norm(c)) * (1 + 1e-12) + 1e-15
    if turn is not None and np.linalg.norm(v) > 1e-9 and np.linalg.norm(new) > 1e-9:
        cos = np.dot(v, new) / (np.linalg.norm(v) * np.linalg.norm(new))
        assert math.acos(min(max(cos, -1.0), 1.0)) <= math.radians(turn) * TAU + 1e-9
    if np.linalg.norm(c - v) <= accel * TAU and turn is None:
        assert np.allclose(new, c, atol=1e-12)  # a reachable command is flown as it is


def test_without_dynamics_the_command_is_flown_as_it_is() -> None:
    c = np.array([[1.0, -2.0], [0.3, 0.4]])
    assert np.array_equal(achieved_velocity(np.zeros((2, 2)), c, None, TAU), c)


def test_hover_brakes_at_a_tau_per_step_along_the_velocity() -> None:
    dyn = Dynamics(1.0, max_turn_rate=30.0)
    v = np.array([1.2, 1.6])  # 2 m/s
    speeds, flown = [], 0.0
    while np.linalg.norm(v) > 0.0:
        v2 = achieved_velocity(v, np.zeros(2), dyn, TAU)
        assert abs(v[0] * v2[1] - v[1] * v2[0]) < 1e-12 and np.dot(v, v2) >= 0.0  # no turn
        v = v2
        speeds.append(float(np.linalg.norm(v)))
        flown += TAU * speeds[-1]
    assert speeds == pytest.approx([1.8, 1.6, 1.4, 1.2, 1.0, 0.8, 0.6, 0.4, 0.2, 0.0])
    assert len(speeds) == braking_steps(2.0, dyn, TAU)
    assert float(stopping_distance(2.0, dyn, TAU)) == pytest.approx(flown)
    assert flown <= 2.0**2 / (2 * 1.0)


def _world_with(scenario_text: str) -> tuple[World, EOSPPPlanner]:
    sc = parse_scenario(scenario_text)
    world = World(sc.instantiate(np.random.default_rng(0)))
    planner = EOSPPPlanner(sc.planner, Budget(generations=3), np.random.default_rng(1))
    return world, planner


SMALL = """
[workspace]
bounds = [[0.0, 30.0], [0.0, 30.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 2.0, center = [10.0, 10.0] }
target = { kind = "grid", rows = 2, cols = 2, spacing = 3.0, center = [20.0, 18.0] }
[[obstacles]]
center = [15.0, 14.0]
radius = 1.0
[dynamics]
max_acceleration = 1.0
max_turn_rate = 60.0
"""


def test_world_and_planner_share_one_plant_map() -> None:
    """What the world flies for a plan is exactly what the planner's problem predicted,
    step after step (the velocity state carried over through the observation)."""
    world, planner = _world_with(SMALL)
    for _ in range(15):
        obs = world.observe()
        plan = planner.plan(obs)
        problem = planner.problem(obs)
        dx, dy = problem.displacements(plan.levels[None, :], plan.headings[None, :])
        predicted = problem.achieved_velocities(plan.levels[None, :], plan.headings[None, :])
        before = world.positions.copy()
        world.step(plan)
        assert np.array_equal(world.positions, before + np.column_stack([dx[0], dy[0]]))
        assert np.array_equal(world.observe().velocities, predicted[0])
    assert np.linalg.norm(world.flown, axis=1).max() > 0.5  # it did get going


def test_the_world_limits_any_planner_s_commands() -> None:
    """A plan that asks for an impossible jump is flown at a·τ of change."""
    from eospp.observation import Plan

    world, _ = _world_with(SMALL)
    n = len(world.positions)
    plan = Plan(levels=np.full(n, 3), headings=np.zeros(n), speeds=np.full(n, 2.0),
                feasible=True)
    world.step(plan)
    assert np.allclose(np.linalg.norm(world.flown, axis=1), 0.2)
    assert np.allclose(world.flown[:, 1], 0.0)


def test_never_binding_limits_score_as_the_compiled_eq1_path() -> None:
    """Limits that never bind (a = 1e9) from rest: the same mean distances, penalties and
    violations as the compiled path (static obstacles; braking is then instantaneous)."""
    rng = np.random.default_rng(3)
    pos = np.array([[5.0, 5.0], [7.0, 5.0], [5.0, 7.0], [9.0, 9.0]])
    kw = dict(speed_levels=LEVELS, tau=TAU, d_uav=1.5, bounds=[[0.0, 12.0], [0.0, 12.0]],
              obstacle_centers=[[9.5, 5.5], [2.5, 9.5]], obstacle_radii=[0.5, 0.5])
    plain = StepProblem.build(pos, pos + 3.0, **kw)
    limited = StepProblem.build(pos, pos + 3.0, dynamics=Dynamics(1e9), **kw)
    levels = rng.integers(0, 4, size=(200, 4))
    headings = rng.uniform(0.0, 2 * math.pi, size=(200, 4))
    a, b = plain.evaluate(levels, headings), limited.evaluate(levels, headings)
    assert b.mean_distance == pytest.approx(a.mean_distance, abs=1e-12)
    assert b.log_fitness == pytest.approx(a.log_fitness, abs=1e-12)
    assert b.violation == pytest.approx(a.violation, abs=1e-5)  # BRAKING_MARGIN per term
    assert (b.feasible == a.feasible).mean() > 0.97 and not a.feasible.all()
    assert a.feasible.any()


def test_a_candidate_is_infeasible_when_its_braking_would_breach_a_margin() -> None:
    """Flying at 2 m/s straight at an obstacle whose margin begins 2 m ahead: at full speed
    the step ends at 0.4 m and the stop at 2.2 m, inside it, though the step itself is
    clear; hover (brake) ends at 0.36 m and stops at 1.8 m: feasible."""
    dyn = Dynamics(1.0)
    problem = StepProblem.build([[0.0, 0.0]], [[10.0, 0.0]], speed_levels=LEVELS, tau=TAU,
                                d_uav=1.5, bounds=[[-20.0, 20.0], [-20.0, 20.0]],
                                obstacle_centers=[[4.0, 0.0]], obstacle_radii=[1.0],
                                obstacle_clearance=1.0, velocities=[[2.0, 0.0]], dynamics=dyn)
    e = problem.evaluate(np.array([[3], [0]]), np.array([[0.0], [0.0]]))
    assert not e.feasible[0] and e.feasible[1]


def _stepped_braking(velocity, dyn, rel, shift, first, second, near, endpoint):
    """The braking manoeuvre as the plant flies it, step by step (the map with a zero
    command until the swarm stands still), and each term's closest approach over the
    planning step and over the braking steps: the reference for the closed form.
    velocity (P, N, D); rel, shift (D, K) the terms' relative starts and obstacle shifts."""
    dim = velocity.shape[-1]
    moves = [TAU * velocity]
    v = velocity
    while np.linalg.norm(v, axis=-1).max(initial=0.0) > 0.0:
        v = achieved_velocity(v, np.zeros(dim), dyn, TAU)
        moves.append(TAU * v)
    kp = len(first)
    terms = rel.shape[1]
    step = np.empty((len(velocity), terms))
    brake = np.full((len(velocity), terms), np.inf)
    for p in range(len(velocity)):
        for k in range(terms):
            x = rel[:, k]
            for s, move in enumerate(moves):
                d = (move[p, first[k]] - move[p, second[k]] if k < kp
                     else move[p, near[k - kp]]) - shift[:, k]
                if endpoint:
                    dist = float(np.linalg.norm(x + d))
                else:
                    t = min(max(-(x @ d) / max(d @ d, 1e-300), 0.0), 1.0)
                    dist = float(np.linalg.norm(x + t * d))
                if s == 0:
                    step[p, k] = dist
                else:
                    brake[p, k] = min(brake[p, k], dist)
                x = x + d
    return step, brake


@pytest.mark.parametrize("endpoint", [False, True], ids=["swept", "endpoint"])
@pytest.mark.parametrize("accel, vertical, dim", [(0.01, None, 2), (0.3, None, 2),
                                                  (2.0, None, 2), (0.3, None, 3),
                                                  (0.3, 0.1, 3), (2.0, 3.0, 3)],
                         ids=["2d-0.01", "2d-0.3", "2d-2", "3d-ball", "3d-flat", "3d-tall"])
def test_the_closed_form_braking_check_is_the_plant_stepped_to_a_stop(accel, vertical, dim,
                                                                      endpoint) -> None:
    """`kernels.braking_approach` (closed form, bisected) against the plant map stepped to
    a stop: the same closest approach below the cap (to rounding), the cap above it; with
    0.01 m/s² a stop from 1.5 m/s is 750 braking steps. In 3D each UAV brakes at its own
    rate (the acceleration ellipsoid's radius along its velocity, `braking_change`)."""
    from eospp import kernels

    rng = np.random.default_rng(int(accel * 100) + endpoint + 7 * dim
                                + int(10 * (vertical or 0)))
    dyn = Dynamics(accel, max_vertical_acceleration=vertical)
    checked = 0
    for _ in range(12):
        n, p, m = int(rng.integers(2, 6)), int(rng.integers(1, 4)), int(rng.integers(0, 3))
        velocity = rng.normal(size=(p, n, dim)) * rng.uniform(0.2, 1.0)
        velocity[:, 0] *= rng.random() < 0.7  # sometimes a UAV at rest
        first, second = (a.astype(np.intp) for a in np.triu_indices(n, k=1))
        near = rng.integers(0, n, m).astype(np.intp)
        terms = len(first) + m
        rel = rng.normal(size=(dim, terms)) * rng.uniform(0.1, 15.0)
        moving = rng.normal(size=(dim, m)) * 0.1 * (rng.random(m) < 0.5)
        shift = np.concatenate([np.zeros((dim, len(first))), moving], axis=1)
        cap = rng.uniform(0.5, 20.0, terms)
        step, brake = np.empty((p, terms)), np.empty((p, terms))
        change = braking_change(velocity, dyn, TAU)
        steps = braking_steps(float((np.linalg.norm(velocity, axis=-1) / change).max()), dyn,
                              TAU, 1.0)
        zeros = [np.zeros(terms)] * (3 - dim)
        kernels.braking_approach(np.ascontiguousarray(TAU * velocity), velocity, TAU,
                                 np.ascontiguousarray(change), steps,
                                 *[np.ascontiguousarray(r) for r in rel], *zeros,
                                 *[np.ascontiguousarray(s) for s in shift], *zeros,
                                 first, second, near, endpoint, cap, step, brake)
        want_step, want_brake = _stepped_braking(velocity, dyn, rel, shift, first, second,
                                                 near, endpoint)
        assert step == pytest.approx(want_step, rel=1e-12, abs=1e-12)
        assert brake == pytest.approx(np.minimum(want_brake, cap), rel=1e-10, abs=1e-10)
        checked += int((want_brake < cap).sum())
    assert checked > 10  # terms whose minimum lies below the cap were compared exactly


# --- lower bounds --------------------------------------------------------------------------


@pytest.mark.parametrize("accel", [0.5, 1.0, 1.5, 2.0, 7.0])
@pytest.mark.parametrize("distance", [0.0, 0.1, 1.0, 5.0, 24.75, 80.0])
def test_min_steps_is_the_plant_s_fastest_profile(accel, distance) -> None:
    dyn = Dynamics(accel)
    v, flown, k = np.zeros(2), 0.0, 0
    while flown < distance - 1e-9:
        v = achieved_velocity(v, np.array([2.0, 0.0]), dyn, TAU)
        flown += TAU * float(v[0])
        k += 1
    assert min_steps(distance, 2.0, dyn, TAU) == k
    assert min_steps(distance, 2.0, None, TAU) == math.ceil(distance / 0.4 - 1e-9)


@pytest.mark.parametrize("accel", [0.001, 0.01, 0.05])
def test_min_steps_in_closed_form_is_the_stepped_profile_at_small_accelerations(accel
                                                                                ) -> None:
    dyn = Dynamics(accel)
    for distance in (0.3, 24.75, 200.0, 2_000.0):
        v, flown, k = 0.0, 0.0, 0
        while flown < distance - 1e-9:
            v = min(v + accel * TAU, 2.0)
            flown += TAU * v
            k += 1
        assert min_steps(distance, 2.0, dyn, TAU) == k


def test_min_steps_ends_for_an_acceleration_that_never_reaches_top_speed() -> None:
    """The stepped ramp took speed / (a τ) iterations: 1e101 at 1e-100 m/s² (a run's
    metrics never came, and with them the record after a SIGTERM)."""
    for accel in (1e-100, 1e-300):
        k = min_steps(1e9, 2.0, Dynamics(accel), TAU)
        assert k > 1e50  # sqrt(2 d / (a τ²)) steps of the ramp


def test_the_lower_bound_of_an_accel_run_accounts_for_acceleration() -> None:
    sc = builtin_scenario("accel-obstacle")
    r = run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=2)), "eospp",
            seed=0, budget=Budget(generations=1))
    assert r.max_acceleration == 1.0
    # the centre UAV flies 25 m to the circle: 24.75 m to within the tolerance
    assert lower_bounds(r)[0] == min_steps(24.75, 2.0, Dynamics(1.0), TAU) == 67
    assert lower_bounds(dataclasses.replace(r, max_acceleration=None))[0] == 62


# --- built-ins and the closed loop ---------------------------------------------------------


@pytest.mark.parametrize("name", ["accel-obstacle", "accel-wind"])
def test_acceleration_builtins_succeed_safely(name) -> None:
    r = run(builtin_scenario(name), "eospp", seed=1, budget=Budget(generations=15))
    m = compute_metrics(r)
    assert r.success and m.safety_violations == 0, (r.outcome, m)
    flown = np.diff(r.positions, axis=0) / r.tau - r.wind[:, None, :]
    change = np.linalg.norm(np.diff(np.vstack([np.zeros((1, 9, 2)), flown]), axis=0), axis=2)
    assert change.max() <= builtin_scenario(name).limits.dynamics.max_acceleration * TAU + 1e-9


def test_show_sequence_builtin_is_a_100_uav_four_formation_show() -> None:
    sc = builtin_scenario("show-sequence")
    assert sc.size == 100 and len(sc.waypoints) == 3 and sc.limits.dynamics is not None
    legs = sc.leg_positions()
    assert np.array_equal(legs[-1], sc.start_positions())  # back to the grid


OUT_TO_A_LINE = """
[workspace]
bounds = [[0.0, 30.0], [0.0, 30.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 2.0, center = [10.0, 10.0] }
[dynamics]
max_acceleration = 2.0
[[swarm.waypoints]]
kind = "line"
spacing = 3.0
center = [15.0, 12.0]
hold = 1.0
"""
SEQUENCE = OUT_TO_A_LINE + """
[[swarm.waypoints]]
kind = "circle"
radius = 3.0
center = [10.0, 16.0]
"""


def test_a_two_leg_sequence_reassigns_and_is_measured_per_leg() -> None:
    sc = parse_scenario(SEQUENCE)
    r = run(sc, "eospp", seed=0, budget=Budget(generations=15))
    assert r.success, r.outcome
    assert r.target_points.shape == (8, 2)
    legs = r.legs()
    assert legs[0] == 0 and legs[-1] == 1 and np.all(np.diff(legs) >= 0)
    switch = int(np.argmax(legs == 1))
    assert set(r.assignment[switch].tolist()) == {0, 1, 2, 3}
    assert set(r.assignment[switch + 1].tolist()) == {4, 5, 6, 7}  # leg 2's rows, afresh
    per_leg = leg_metrics(r)
    assert [m["leg"] for m in per_leg] == [0, 1]
    # held 1 s = 5 steps, from rest: under [dynamics] the hold begins once the swarm,
    # on its points, has stopped (planners.hold), a few steps after the arrival
    held = np.flatnonzero(r.holding & (legs == 0))
    assert len(held) == 5 and held[-1] == switch - 1
    assert per_leg[0]["steps"] >= per_leg[0]["arrival_steps"] + 5
    stopped = np.linalg.norm(r.positions[held[0]] - r.positions[held[0] - 1], axis=1)
    assert stopped.max() / r.tau <= HOLD_SPEED
    assert per_leg[1]["steps"] == per_leg[1]["arrival_steps"]  # the run ends on arrival
    total = compute_metrics(r)
    assert total.steps == sum(m["steps"] for m in per_leg)
    assert total.lower_bound_steps == sum(m["lower_bound_steps"] for m in per_leg)
    final = r.target_points[r.assignment[-1]]
    assert np.linalg.norm(r.positions[-1] - final, axis=1).max() <= 0.25
    assert total.makespan_lower_bound <= total.steps


HOME = OUT_TO_A_LINE + """
[[swarm.waypoints]]
kind = "grid"
rows = 2
cols = 2
spacing = 2.0
center = [10.0, 10.0]
"""


def test_the_makespan_bound_of_a_show_that_returns_home_adds_up_its_legs() -> None:
    # Out to a line and back to the start grid: taken over every leg's points at once, each
    # UAV's start is a point of the last leg and the bound read 0.
    r = run(parse_scenario(HOME), "eospp", seed=0, budget=Budget(generations=15))
    m = compute_metrics(r)
    assert r.success, r.outcome
    assert r.target_points.shape == (8, 2)
    out = leg_metrics(r)[0]["lower_bound_steps"]  # the way out, on the planner's assignment
    assert 2 * (out - 2) <= m.makespan_lower_bound <= m.steps


def test_a_show_sequence_exports_and_reads_back_to_a_millimetre(tmp_path) -> None:
    from eospp.results.export import export_run, read_csv_dir

    r = run(parse_scenario(SEQUENCE), "eospp", seed=0, budget=Budget(generations=10))
    export_run(r, tmp_path, ("csv", "skyc"))
    back = read_csv_dir(tmp_path / "csv")
    assert back.positions.shape == (r.steps + 1, 4, 3)
    assert np.abs(back.positions[:, :, :2] - r.positions).max() < 1e-3


# --- observation, reader, record -----------------------------------------------------------


def test_observation_velocities_default_to_zero_and_are_validated() -> None:
    kw = dict(step=0, positions=[[1.0, 1.0], [4.0, 1.0]], targets=[[2.0, 2.0], [5.0, 2.0]],
              obstacle_centers=[], obstacle_radii=[], obstacle_velocities=[],
              obstacle_clearance=[], limits=Limits(), bounds=[[0.0, 9.0], [0.0, 9.0]])
    assert np.array_equal(Observation(**kw).velocities, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="velocities: must have shape"):
        Observation(**kw, velocities=[[0.0, 0.0]])
    with pytest.raises(ValueError, match="velocities: must be finite"):
        Observation(**kw, velocities=[[np.nan, 0.0], [0.0, 0.0]])


BASE = """
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 2.0, center = [30.0, 30.0] }
"""


@pytest.mark.parametrize("extra, field", [
    ("[dynamics]\nmax_turn_rate = 90.0\n", "dynamics.max_acceleration: missing"),
    ("[dynamics]\nmax_acceleration = 0.0\n", "dynamics.max_acceleration: must be > 0"),
    ("[dynamics]\nmax_acceleration = -1.0\n", "dynamics.max_acceleration"),
    ("[dynamics]\nmax_acceleration = 1.0\nmax_turn_rate = nan\n", "dynamics.max_turn_rate"),
    ("[dynamics]\nmax_acceleration = 1.0\njerk = 3.0\n", "dynamics.jerk: unknown key"),
    ("[dynamics]\nmax_acceleration = \"fast\"\n", "dynamics.max_acceleration: must be a "),
    ("[plant]\nkind = \"jet\"\n", "plant.kind: must be one of"),
    ("[plant]\naltitude = -3.0\n", "plant.altitude: must be > 0"),
    ("[plant]\nseparation_margin = -0.1\n", "plant.separation_margin: must be >= 0"),
    ("[plant]\nkind = \"pyflyt\"\nwings = 2\n", "plant.wings: unknown key"),
    ("[[swarm.waypoints]]\nkind = \"circle\"\nradius = 5.0\nhold = -1.0\n",
     "swarm.waypoints[0].hold: must be >= 0"),
    ("[[swarm.waypoints]]\nkind = \"blob\"\n", "swarm.waypoints[0].kind: must be one of"),
    ("[[swarm.waypoints]]\nkind = \"circle\"\nradius = 5.0\nspin = 1\n",
     "swarm.waypoints[0].spin: unknown key"),
    ("[[swarm.waypoints]]\nkind = \"points\"\npoints = [[1.0, 1.0]]\n",
     "swarm.waypoints[0]: has 1 points but swarm.start has 4"),
    ("[[swarm.waypoints]]\nkind = \"circle\"\nradius = 500.0\n",
     "swarm.waypoints[0]: point 0"),
    ("[[swarm.waypoints]]\nkind = \"circle\"\nradius = 0.5\n",
     "swarm.waypoints[0]: points"),
])
def test_reader_rejects_bad_dynamics_plant_and_waypoints(extra, field) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(BASE + extra)
    assert field in str(info.value) and "\n" not in str(info.value)


def test_target_and_waypoints_together_are_refused() -> None:
    text = BASE.replace("[swarm]\n", "[swarm]\ntarget = { kind = \"circle\", radius = 5.0 }\n")
    text += "[[swarm.waypoints]]\nkind = \"circle\"\nradius = 6.0\n"
    with pytest.raises(ScenarioError, match=r"swarm\.waypoints: give target or waypoints"):
        parse_scenario(text)


def test_an_old_record_without_the_new_fields_still_loads(tmp_path) -> None:
    from eospp.results.storage import load_result, load_trajectory, save_trajectory

    r = run(builtin_scenario("calm"), "eospp", seed=0, budget=Budget(generations=1))
    r = dataclasses.replace(r, leg=None)  # as if loaded from an old file and saved again
    save_trajectory(r, tmp_path / "new.npz")
    arrays = load_trajectory(tmp_path / "new.npz")
    old = {k: v for k, v in arrays.items() if k not in (
        "plant", "max_acceleration", "leg", "tracking_error", "separation_shortfall",
        "clearance_shortfall")}
    np.savez(tmp_path / "old.npz", **old)
    back = load_result(tmp_path / "old.npz")
    assert back.plant == "kinematic" and back.max_acceleration is None and back.leg is None
    assert np.array_equal(back.legs(), np.zeros(r.steps, dtype=np.int64))
    assert compute_metrics(back) == compute_metrics(dataclasses.replace(r, leg=r.legs()))


def test_the_kinematic_plant_is_eq2_bit_for_bit() -> None:
    plant = KinematicPlant(Limits())
    pos = np.array([[1.0, 2.0], [3.0, 4.0]])
    cmd = np.array([[0.3, -1.1], [2.0, 0.0]])
    wind = np.array([0.25, 0.5])
    active = np.array([True, False])
    m = plant.step(0, pos, np.zeros((2, 2)), cmd, wind, active)
    moving = np.where(active[:, None], cmd + wind, 0.0)
    assert np.array_equal(m.positions, pos + 0.2 * moving)
    assert np.array_equal(m.velocities, moving) and m.path is None


def test_the_planner_settings_default_is_untouched() -> None:
    # main's default since issue 11 is the guided preset; [dynamics] changes no default
    assert PlannerSettings().preset == "guided" and Limits().dynamics is None
