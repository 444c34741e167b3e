"""Mixed swarms fly in 2D (issue 12): per-UAV speed levels and radii in the planner's
problem and the world's checks, assignment and lower bounds by time, refusals in one line."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Plan, required_separation
from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable
from eospp.problem.assignment import assign, travel_times
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics, lower_bounds, violations
from eospp.scenario import Formation, Scenario, UAVClass, builtin_scenario
from eospp.world.loop import World, run
from eospp.world.registry import make_planner

LARGE = UAVClass(count=2, radius=1.0, speed_levels=(0.0, 0.5, 1.0, 1.5))


def _swept_pair_minimum(positions: np.ndarray) -> np.ndarray:
    """(K,) m: each pair's minimum distance over every executed step (swept), pairs in
    np.triu_indices order; positions (T + 1, N, 2)."""
    i, j = np.triu_indices(positions.shape[1], k=1)
    rel = positions[:, i] - positions[:, j]  # (T + 1, K, 2)
    return min_distance_over_step(rel[:-1], rel[1:] - rel[:-1]).min(axis=0)


@pytest.fixture(scope="module")
def mixed_run():
    sc = builtin_scenario("mixed")
    return sc, run(sc, "eospp", seed=0, budget=Budget(generations=10))


def test_a_mixed_swarm_arrives_with_every_pair_keeping_its_radii(mixed_run) -> None:
    sc, result = mixed_run
    assert result.success, result.collision
    r = sc.uav_radii()
    i, j = np.triu_indices(sc.size, k=1)
    need = required_separation(r[i], r[j])
    assert set(np.unique(need)) == {1.0, 1.5, 2.0}  # small-small, small-large, large-large
    assert np.all(_swept_pair_minimum(result.positions) >= need - 1e-9)
    assert compute_metrics(result).safety_violations == 0


def test_fast_uavs_fly_faster_than_the_slow_ones_can(mixed_run) -> None:
    sc, result = mixed_run
    speed = np.linalg.norm(np.diff(result.positions, axis=0), axis=2) / result.tau  # (T, N)
    fast, slow = sc.class_index() == 0, sc.class_index() == 1
    assert speed[:, slow].max() <= 1.5 + 1e-9  # the large class's top speed
    assert speed[:, fast].max() > 1.5 + 0.1
    assert np.allclose(result.top_speeds, np.where(fast, 3.0, 1.5))


def _two_large(classes: tuple[UAVClass, ...] = (LARGE,)) -> Scenario:
    return Scenario(name="two-large", start=Formation(kind="points",
                                                      points=((10.0, 10.0), (13.0, 10.0))),
                    target=Formation(kind="points", points=((50.0, 10.0), (10.0, 50.0))),
                    classes=classes, assignment="fixed")


def _close_in(sc: Scenario) -> list:
    """Fly the two UAVs of `_two_large` towards each other for two steps, to 1.8 m apart:
    more than d_uav = 1.5 m, less than two large radii (2 m)."""
    world = World(sc.instantiate(np.random.default_rng(0)))
    plan = Plan(levels=np.array([3, 3]), headings=np.array([0.0, np.pi]),
                speeds=np.array([1.5, 1.5]), feasible=True)
    return [world.step(plan) for _ in range(2)]


def test_a_large_pair_closer_than_its_radii_is_a_violation_where_d_uav_is_not() -> None:
    mixed = _close_in(_two_large())
    plain = _close_in(_two_large(classes=()))
    assert plain[-1].record["min_separation"] == pytest.approx(1.8)
    assert plain[-1].record["min_separation"] >= 1.5  # d_uav allows it
    scaled = mixed[-1].record["min_separation"]  # in the default class's metres
    assert scaled == pytest.approx(1.8 * 1.5 / 2.0)
    assert scaled < 1.5  # the radii do not: a violation
    assert mixed[-1].outcome is None  # not yet a collision (1.8 m > 2 m / 3)


def test_the_run_record_judges_the_large_pair_by_its_radii() -> None:
    sc = _two_large()
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    result = run(sc, "eospp", seed=0, budget=Budget(generations=5))
    assert result.uav_radii is not None and not violations(result).any()


def test_a_speed_above_a_uavs_top_speed_is_refused() -> None:
    world = World(_two_large().instantiate(np.random.default_rng(0)))
    plan = Plan(levels=np.array([3, 3]), headings=np.zeros(2), speeds=np.array([1.5, 2.0]),
                feasible=True)
    with pytest.raises(ValueError, match=re.escape("plan.speeds: UAV 1 commands 2 m/s, above "
                                                   "its class's top speed 1.5 m/s")):
        world.step(plan)


def test_a_planner_without_classes_refuses_a_mixed_swarm_in_one_line() -> None:
    with pytest.raises(NotApplicable) as refused:
        make_planner("capt", builtin_scenario("mixed"), np.random.default_rng(0))
    assert str(refused.value) == ("planner 'capt' does not support mixed swarms (per-UAV "
                                  "speed levels)")
    make_planner("capt", builtin_scenario("calm"), np.random.default_rng(0))  # plain: fine


def test_a_plain_scenario_observes_no_classes_and_records_none() -> None:
    sc = builtin_scenario("calm")
    obs = World(sc.instantiate(np.random.default_rng(0))).observe()
    assert obs.uav_radii is None and obs.uav_speed_levels is None and not obs.mixed
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=2))
    result = run(sc, "eospp", seed=0, budget=Budget(generations=2))
    assert result.top_speeds is None and result.uav_radii is None


def test_the_mixed_observation_pads_a_shorter_class_with_its_top_speed() -> None:
    short = UAVClass(count=1, radius=0.5, speed_levels=(0.0, 3.0))
    sc = _two_large(classes=(short, dataclasses.replace(LARGE, count=1)))
    obs = World(sc.instantiate(np.random.default_rng(0))).observe()
    assert np.array_equal(obs.uav_speed_levels, [[0.0, 3.0, 3.0, 3.0], [0.0, 0.5, 1.0, 1.5]])
    assert np.array_equal(obs.uav_radii, [0.5, 1.0])


def _step_problem(**classes) -> StepProblem:
    rng = np.random.default_rng(4)
    pos = rng.uniform(0.0, 8.0, (6, 2))
    return StepProblem.build(pos, pos + 5.0, tau=0.2, d_uav=1.5,
                             bounds=np.array([[-20.0, 40.0], [-20.0, 40.0]]),
                             obstacle_centers=[[4.0, 4.0]], obstacle_radii=[1.0], **classes)


def test_a_speed_table_of_equal_rows_is_the_plain_problem_bit_for_bit() -> None:
    levels = np.array([0.0, 0.75, 1.5, 2.0])
    plain = _step_problem(speed_levels=levels)
    table = _step_problem(speed_table=np.repeat(levels[None, :], 6, axis=0),
                          uav_radii=np.full(6, 0.75))
    rng = np.random.default_rng(1)
    lv, hd = rng.integers(0, 4, (40, 6)), rng.uniform(0.0, 2 * np.pi, (40, 6))
    a, b = plain.evaluate(lv, hd), table.evaluate(lv, hd)
    for f in ("log_fitness", "violation", "mean_distance"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.violation.max() > 0.0


def test_the_step_problem_moves_each_uav_by_its_own_levels_and_radii() -> None:
    table = np.array([[0.0, 1.0, 2.0, 3.0]] * 3 + [[0.0, 0.5, 1.0, 1.5]] * 3)
    radii = np.array([0.5] * 3 + [1.0] * 3)
    pb = _step_problem(speed_table=table, uav_radii=radii)
    dx, dy = pb.displacements(np.full((1, 6), 3), np.zeros((1, 6)))
    assert np.allclose(dx[0], 0.2 * table[:, 3]) and np.allclose(dy, 0.0)
    assert np.array_equal(pb.speeds(np.full(6, 2)), table[:, 2])
    assert np.array_equal(pb.pair_separation(pb.pair_i, pb.pair_j),
                          required_separation(radii[pb.pair_i], radii[pb.pair_j]))
    # the pair list reaches as far as the widest pair needs (2 m), not d_uav
    plain = _step_problem(speed_levels=table.max(axis=0))
    assert len(pb.pair_i) >= len(plain.pair_i)


def test_a_mixed_swarm_is_assigned_by_time_not_distance() -> None:
    # a slow UAV next to the near target and a fast one: least total distance sends the
    # slow one near; least total time (and makespan) sends the fast one far
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    targets = np.array([[2.0, 0.0], [20.0, 0.0]])
    assert np.array_equal(assign("hungarian", pos, targets), [0, 1])
    time = travel_times(pos, targets, np.array([4.0, 0.5]))
    assert np.array_equal(assign("hungarian", pos, targets, cost=time), [1, 0])


def test_the_step_bound_uses_each_uavs_top_speed(mixed_run) -> None:
    sc, result = mixed_run
    gaps = np.linalg.norm(result.positions[0] - result.target_points[result.assignment[0]],
                          axis=1)
    want = np.ceil((gaps - sc.run.arrival_tolerance) / (result.top_speeds * result.tau)
                   - 1e-9).max()
    steps, _ = lower_bounds(result)
    assert steps == want
    assert steps <= result.steps
    assert compute_metrics(result).makespan_lower_bound <= result.steps


def test_compare_reports_a_refusing_planner_as_not_applicable(tmp_path, capsys) -> None:
    from eospp import cli
    from eospp.experiments.runner import read_runs_csv

    out = tmp_path / "D"
    code = cli.main(["compare", "--planners", "eospp,capt", "--scenarios", "mixed", "--runs",
                     "1", "--generations", "5", "--out", str(out)])
    assert code == 0
    rows = {r["planner"]: r for r in read_runs_csv(out / "runs.csv")}
    assert rows["eospp"]["error"] == "" and str(rows["eospp"]["success"]).lower() == "true"
    assert "capt" not in rows  # not run: the planner refuses the scenario
    table = capsys.readouterr().out
    assert "| mixed | capt | n/a | n/a |" in table
    assert "| mixed | eospp | 1 | 1.00 (1/1) |" in table


def test_a_mixed_run_record_round_trips_its_top_speeds_and_radii(mixed_run, tmp_path) -> None:
    from eospp.results.storage import load_result, save_trajectory

    _, result = mixed_run
    save_trajectory(result, tmp_path / "t.npz")
    back = load_result(tmp_path / "t.npz")
    assert np.array_equal(back.top_speeds, result.top_speeds)
    assert np.array_equal(back.uav_radii, result.uav_radii)


def test_the_cbf_filter_keeps_each_pairs_radii_and_each_uavs_top_speed() -> None:
    pytest.importorskip("qpsolvers")
    sc = builtin_scenario("mixed")
    result = run(sc, "cbf", seed=0)
    assert result.success, result.collision
    r = sc.uav_radii()
    i, j = np.triu_indices(sc.size, k=1)
    assert np.all(_swept_pair_minimum(result.positions)
                  >= required_separation(r[i], r[j]) - 1e-9)
    speed = np.linalg.norm(np.diff(result.positions, axis=0), axis=2) / result.tau
    slow = sc.class_index() == 1
    assert speed[:, slow].max() <= 1.5 * (1 + 1e-6) and speed[:, ~slow].max() > 2.0


def test_the_guided_planners_rollout_and_pacing_use_each_uavs_own_speeds() -> None:
    # A fast (3 m/s) and a slow (1.5 m/s) UAV: under limits the plant rollout flies the
    # slow one at 0.3 m a step, not at the fast one's 0.6 m; in a drift the pacing keeps the
    # slow one (13.3 s to go at its top speed, as long as the fast one) at its top level.
    from eospp.planners.stages import seed
    from eospp.problem.dynamics import Dynamics
    from eospp.problem.horizon import Guide, HorizonProblem
    from eospp.problem.step import StepProblem

    pos = np.array([[10.0, 10.0], [10.0, 20.0]])
    table = np.array([[0, 1, 2, 3.0], [0, .5, 1, 1.5]])
    box = np.array([[0, 60.0], [0, 60.0]])
    tgt = np.array([[40.0, 10.0], [40.0, 20.0]])
    pb = StepProblem.build(pos, tgt, speed_table=table, tau=0.2, d_uav=1.5, bounds=box,
                           uav_radii=np.array([.5, 1.]), dynamics=Dynamics(50.0, 3600.0),
                           velocities=np.array([[3.0, 0], [1.5, 0]]))
    guide = Guide.straight(tgt)
    xs, _, _ = HorizonProblem(pb, guide, steps=3).plant_rollout(np.array([[3, 3]]),
                                                                  np.zeros((1, 2)))
    np.testing.assert_allclose(np.diff(xs[:, 0, 1]), 0.3)
    levels, _ = seed.plant_candidates(pb, guide, np.zeros(2))
    assert levels[1].tolist() == [3, 3]  # each holds its own current speed: its top level
    far = np.array([[50.0, 10.0], [30.0, 20.0]])
    calm = StepProblem.build(pos, far, speed_table=table, tau=0.2, d_uav=1.5, bounds=box,
                             uav_radii=np.array([.5, 1.]))
    pace = seed.paced_levels(calm, Guide.straight(far), np.hypot(*(far - pos).T),
                               np.zeros(2), 0.2 * np.array([0.0, 0.3]))
    assert pace[1] == 3
