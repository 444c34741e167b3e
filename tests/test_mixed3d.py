"""Mixed swarms in 3D (issue 12): the 3D step problem with per-pair separations, per-UAV
speed tables and per-class max_vertical_speed; the world's checks and assignment by time
(climb included); the `3d-mixed` built-in flown by the default planner and by CBF."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Plan, required_separation
from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable
from eospp.problem.assignment import travel_times
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import World, run
from eospp.world.registry import make_planner

TABLE = np.array([[0.0, 1.0, 2.0, 3.0]] * 3 + [[0.0, 0.5, 1.0, 1.5]] * 3)  # (6, 4) m/s
RADII = np.array([0.5] * 3 + [1.0] * 3)  # m
CLIMB = np.array([1.5] * 3 + [0.75] * 3)  # m/s


def _problem(**classes) -> StepProblem:
    rng = np.random.default_rng(4)
    pos = np.column_stack([rng.uniform(0.0, 6.0, (6, 2)), rng.uniform(4.0, 7.0, 6)])
    return StepProblem.build(pos, pos + np.array([5.0, 0.0, 8.0]), tau=0.2, d_uav=1.5,
                             bounds=np.array([[-20.0, 40.0], [-20.0, 40.0], [0.0, 20.0]]),
                             obstacle_centers=[[3.0, 3.0, 5.0]], obstacle_radii=[1.0],
                             cylinder_centers=[[6.0, 0.0]], cylinder_radii=[1.0],
                             cylinder_z=[[0.0, 6.0]], **classes)


def _population(seed: int = 1) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 4, (40, 6)), rng.uniform(0.0, 2 * np.pi, (40, 6)),
            rng.uniform(-np.pi / 2, np.pi / 2, (40, 6)))


def test_a_3d_speed_table_of_equal_rows_is_the_plain_problem_bit_for_bit() -> None:
    levels = np.array([0.0, 0.75, 1.5, 2.0])
    plain = _problem(speed_levels=levels, max_vertical_speed=1.0)
    table = _problem(speed_table=np.repeat(levels[None, :], 6, axis=0),
                     uav_radii=np.full(6, 0.75), max_vertical_speed=np.full(6, 1.0))
    lv, hd, el = _population()
    a, b = plain.evaluate(lv, hd, el), table.evaluate(lv, hd, el)
    for f in ("log_fitness", "violation", "mean_distance"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.violation.max() > 0.0
    assert np.array_equal(plain.flown_elevations(lv, el), table.flown_elevations(lv, el))


def test_the_3d_step_moves_each_uav_by_its_own_levels_and_vertical_limit() -> None:
    pb = _problem(speed_table=TABLE, uav_radii=RADII, max_vertical_speed=CLIMB)
    up = np.full((1, 6), np.pi / 2)
    dx, dy, dz = pb.displacements(np.full((1, 6), 3), np.zeros((1, 6)), up)
    assert np.allclose(dz[0], 0.2 * CLIMB)  # straight up: clipped at each class's limit
    speed = np.sqrt(dx**2 + dy**2 + dz**2) / 0.2
    assert np.allclose(speed[0], TABLE[:, 3])  # along the clipped elevation, at top speed
    level = pb.displacements(np.full((1, 6), 3), np.zeros((1, 6)))
    assert np.allclose(level[0][0], 0.2 * TABLE[:, 3])
    assert np.array_equal(pb.pair_separation(pb.pair_i, pb.pair_j),
                          required_separation(RADII[pb.pair_i], RADII[pb.pair_j]))


def test_the_3d_step_holds_each_pair_to_its_radii() -> None:
    # two hovering UAVs 1.8 m apart: fine for d_uav = 1.5 m, a violation for two large ones
    pos = np.array([[10.0, 10.0, 5.0], [11.8, 10.0, 5.0]])
    box = np.array([[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]])
    hover = (np.zeros((1, 2), dtype=int), np.zeros((1, 2)), np.zeros((1, 2)))
    plain = StepProblem.build(pos, pos, speed_levels=TABLE[3], tau=0.2, d_uav=1.5, bounds=box)
    large = StepProblem.build(pos, pos, speed_table=TABLE[3:5], uav_radii=RADII[3:5], tau=0.2,
                              d_uav=1.5, bounds=box)
    assert plain.evaluate(*hover).violation[0] == 0.0
    assert large.evaluate(*hover).violation[0] == pytest.approx(0.2)


@pytest.fixture(scope="module")
def mixed_3d():
    sc = builtin_scenario("3d-mixed")
    return sc, run(sc, "eospp", seed=0, budget=Budget(generations=10))


def _swept_pair_minimum(positions: np.ndarray) -> np.ndarray:
    """(K,) m: each pair's minimum distance over every executed step, np.triu_indices
    order; positions (T + 1, N, 3)."""
    i, j = np.triu_indices(positions.shape[1], k=1)
    rel = positions[:, i] - positions[:, j]
    return min_distance_over_step(rel[:-1], rel[1:] - rel[:-1]).min(axis=0)


def test_the_3d_mixed_builtin_arrives_keeping_every_pairs_radii_and_each_class_limits(
        mixed_3d) -> None:
    sc, result = mixed_3d
    m = compute_metrics(result)
    assert result.success and m.safety_violations == 0, result.collision
    r = sc.uav_radii()
    i, j = np.triu_indices(sc.size, k=1)
    assert np.all(_swept_pair_minimum(result.positions)
                  >= required_separation(r[i], r[j]) - 1e-9)
    step = np.diff(result.positions, axis=0) / result.tau  # (T, N, 3) m/s, no wind
    slow = sc.class_index() == 1
    speed, climb = np.linalg.norm(step, axis=2), np.abs(step[..., 2])
    assert speed[:, slow].max() <= 1.5 * (1 + 1e-9) < speed[:, ~slow].max()
    assert climb[:, slow].max() <= 0.75 * (1 + 1e-9) < climb[:, ~slow].max()
    assert climb[:, ~slow].max() <= 1.5 * (1 + 1e-9)
    assert np.array_equal(result.vertical_speeds, np.where(slow, 0.75, 1.5))
    assert m.makespan_lower_bound <= m.lower_bound_steps <= result.steps


def test_the_3d_mixed_world_assigns_by_time_with_the_climb() -> None:
    # a slow climber beside a high target and a fast one: by time with the climb (0.5 m/s),
    # the fast climber takes the high target although the slow one is nearer
    pos = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    targets = np.array([[0.0, 0.0, 10.0], [10.0, 0.0, 0.0]])
    top = np.array([2.0, 2.0])
    flat = travel_times(pos, targets, top)
    assert np.allclose(flat, np.linalg.norm(pos[:, None] - targets[None], axis=-1) / 2.0)
    climb = travel_times(pos, targets, top, np.array([0.5, 2.0]))
    assert climb[0, 0] == pytest.approx(20.0) and climb[1, 0] == pytest.approx(
        np.hypot(3.0, 10.0) / 2.0)


def test_a_climb_above_a_uavs_class_limit_is_refused_by_the_world() -> None:
    world = World(builtin_scenario("3d-mixed").instantiate(np.random.default_rng(0)))
    n = 27
    elevations = np.zeros(n)
    elevations[20] = np.pi / 2  # a large UAV (0.75 m/s) straight up at 1 m/s
    speeds = np.zeros(n)
    speeds[20] = 1.0
    plan = Plan(levels=np.zeros(n, dtype=int), headings=np.zeros(n), speeds=speeds,
                feasible=True, elevations=elevations)
    with pytest.raises(ValueError, match=re.escape(
            "plan.elevations: UAV 20 climbs or sinks at 1 m/s, above its class's "
            "max_vertical_speed 0.75 m/s")):
        world.step(plan)


def test_a_planner_without_classes_refuses_a_3d_mixed_swarm_in_one_line() -> None:
    with pytest.raises(NotApplicable) as refused:
        make_planner("capt", builtin_scenario("3d-mixed"), np.random.default_rng(0))
    assert str(refused.value) == ("planner 'capt' does not support mixed swarms (per-UAV "
                                  "speed levels)")
    make_planner("eospp", builtin_scenario("3d-mixed"), np.random.default_rng(0))


def test_cbf_flies_the_3d_mixed_builtin_with_each_pairs_radii() -> None:
    pytest.importorskip("qpsolvers")
    sc = builtin_scenario("3d-mixed")
    result = run(sc, "cbf", seed=0)
    assert result.success and compute_metrics(result).safety_violations == 0
    r = sc.uav_radii()
    i, j = np.triu_indices(sc.size, k=1)
    assert np.all(_swept_pair_minimum(result.positions)
                  >= required_separation(r[i], r[j]) - 1e-6)
    climb = np.abs(np.diff(result.positions[..., 2], axis=0)) / result.tau
    assert climb[:, sc.class_index() == 1].max() <= 0.75 * (1 + 1e-9)


def test_each_uavs_vertical_limit_is_its_classes() -> None:
    s = builtin_scenario("3d-mixed")
    assert np.array_equal(s.vertical_speeds(), [1.5] * 13 + [0.75] * 14)
    assert np.array_equal(builtin_scenario("3d-calm").vertical_speeds(), np.full(27, 1.0))
    assert builtin_scenario("mixed").vertical_speeds() is None  # 2D: no limit
    obs = World(s.instantiate(np.random.default_rng(0))).observe()
    assert np.array_equal(obs.vertical_speeds(), s.vertical_speeds())


TWO_LARGE_3D = """
name = "two-large-3d"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[swarm]
start = { kind = "points", points = [[10.0, 10.0, 5.0], [11.5, 11.5, 5.0]] }
target = { kind = "points", points = [[30.0, 10.0, 5.0], [10.0, 30.0, 5.0]] }
assignment = "fixed"
[[swarm.classes]]
count = 2
radius = 1.0
speed_levels = [0.0, 0.5, 1.0, 1.5]
"""


def test_the_3d_world_judges_a_large_pair_by_its_radii_and_records_its_limits(tmp_path
                                                                               ) -> None:
    from eospp.results.storage import load_result, save_trajectory
    from eospp.scenario import parse_scenario

    sc = parse_scenario(TWO_LARGE_3D)
    world = World(sc.instantiate(np.random.default_rng(0)))
    # 2.12 m apart (the large pair needs 2 m); one climbs 0.3 m, then both close in
    climb = Plan(levels=np.array([0, 3]), headings=np.zeros(2), speeds=np.array([0.0, 1.5]),
                 feasible=True, elevations=np.array([0.0, np.pi / 2]))
    assert world.step(climb).record["min_separation"] * 2.0 / 1.5 == pytest.approx(
        np.hypot(1.5, 1.5))
    close = Plan(levels=np.array([3, 3]), headings=np.array([np.pi / 4, 5 * np.pi / 4]),
                 speeds=np.array([0.5, 0.5]), feasible=True, elevations=np.zeros(2))
    out = world.step(close)
    want = np.linalg.norm([1.5 - 0.2 * 0.5 * np.sqrt(2)] * 2 + [0.3])  # 1.93 m < 2 m
    assert out.record["min_separation"] == pytest.approx(want * 1.5 / 2.0)
    assert out.record["min_separation"] < 1.5  # a violation for the large pair
    result = run(sc, "eospp", seed=0, budget=Budget(generations=5))
    assert result.vertical_speeds is None  # no class and no swarm limit: none recorded
    limited = parse_scenario(TWO_LARGE_3D.replace("[[swarm.classes]]",
                                                  "[limits]\nmax_vertical_speed = 0.4\n"
                                                  "[[swarm.classes]]"))
    result = run(dataclasses.replace(limited, run=dataclasses.replace(limited.run,
                                                                      max_steps=3)),
                 "eospp", seed=0, budget=Budget(generations=5))
    save_trajectory(result, tmp_path / "t.npz")
    assert np.array_equal(load_result(tmp_path / "t.npz").vertical_speeds, [0.4, 0.4])
