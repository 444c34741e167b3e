"""Closed-loop runs (small): outcomes, records, eq. (2), lower bounds, collision detection."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

import eospp
from eospp.observation import Observation, Plan
from eospp.results.metrics import compute_metrics, result_summary
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import simulate

GENERATIONS = 40  # counted ES budget per step: deterministic runs
PAPER_BUILTINS = ("calm", "obstacle", "obstacle-blocking", "wind")
SEEDS = (0, 1, 2)

USER_SCENARIO = """
name = "user-4x4-to-circle"
[workspace]
bounds = [[0.0, 80.0], [0.0, 80.0]]
[swarm]
start = { kind = "grid", rows = 4, cols = 4, spacing = 2.0, center = [40.0, 40.0] }
target = { kind = "circle", radius = 20.0, center = [40.0, 40.0] }
[[obstacles]]                 # on the way of the UAVs flying east
center = [50.0, 40.0]
radius = 2.0
[[obstacles]]                 # on the way of the UAVs flying south
center = [40.0, 28.0]
radius = 1.5
[[obstacles]]                 # drifting slowly across the way north-west
center = [32.0, 48.0]
radius = 1.0
velocity = [0.1, 0.05]
[wind]
velocity = [-0.3, 0.2]
onset_step = 15
[[wind.gusts]]
step = 40
velocity = [0.2, -0.4]
[run]
max_steps = 400
"""


@pytest.fixture(scope="module")
def eospp_run():
    """EOSPP run of a built-in by (name, seed), computed once per module."""
    cache: dict[tuple[str, int], eospp.RunResult] = {}

    def get(name: str, seed: int) -> eospp.RunResult:
        if (name, seed) not in cache:
            cache[name, seed] = eospp.run(builtin_scenario(name), "eospp", seed,
                                          budget=eospp.Budget(generations=GENERATIONS))
        return cache[name, seed]

    return get


@pytest.fixture(scope="module")
def user_run() -> eospp.RunResult:
    return eospp.run(parse_scenario(USER_SCENARIO), "eospp", 0,
                     budget=eospp.Budget(generations=GENERATIONS))


def world(scenario: eospp.Scenario, seed: int):
    """The instance `eospp.run` builds for `seed` (its first spawned stream)."""
    world_ss = np.random.SeedSequence(seed).spawn(3)[0]
    return scenario.instantiate(np.random.default_rng(world_ss))


def assigned_targets(result: eospp.RunResult) -> np.ndarray:
    """(T + 1, N, 2) m: each UAV's target, frame by frame (the guided preset may re-assign
    online)."""
    return result.target_points[result.assignment]


def assert_obeys_eq2(result: eospp.RunResult, speed_levels) -> None:
    """positions[t+1] - positions[t] == tau (commanded velocity + wind) for every step."""
    speeds = np.asarray(speed_levels)[result.levels]  # (T, N)
    commanded = speeds[..., None] * np.stack([np.cos(result.headings),
                                              np.sin(result.headings)], axis=-1)
    expected = result.tau * (commanded + result.wind[:, None, :])
    assert np.allclose(np.diff(result.positions, axis=0), expected, rtol=0.0, atol=1e-12)


# ---------------------------------------------------------------- EOSPP on the built-ins


@pytest.mark.parametrize("name", PAPER_BUILTINS)
def test_eospp_reaches_the_target_formation_without_collision(eospp_run, name):
    for seed in SEEDS:
        result = eospp_run(name, seed)
        m = compute_metrics(result)
        assert result.outcome == "success", (name, seed, result.collision)
        assert result.collision == ""
        assert m.min_separation >= 0.5 and m.min_clearance >= 0.0
        # The last recorded positions are all within tolerance of their targets.
        gap = np.linalg.norm(result.positions[-1] - assigned_targets(result)[-1], axis=1)
        assert np.all(gap <= result.arrival_tolerance)
        assert np.all(result.generations == GENERATIONS)
        if name != "wind":  # without unobserved wind, the prediction is the execution
            assert m.safety_violations == 0 and result.feasible.all()


def test_records_have_consistent_shapes(eospp_run):
    result = eospp_run("obstacle", 0)
    t, n = result.steps, 9
    assert result.positions.shape == (t + 1, n, 2)
    assert result.obstacle_centers.shape == (t + 1, 1, 2)
    assert result.assignment.shape == (t + 1, n) and result.active.shape == (t + 1, n)
    assert result.levels.shape == (t, n) and result.headings.shape == (t, n)
    assert result.wind.shape == (t, 2)
    for per_step in (result.sum_distance, result.generations, result.evaluations,
                     result.plan_time, result.feasible, result.min_separation,
                     result.min_clearance):
        assert per_step.shape == (t,)
    assert result.target_points.shape == (n, 2) and result.obstacle_radii.shape == (1,)
    summary = result_summary(result)
    assert {len(v) for v in summary["per_step"].values()} == {t}


def test_recorded_sum_distance_is_the_distance_after_each_step(eospp_run):
    result = eospp_run("calm", 1)
    gaps = np.linalg.norm(result.positions[1:] - assigned_targets(result)[1:], axis=2)
    assert np.allclose(result.sum_distance, gaps.sum(axis=1), rtol=1e-12)
    assert np.all(np.diff(result.sum_distance) < 0.0)  # calm air: steady progress


@pytest.mark.parametrize("name", PAPER_BUILTINS)
def test_executed_motion_obeys_eq2_with_the_scheduled_wind(eospp_run, name):
    scenario = builtin_scenario(name)
    for seed in SEEDS[:2]:
        result = eospp_run(name, seed)
        assert_obeys_eq2(result, scenario.limits.speed_levels)
        inst = world(scenario, seed)
        assert result.wind_onset == inst.wind_onset
        scheduled = np.array([inst.wind_at(t) for t in range(result.steps)])
        assert np.array_equal(result.wind, scheduled)
        if name == "wind":
            onset = result.wind_onset
            assert 5 <= onset <= 30
            assert np.all(result.wind[:onset] == 0.0)
            assert np.all(result.wind[onset:] == [0.25, 0.5])
        else:
            assert np.all(result.wind == 0.0)


def test_a_run_uses_the_world_of_its_seed(eospp_run):
    result = eospp_run("obstacle-blocking", 1)
    assert np.array_equal(result.obstacle_centers[0],
                          world(builtin_scenario("obstacle-blocking"), 1).obstacle_centers)


def test_lower_bounds_for_the_papers_setup(eospp_run):
    result = eospp_run("calm", 0)
    m = compute_metrics(result)
    start, points = result.positions[0], result.target_points
    rows, cols = linear_sum_assignment(cdist(start, points))
    distances = cdist(start, points)[rows, cols]
    assert m.lower_bound_steps == 62  # ceil((25 - 0.25) / 0.4)
    assert m.lower_bound_steps == math.ceil((distances.max() - 0.25) / (2.0 * 0.2))
    assert m.lower_bound_path_length == pytest.approx(distances.sum() - 9 * 0.25, rel=1e-12)


@pytest.mark.parametrize("name", PAPER_BUILTINS)
def test_successful_runs_respect_the_lower_bounds(eospp_run, name):
    for seed in SEEDS:
        result = eospp_run(name, seed)
        m = compute_metrics(result)
        assert m.success
        assert m.steps >= m.lower_bound_steps
        assert m.path_length >= m.lower_bound_path_length
        path = np.linalg.norm(np.diff(result.positions, axis=0), axis=2).sum()
        assert m.path_length == pytest.approx(path, rel=1e-12)
        assert m.flight_time == pytest.approx(m.steps * 0.2)
        assert m.min_separation == result.min_separation.min()


def test_same_seed_and_counted_budget_give_the_same_run():
    s = builtin_scenario("obstacle-blocking")
    short = dataclasses.replace(s, run=dataclasses.replace(s.run, max_steps=12))
    a = eospp.run(short, "eospp", 5, budget=eospp.Budget(generations=10))
    b = eospp.run(short, "eospp", 5, budget=eospp.Budget(generations=10))
    assert a.outcome == b.outcome == "timeout" and a.steps == 12
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.levels, b.levels) and np.array_equal(a.headings, b.headings)
    c = eospp.run(short, "eospp", 6, budget=eospp.Budget(generations=10))
    assert not np.array_equal(a.positions, c.positions)


# ---------------------------------------------------------------- the baseline


@pytest.mark.parametrize("seed", [1, 2])
def test_baseline_collides_with_the_blocking_obstacle(seed):
    result = eospp.run(builtin_scenario("obstacle-blocking"), "baseline", seed,
                       budget=eospp.Budget(generations=100))
    assert result.outcome == "collision"
    assert "obstacle" in result.collision
    assert result.min_clearance[-1] < 0.0  # the last executed step entered the disc
    assert_obeys_eq2(result, builtin_scenario("obstacle-blocking").limits.speed_levels)
    # Held controls: one heading per UAV for the whole flight.
    assert np.all(result.headings == result.headings[0])
    assert result.generations[0] == 100 and np.all(result.generations[1:] == 0)


def test_baseline_marks_the_steps_whose_held_controls_break_a_constraint():
    # The held plan is feasible at t = 0 but flies into the obstacle: the steps before the
    # collision that come inside the clearance are not feasible and must say so.
    result = eospp.run(builtin_scenario("obstacle-blocking"), "baseline", 1,
                       budget=eospp.Budget(generations=60))
    assert result.outcome == "collision"
    assert result.feasible[0] and not result.feasible[-1]
    assert compute_metrics(result).infeasible_steps >= 1


def test_baseline_keeps_flying_the_others_after_a_dropout():
    scenario = parse_scenario("[[faults.dropouts]]\nuav = 3\nstep = 5")
    result = eospp.run(scenario, "baseline", 0, budget=eospp.Budget(generations=20))
    assert result.steps > 5
    assert not result.active[-1, 3] and result.active[-1].sum() == 8
    # The dropped-out UAV hovers; the others keep their held headings.
    assert np.all(result.positions[6:, 3] == result.positions[6, 3])
    assert np.all(result.headings[5:, np.arange(9) != 3] == result.headings[0, np.arange(9) != 3])


@pytest.mark.parametrize("seed", [0, 1])
def test_baseline_does_not_succeed_under_wind(seed):
    result = eospp.run(builtin_scenario("wind"), "baseline", seed,
                       budget=eospp.Budget(generations=100))
    assert result.outcome != "success"
    assert np.all(result.headings == result.headings[0])
    # Levels only ever drop to hover (on arrival), never change otherwise.
    changed = result.levels != result.levels[0]
    assert np.all(result.levels[changed] == 0)


# ---------------------------------------------------------------- a user scenario


def test_user_formation_with_moving_obstacle_and_gusts_succeeds(user_run):
    scenario = parse_scenario(USER_SCENARIO)
    result = user_run
    m = compute_metrics(result)
    assert result.outcome == "success", result.collision
    assert result.positions.shape == (result.steps + 1, 16, 2)
    assert m.min_separation >= 0.5 and m.min_clearance >= 0.0
    assert m.steps >= m.lower_bound_steps and m.path_length >= m.lower_bound_path_length
    gap = np.linalg.norm(result.positions[-1] - assigned_targets(result)[-1], axis=1)
    assert np.all(gap <= 0.25)
    assert_obeys_eq2(result, scenario.limits.speed_levels)
    t = np.arange(result.steps + 1)[:, None]
    assert np.allclose(result.obstacle_centers[:, 2], [32.0, 48.0] + t * 0.2 * np.array(
        [0.1, 0.05]), rtol=0.0, atol=1e-9)
    assert np.allclose(result.obstacle_centers[:, :2], [[50.0, 40.0], [40.0, 28.0]])
    assert np.all(result.wind[:15] == 0.0) and np.all(result.wind[15:40] == [-0.3, 0.2])
    assert np.all(result.wind[40:] == [0.2, -0.4])


# ---------------------------------------------------------------- the simulator itself


class StraightLine:
    """Fly straight at each UAV's target on the speed levels, never overshooting much."""

    name = "straight"

    def plan(self, obs: Observation) -> Plan:
        gap = obs.targets - obs.positions
        dist = np.linalg.norm(gap, axis=1)
        step = np.asarray(obs.limits.speed_levels) * obs.limits.tau  # m per level
        levels = np.argmin(np.abs(dist[:, None] - step[None, :]), axis=1)
        headings = np.mod(np.arctan2(gap[:, 1], gap[:, 0]), 2 * np.pi)
        return Plan(levels=levels, headings=headings,
                    speeds=np.asarray(obs.limits.speed_levels)[levels], feasible=True)


class Fixed:
    """The same controls at every step."""

    name = "fixed"

    def __init__(self, levels, headings, speed_levels):
        self.levels = np.asarray(levels)
        self.headings = np.asarray(headings, dtype=float)
        self.speeds = np.asarray(speed_levels)[self.levels]

    def plan(self, obs: Observation) -> Plan:
        return Plan(levels=self.levels, headings=self.headings, speeds=self.speeds,
                    feasible=True)


def test_straight_line_flight_meets_the_step_lower_bound_exactly():
    s = builtin_scenario("calm")
    result = simulate(s.instantiate(np.random.default_rng(0)), StraightLine())
    m = compute_metrics(result)
    assert result.outcome == "success"
    assert m.steps == m.lower_bound_steps == 62
    assert m.lower_bound_path_length <= m.path_length <= m.lower_bound_path_length + 9 * 0.5
    assert_obeys_eq2(result, s.limits.speed_levels)


def test_timeout_after_max_steps():
    s = builtin_scenario("calm")
    short = dataclasses.replace(s, run=dataclasses.replace(s.run, max_steps=5))
    result = simulate(short.instantiate(np.random.default_rng(0)), StraightLine())
    assert result.outcome == "timeout" and result.steps == 5
    assert result.positions.shape == (6, 9, 2)


def test_uavs_passing_through_each_other_within_a_step_is_a_collision():
    # 1.6 m apart, each moves 1.5 m towards the other: 1.4 m apart at the end of the step,
    # but they met on the way. Only a swept check of the executed motion sees it.
    s = parse_scenario(
        '[swarm]\nstart = { kind = "points", points = [[10.0, 10.0], [11.6, 10.0]] }\n'
        'target = { kind = "points", points = [[30.0, 10.0], [1.0, 10.0]] }\n'
        "[limits]\nspeed_levels = [0.0, 7.5]\n")
    planner = Fixed([1, 1], [0.0, math.pi], s.limits.speed_levels)
    result = simulate(s.instantiate(np.random.default_rng(0)), planner)
    assert result.outcome == "collision" and result.steps == 1
    assert np.linalg.norm(result.positions[1, 0] - result.positions[1, 1]) == pytest.approx(1.4)
    assert result.min_separation[0] == pytest.approx(0.0, abs=1e-12)
    assert "UAVs" in result.collision


def test_flying_through_an_obstacle_within_a_step_is_a_collision():
    s = parse_scenario(
        '[swarm]\nstart = { kind = "points", points = [[10.0, 10.0]] }\n'
        'target = { kind = "points", points = [[40.0, 10.0]] }\n'
        "[limits]\nspeed_levels = [0.0, 20.0]\n"
        "[[obstacles]]\ncenter = [12.0, 10.0]\nradius = 0.5\n")
    result = simulate(s.instantiate(np.random.default_rng(0)), Fixed([1], [0.0], [0.0, 20.0]))
    assert result.outcome == "collision" and result.steps == 1
    assert result.min_clearance[0] == pytest.approx(-0.5)
    assert "obstacle 0" in result.collision


def test_wind_alone_is_executed_but_never_observed():
    s = parse_scenario(
        '[swarm]\nstart = { kind = "points", points = [[10.0, 10.0], [20.0, 10.0]] }\n'
        'target = { kind = "points", points = [[10.0, 40.0], [20.0, 40.0]] }\n'
        "[wind]\nvelocity = [0.5, -0.25]\nonset_step = 2\n[run]\nmax_steps = 4\n")
    seen: list[Observation] = []

    class Hover(Fixed):
        def plan(self, obs):
            seen.append(obs)
            return super().plan(obs)

    result = simulate(s.instantiate(np.random.default_rng(0)),
                      Hover([0, 0], [0.0, 0.0], s.limits.speed_levels))
    expected = np.array([[0, 0], [0, 0], [0, 0], [0.1, -0.05], [0.2, -0.1]])  # from step 2
    assert np.allclose(result.positions[:, 0] - [10.0, 10.0], expected, atol=1e-12)
    assert not any("wind" in f.name for f in dataclasses.fields(Observation))
    assert np.allclose(seen[3].positions, result.positions[3])  # observes where wind put it
