"""The default planner is anytime by construction: every step first has the cheap layer's
plan (each UAV along its guidance, the one with less to go slowed in every predicted
conflict, `fallback.give_way`), checked by the hard constraints, and the optimiser only
refines it. Random states from seeded generators, and a fake clock that advances a fixed
tick per reading: no timing in these tests."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.geometry.heading import angles_of, heading_of
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners import fallback
from eospp.planners.fallback import TURNS, _Conflicts, give_way
from eospp.planners.guided import GuidedPlanner
from eospp.planners.stages.search import Search
from eospp.problem.dynamics import Dynamics
from eospp.problem.step import CollisionCheck, StepProblem
from eospp.scenario.reader import parse_scenario
from eospp.world.loop import World
from eospp.world.registry import make_planner

ES_UP_TO = Search().es_up_to
TICK = 1e-6  # s, what each reading of the fake clock advances it by


def random_state(seed: int, n: int, check: CollisionCheck) -> StepProblem:
    """n UAVs at least d_uav apart and off a few discs' clearance, targets anywhere."""
    rng = np.random.default_rng(seed)
    centers = rng.uniform(10.0, 50.0, (3, 2))
    points: list[np.ndarray] = []
    while len(points) < n:
        p = rng.uniform(2.0, 58.0, 2)
        if all(np.linalg.norm(p - q) >= 1.6 for q in points) and np.all(
                np.linalg.norm(p - centers, axis=1) >= 2.5):
            points.append(p)
    positions = np.array(points)
    return StepProblem.build(
        positions, rng.uniform(2.0, 58.0, (n, 2)), speed_levels=np.array([0.0, 1.0, 2.0, 4.0]),
        tau=0.5, d_uav=1.5, bounds=np.array([[0.0, 60.0], [0.0, 60.0]]),
        obstacle_centers=centers, obstacle_radii=np.full(3, 1.0),
        obstacle_velocities=rng.normal(0.0, 0.5, (3, 2)), obstacle_clearance=np.full(3, 1.0),
        collision_check=check)


@pytest.mark.parametrize("check", [CollisionCheck.SWEPT, CollisionCheck.ENDPOINT])
@pytest.mark.parametrize("seed", range(12))
def test_give_way_leaves_no_conflict_the_step_problem_sees(seed: int, check: CollisionCheck):
    problem = random_state(seed, 60, check)
    assert problem.evaluate(np.zeros((1, 60), dtype=np.int64), np.zeros((1, 60))).feasible[0]
    top = np.full(60, 3, dtype=np.int64)
    towards = heading_of(problem.targets - problem.positions)
    priority = np.linalg.norm(problem.targets - problem.positions, axis=1)
    levels, headings = give_way(problem, top, towards, priority)
    assert np.all(levels <= top)
    assert problem.evaluate(levels[None, :], headings[None, :]).feasible[0]
    # the straight step at the top level conflicts somewhere: some UAVs gave way, most fly
    assert problem.evaluate(top[None, :], towards[None, :]).violation[0] > 0.0
    assert np.any((levels != top) | (headings != towards)) and int((levels > 0).sum()) > 30


def mixed_state(seed: int, n: int, dimension: int, dynamics: bool) -> StepProblem:
    """n UAVs in a 3 × 3 m lattice jittered by 0.7 m (so at least 1.6 m apart), with
    moving discs (2D) or spheres and two cylinders (3D), speed levels per UAV (a mixed
    swarm's table) and under `dynamics` their current velocities."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(n ** (1.0 / dimension)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * dimension, indexing="ij"), -1)
    positions = 3.0 * grid.reshape(-1, dimension)[:n] + 2.0 + rng.uniform(-0.7, 0.7, (n, dimension))
    extent = 3.0 * side + 4.0
    centers = rng.uniform(0.0, extent, (4, dimension))
    table = np.sort(rng.uniform(0.5, 4.0, (n, 3)), axis=1)
    cylinders = {} if dimension == 2 else dict(
        cylinder_centers=rng.uniform(0.0, extent, (2, 2)), cylinder_radii=np.full(2, 1.0),
        cylinder_z=np.array([[0.0, 5.0], [0.0, 8.0]]), max_vertical_speed=1.0)
    return StepProblem.build(
        positions, rng.uniform(0.0, extent, (n, dimension)),
        speed_table=np.column_stack([np.zeros(n), table]), tau=0.5, d_uav=1.5,
        bounds=np.array([[0.0, extent]] * dimension), obstacle_centers=centers,
        obstacle_radii=np.full(4, 1.0), obstacle_velocities=rng.normal(0.0, 0.5, (4, dimension)),
        velocities=rng.normal(0.0, 1.0, (n, dimension)) if dynamics else None,
        dynamics=Dynamics(1.5) if dynamics else None, **cylinders)


def whole_conflicts(problem: StepProblem, moved: np.ndarray, against: np.ndarray,
                    rank: np.ndarray | None) -> np.ndarray:
    """(N,) bool, every UAV and pair evaluated afresh on displacements moved, against
    (N, D) m: rank None, the UAVs whose own motion meets a wall, an obstacle or another
    UAV as it stands (`_Conflicts.blocked`); else those a `give_way` round slows."""
    p, i, j = problem.positions, problem.pair_i, problem.pair_j
    distance = fallback._distance(problem)
    need = problem.pair_separation(i, j)
    moving = np.any(moved != 0.0, axis=1)
    hit = fallback._static_conflicts(problem, moved)
    if rank is None:
        hit[i[distance(p[i] - p[j], moved[i] - against[j]) < need]] = True
        hit[j[distance(p[j] - p[i], moved[j] - against[i]) < need]] = True
        return hit & moving
    close = distance(p[i] - p[j], moved[i] - moved[j]) < need
    lower = np.where(rank[i] < rank[j], i, j)
    hit[lower[close & moving[i] & moving[j]]] = True
    hit[np.where(moving[i], i, j)[close & (moving[i] != moving[j])]] = True
    return hit & moving


@pytest.mark.parametrize("dimension, dynamics", [(2, False), (2, True), (3, False),
                                                 (3, True)])
@pytest.mark.parametrize("check", [CollisionCheck.SWEPT, CollisionCheck.ENDPOINT])
def test_the_conflict_test_kept_between_rounds_says_what_a_whole_evaluation_says(
        dimension: int, dynamics: bool, check: CollisionCheck):
    # `give_way` keeps each pair's and each UAV's part of its test and recomputes those of
    # the UAVs whose control changed: on a random walk of controls, every call equals the
    # test evaluated afresh over every UAV and pair, and so does its last pass's
    problem = dataclasses.replace(mixed_state(7, 40, dimension, dynamics),
                                  collision_check=check)
    rng = np.random.default_rng(3)
    n = problem.size
    rank = rng.permutation(n)
    elevations = None if dimension == 2 else rng.uniform(-0.5, 0.5, n)
    kept = _Conflicts(problem, rank, elevations)

    def moved(levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
        return np.stack(problem.displacements(levels, headings, elevations), axis=-1)

    levels = rng.integers(0, 4, n)
    headings = rng.uniform(0.0, 2.0 * np.pi, n)
    seen = blocked = 0
    for _ in range(40):
        some = rng.random(n) < rng.choice([0.02, 0.1, 0.5])
        levels = np.where(some, rng.integers(0, 4, n), levels)
        headings = np.where(some, headings + rng.choice(TURNS, n), headings)
        slow = kept(levels, headings)
        now = moved(levels, headings)
        np.testing.assert_array_equal(slow, whole_conflicts(problem, now, now, rank))
        trial_l = np.where(some, rng.integers(0, 4, n), levels)
        trial_h = np.where(some, rng.uniform(0.0, 2.0 * np.pi, n), headings)
        hit = kept.blocked(trial_l, trial_h, levels, headings, some)
        np.testing.assert_array_equal(
            hit, whole_conflicts(problem, moved(trial_l, trial_h), now, None) & some)
        seen, blocked = seen + int(slow.sum()), blocked + int(hit.sum())
    assert seen > 0 and blocked > 0  # the walk meets conflicts: not only False compared


@pytest.mark.parametrize("dimension, dynamics", [(2, False), (2, True), (3, False),
                                                 (3, True)])
def test_a_subset_s_displacements_are_those_rows_of_the_whole_swarm_s(dimension: int,
                                                                     dynamics: bool):
    problem = mixed_state(11, 30, dimension, dynamics)
    rng = np.random.default_rng(5)
    levels, headings = rng.integers(0, 4, 30), rng.uniform(0.0, 2.0 * np.pi, 30)
    elevations = None if dimension == 2 else rng.uniform(-1.0, 1.0, 30)
    some = np.flatnonzero(rng.random(30) < 0.4)
    whole = np.stack(problem.displacements(levels, headings, elevations), axis=-1)
    part = np.stack(problem.displacements(
        levels[some], headings[some], None if elevations is None else elevations[some],
        uavs=some), axis=-1)
    np.testing.assert_array_equal(part, whole[some])

def test_the_uav_with_most_to_go_keeps_its_step_when_only_movers_are_in_its_way():
    # two UAVs whose straight steps cross: the one with less to go slows, the other flies
    problem = StepProblem.build(
        np.array([[10.0, 10.0], [12.0, 8.0]]), np.array([[30.0, 10.0], [12.0, 20.0]]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=1.0, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))
    headings = heading_of(problem.targets - problem.positions)
    levels = np.array([2, 2])
    assert not problem.evaluate(levels[None, :], headings[None, :]).feasible[0]
    far = np.linalg.norm(problem.targets - problem.positions, axis=1)  # 20 m, 12 m
    out, turned = give_way(problem, levels, headings, far)
    assert out[0] == 2 and turned[0] == headings[0]  # UAV 0 flies on as it was
    assert (out[1], turned[1]) != (2, headings[1])  # UAV 1 turned aside or slowed
    assert problem.evaluate(out[None, :], turned[None, :]).feasible[0]


def test_out_of_time_a_uav_blocked_by_a_hovering_one_turns_past_it():
    # a UAV on its target hovers in the other's straight step; with the deadline passed
    # before the repair starts (a step whose set-up took it all) the mover still tries its
    # turns and slips past on the right, instead of hovering beside it for good
    problem = StepProblem.build(
        np.array([[10.0, 10.0], [12.5, 10.0]]), np.array([[30.0, 10.0], [12.5, 10.0]]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=1.0, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))
    levels, headings = np.array([2, 0]), np.zeros(2)
    assert not problem.evaluate(levels[None, :], headings[None, :]).feasible[0]
    passed = Deadline(lambda: 1.0, 0.0)
    out, turned = give_way(problem, levels, headings, np.array([20.0, 0.0]), passed)
    assert out.tolist() == [2, 0]
    assert np.array([np.cos(turned[0]), np.sin(turned[0])]) == pytest.approx(
        [np.sqrt(0.5), -np.sqrt(0.5)])  # 45 degrees to the right
    assert problem.evaluate(out[None, :], turned[None, :]).feasible[0]


def test_out_of_time_a_uav_hemmed_in_at_its_level_flies_on_slower():
    # three hovering UAVs block the mover's straight step and both its turns at its level,
    # and its straight step a level lower; the deadline passed, it still goes down its
    # options to the right turn a level lower, which is free
    hover = [[12.4, 10.0], [12.0, 8.2], [12.0, 11.8]]
    problem = StepProblem.build(
        np.array([[10.0, 10.0], *hover]), np.array([[30.0, 10.0], *hover]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=1.0, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))
    passed = Deadline(lambda: 1.0, 0.0)
    out, turned = give_way(problem, np.array([2, 0, 0, 0]), np.zeros(4),
                           np.array([20.0, 0.0, 0.0, 0.0]), passed)
    assert out.tolist() == [1, 0, 0, 0]
    assert np.array([np.cos(turned[0]), np.sin(turned[0])]) == pytest.approx(
        [np.sqrt(0.5), -np.sqrt(0.5)])
    assert problem.evaluate(out[None, :], turned[None, :]).feasible[0]


def test_out_of_time_a_uav_whose_step_stood_until_the_other_hovered_still_turns_past_it():
    # A (less to go, boxed in by a disc) gives way down to hover in the rounds it has; only
    # then does B's straight step, which A did not hinder while it moved, pass too close to
    # A hovering. The deadline passed, B still tries its options against A hovering and
    # turns left past it, instead of hovering beside it step after step (3d-scale-1000 on a
    # starved budget: two UAVs 4.8 m from their targets held for 373 steps)
    problem = StepProblem.build(
        np.array([[0.0, 0.0], [1.2, 1.5]]), np.array([[0.0, 30.0], [10.0, 1.5]]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=1.0, d_uav=1.5,
        bounds=np.array([[-20.0, 40.0], [-20.0, 40.0]]), obstacle_centers=np.array([[3.2, 1.5]]),
        obstacle_radii=np.array([1.0]), obstacle_velocities=np.zeros((1, 2)),
        obstacle_clearance=np.array([0.5]))
    towards = heading_of(problem.targets - problem.positions)
    levels = np.array([2, 2])
    priority = np.array([30.0, 8.8])  # B (UAV 0) goes first
    untimed = give_way(problem, levels, towards, priority)
    passed = Deadline(lambda: 1.0, 0.0)
    out, turned = give_way(problem, levels, towards, priority, passed)
    assert out.tolist() == [2, 0] and out.tolist() == untimed[0].tolist()
    assert np.array([np.cos(turned[0]), np.sin(turned[0])]) == pytest.approx(
        [-np.sqrt(0.5), np.sqrt(0.5)])  # 45 degrees to the left, away from A
    assert problem.evaluate(out[None, :], turned[None, :]).feasible[0]


def test_two_uavs_in_each_other_s_way_among_settled_ones_do_not_both_hover():
    # seven UAVs of 3d-scale-1000 near its end (rounded to mm), five settled on their
    # targets: the two 5 m short went down their options in step, each against the other's
    # option of the same round, and both hovered: 414 steps held on a 30 ms CPU budget.
    # Each now tries its options again against the other as it stands
    positions = np.array([
        [134.37, 129.841, 32.005], [132.357, 133.285, 32.002], [130.911, 127.82, 36.004],
        [134.396, 129.624, 36.019], [132.303, 133.232, 35.994], [132.751, 131.773, 35.626],
        [134.056, 131.007, 35.542]])
    targets = np.array([
        [134.34, 129.804, 32.0], [132.34, 133.268, 32.0], [130.876, 127.804, 36.0],
        [134.34, 129.804, 36.0], [132.34, 133.268, 36.0], [137.804, 131.804, 36.0],
        [135.804, 135.268, 36.0]])
    problem = StepProblem.build(
        positions, targets, speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 200.0], [0.0, 200.0], [0.0, 100.0]]),
        obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 3)), max_vertical_speed=1.0)
    way = targets - positions
    heading, elevation = angles_of(way)
    own = np.array([0, 0, 0, 1, 0, 3, 3])  # the level whose step is nearest its way
    priority = np.linalg.norm(way, axis=1)
    for deadline in (None, Deadline(lambda: 1.0, 0.0)):
        levels, headings = give_way(problem, own, heading, priority, deadline, elevation)
        assert levels[5] > 0 and levels[6] > 0
        assert problem.evaluate(levels[None, :], headings[None, :],
                                elevation[None, :]).feasible[0]


EXPANSION = """
[workspace]
bounds = [[0.0, 80.0], [0.0, 80.0]]
[swarm.start]
kind = "grid"
rows = {rows}
cols = {cols}
spacing = 2.0
center = [40.0, 40.0]
[swarm.target]
kind = "grid"
rows = {rows}
cols = {cols}
spacing = 4.0
center = [40.0, 40.0]
rotation = 30.0
[run]
max_steps = 200
"""


@pytest.mark.parametrize("rows, cols", [(6, 7), (4, 5)])  # 42 > ES_UP_TO >= 20 UAVs
def test_a_step_with_no_time_for_the_optimiser_still_flies_the_swarm_home(rows: int,
                                                                          cols: int, fake_clock):
    # scale-1000 on a loaded machine: set-up left the optimiser no time, it returned hover
    # and the swarm hovered for 490 steps. Here every step's deadline has passed when the
    # planner is entered: only the cheap layer plans.
    sc = parse_scenario(EXPANSION.format(rows=rows, cols=cols))
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(seconds=0.2))
    assert isinstance(planner, GuidedPlanner)
    assert (rows * cols > ES_UP_TO) == (rows == 6)
    world = World(sc.instantiate(np.random.default_rng(0)), assign=planner.assign,
                  planner_assigns=True)
    clock, still, longest = fake_clock(TICK), 0, 0
    while not world.done:
        observation = world.observe()
        plan = planner._plan(observation, Deadline(clock, clock.now))  # already passed
        assert plan.feasible and plan.generations == 0
        assert "cheap layer" in plan.message
        still = 0 if (plan.levels > 0).any() else still + 1
        longest = max(longest, still)
        world.step(plan)
    assert world.outcome == "success"
    assert longest <= 25


def test_a_refined_plan_never_hovers_all_when_the_cheap_plan_moves():
    sc = parse_scenario(EXPANSION.format(rows=6, cols=7))
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=0))
    world = World(sc.instantiate(np.random.default_rng(0)), assign=planner.assign,
                  planner_assigns=True)
    for _ in range(20):  # no generation at all: the optimiser's pick of its seeds only
        plan = planner.plan(world.observe())
        assert plan.feasible and (plan.levels > 0).any()
        world.step(plan)
