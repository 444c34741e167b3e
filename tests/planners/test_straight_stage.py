"""The straight stage of the guided planner: UAVs on provably separated synchronised lines
fly them, the rest are searched among them as moving obstacles; the world's swept
separation and clearance checks judge the flown runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.keys import apply
from eospp.planners.schedule import SetupSchedule
from eospp.planners.stages.assign import Assign, AssignState
from eospp.planners.stages.straight import Straight, StraightState
from eospp.problem.step import StepProblem
from eospp.scenario import builtin_scenario
from eospp.scenario.reader import scenario_from_dict
from eospp.world.loop import run

CASES = settings(max_examples=8, derandomize=True, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])
SIDE = 40.0  # m, the workspace square's or cube's side
LEVELS = [0.0, 0.75, 1.5, 2.0]  # m/s


@pytest.fixture
def every_size(monkeypatch):
    """The UAVs on their lines counted each step (the scenarios set `from_size = 2` in
    [planner], so the stage engages at every swarm size)."""
    counts: list[int | None] = []
    step = Straight.step

    def counted(self, *args, **kwargs):
        lines, state = step(self, *args, **kwargs)
        counts.append(None if lines is None else lines.count)
        return lines, state

    monkeypatch.setattr(Straight, "step", counted)
    return counts


def _spread(rng: np.random.Generator, n: int, side: float, dims: int, spacing: float
            ) -> list[list[float]]:
    """n points jittered on a grid `spacing` m apart (never closer than spacing / 2),
    inside a cube of `side` m."""
    per = int(np.ceil(n ** (1.0 / dims)))
    cells = np.stack(np.meshgrid(*[np.arange(per)] * dims, indexing="ij"), -1).reshape(-1,
                                                                                    dims)
    cells = cells[rng.permutation(len(cells))[:n]]
    offset = (side - per * spacing) / 2.0
    return (offset + spacing * (cells + 0.5 + rng.uniform(-0.25, 0.25, cells.shape))).tolist()


def _random_scenario(seed: int, n: int, dims: int, obstacles: int, moving: bool,
                     assignment: str = "auto"):
    """n UAVs from jittered grid points to others in random order (`assignment` "fixed":
    UAV i to point i, many ways crossing), with up to `obstacles` discs or spheres (moving
    at random velocities when `moving`; in 3D one of them a building)."""
    rng = np.random.default_rng(seed)
    side = SIDE
    start = _spread(rng, n, side, dims, 3.2)
    goal = _spread(rng, n, side, dims, 3.6)
    obs = []
    for k in range(obstacles):
        c = rng.uniform(15.0, side - 15.0, dims)
        if min(np.linalg.norm(np.asarray(start) - c, axis=1).min(),
               np.linalg.norm(np.asarray(goal) - c, axis=1).min()) < 6.0:
            continue
        if dims == 3 and k == 0:
            obs.append({"kind": "cylinder", "center": c[:2].tolist(), "radius": 2.0,
                        "z": [0.0, side]})
            continue
        o = {"center": c.tolist(), "radius": 2.0}
        if moving:
            o["velocity"] = rng.uniform(-1.0, 1.0, dims).tolist()
        obs.append(o)
    data = {
        "name": f"random-{seed}", "workspace": {"bounds": [[0.0, side]] * dims},
        "swarm": {"start": {"kind": "points", "points": start},
                  "target": {"kind": "points", "points": goal}, "assignment": assignment},
        "limits": {"tau": 0.2, "speed_levels": LEVELS, "d_uav": 1.5, "d_obs": 1.0,
                   **({"max_vertical_speed": 1.0} if dims == 3 else {})},
        "run": {"max_steps": 40, "arrival_tolerance": 0.25, "collision_distance": 0.5},
        "planner": {"from_size": 2},
    }
    if obs:
        data["obstacles"] = obs
    return scenario_from_dict(data)


@CASES
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(8, 50), dims=st.sampled_from([2, 3]),
       obstacles=st.integers(0, 3), moving=st.booleans(),
       assignment=st.sampled_from(["auto", "fixed"]))
def test_random_runs_with_straight_lines_keep_the_swept_separation(
        every_size, seed, n, dims, obstacles, moving, assignment):
    """Flown by the world, straight-liners and searched UAVs among them keep d_uav and
    the clearances at every step, by the world's swept checks (with the straight-liners
    not held as obstacles of the searched problem, "fixed" instances break it)."""
    every_size.clear()
    scenario = _random_scenario(seed, n, dims, obstacles, moving, assignment)
    r = run(scenario, "eospp", seed=0, budget=Budget(generations=2))
    d = scenario.limits.d_uav
    assert np.nanmin(r.min_separation) >= d - 1e-6
    assert np.nanmin(r.min_clearance) >= -1e-9
    assert r.outcome != "collision"
    assert any(c for c in every_size), "the stage never flew a line"


def test_an_expanding_grid_flies_straight_lines_only_and_arrives_in_the_bound(every_size):
    """scale-100 (100 UAVs): every UAV on its line every step, home in 39 steps (the
    makespan bound, as without the stage), each path a straight segment."""
    scenario = builtin_scenario("scale-100")
    scenario = dataclasses.replace(scenario, planner=apply(scenario.planner, {"from_size": 2}))
    r = run(scenario, "eospp", seed=0, budget=Budget(generations=3))
    assert r.success and r.steps == 39
    assert np.all(r.generations == 0) and set(every_size) == {100}  # nobody searched
    way = r.positions[-1] - r.positions[0]
    off = r.positions - r.positions[0]
    cross = off[..., 0] * way[None, :, 1] - off[..., 1] * way[None, :, 0]
    assert np.abs(cross).max() < 1e-6


def _problem(positions, targets, **kw) -> StepProblem:
    positions = np.asarray(positions, float)
    return StepProblem.build(positions, np.asarray(targets, float),
                             speed_levels=np.asarray(LEVELS), tau=0.2, d_uav=1.5,
                             bounds=np.array([[-50.0, 50.0], [-50.0, 50.0]]), **kw)


def test_crossing_lines_are_searched_and_parallel_ones_flown():
    # UAVs 0 and 1 swap places head on; 2 and 3 fly parallel far away
    start = [[0.0, 0.0], [10.0, 0.0], [0.0, 20.0], [0.0, 25.0]]
    goal = [[10.0, 0.0], [0.0, 0.0], [10.0, 20.0], [10.0, 25.0]]
    lines, state = Straight(from_size=2).step(_problem(start, goal), StraightState(), None)
    assert lines is not None
    assert lines.flying.tolist() == [False, False, True, True]
    assert lines.rest.tolist() == [0, 1]
    # the flown ones at the speed that lands both together: 10 m in T = 10 / 2 s
    assert np.allclose(np.linalg.norm(lines.velocity[2:], axis=1), 2.0)
    assert state.duration == pytest.approx(5.0)


def test_a_uav_off_its_line_or_with_a_new_target_leaves_it():
    start = np.array([[0.0, 0.0], [0.0, 10.0], [0.0, 20.0]])
    goal = start + np.array([10.0, 0.0])
    stage = Straight(from_size=2)
    lines, state = stage.step(_problem(start, goal), StraightState(), None)
    assert lines.count == 3
    flown = start + 0.2 * lines.velocity
    flown[0, 1] += 0.01  # pushed off its line
    swapped = goal.copy()
    swapped[[1, 2]] = goal[[2, 1]]  # the same target set, two UAVs exchanged
    lines, state = stage.step(_problem(flown, swapped), state, None)
    assert lines.flying.tolist() == [False, False, False]
    flown[0, 1] -= 0.01
    lines, _ = stage.step(_problem(flown, goal), dataclasses.replace(
        state, flying=np.ones(3, bool), elapsed=1), None)
    assert lines.flying.tolist() == [True, True, True]


def test_a_line_through_a_searched_uav_leaves_it_to_the_search():
    # UAVs 0 and 1 head on (searched); UAV 2's line passes 1 m from UAV 0's position
    start = [[0.0, 0.0], [6.0, 0.0], [-3.0, 1.0]]
    goal = [[6.0, 0.0], [0.0, 0.0], [-2.9, 1.0]]
    lines, _ = Straight(from_size=2, ring=0.0).step(_problem(start, goal), StraightState(), None)
    assert lines.flying.tolist() == [False, False, True]  # 2 stops 2.9 m short of 0
    goal[2] = [3.0, 1.0]
    lines, _ = Straight(from_size=2, ring=0.0).step(_problem(start, goal), StraightState(), None)
    assert not lines.flying.any()


def test_the_searched_problem_holds_the_nearby_straight_liners_as_moving_obstacles():
    start = [[0.0, 0.0], [6.0, 0.0], [0.0, 3.0], [0.0, 40.0]]
    goal = [[6.0, 0.0], [0.0, 0.0], [6.0, 3.0], [6.0, 40.0]]
    problem = _problem(start, goal)
    lines, _ = Straight(from_size=2, ring=0.0).step(problem, StraightState(), None)
    assert lines.rest.tolist() == [0, 1]
    sub = lines.searched(problem)
    assert sub.size == 2
    # UAV 2 (3 m away) is an obstacle moving along its line, UAV 3 (40 m away) is not
    assert np.allclose(sub.obstacle_centers, [[0.0, 3.0]])
    assert np.allclose(sub.obstacle_velocities, [lines.velocity[2]])
    assert np.allclose(sub.obstacle_clearance, [1.5])


def test_straight_liners_near_a_searched_uav_join_the_search_in_2d_only():
    # 0 and 1 head on (searched); 2 passes 3 m off (within the pair reach, 3.3 m), 3 far
    start = [[0.0, 0.0], [6.0, 0.0], [0.0, 3.0], [0.0, 40.0]]
    goal = [[6.0, 0.0], [0.0, 0.0], [6.0, 3.0], [6.0, 40.0]]
    lines, _ = Straight(from_size=2).step(_problem(start, goal), StraightState(), None)
    assert lines.flying.tolist() == [False, False, False, True]
    flat = np.column_stack([np.asarray(start), np.full(4, 10.0)])
    aim = np.column_stack([np.asarray(goal), np.full(4, 10.0)])
    problem = StepProblem.build(flat, aim, speed_levels=np.asarray(LEVELS), tau=0.2,
                                d_uav=1.5, bounds=np.array([[-50.0, 50.0]] * 3))
    lines, _ = Straight(from_size=2).step(problem, StraightState(), None)
    assert lines.flying.tolist() == [False, False, True, True]


def test_the_stage_stands_down_in_a_drift_and_below_its_size():
    start = np.array([[0.0, 0.0], [0.0, 10.0]])
    problem = _problem(start, start + np.array([10.0, 0.0]))
    assert Straight(from_size=2).step(problem, StraightState(), np.array([0.5, 0.0]))[0] \
        is None
    assert Straight(from_size=3).step(problem, StraightState(), None)[0] is None


def test_no_swap_moves_a_fixed_uavs_target():
    """The assign stage's swap pass leaves the straight-liners' targets (`fixed`) alone:
    UAV 0 would exchange targets with UAV 1 (20 m and 2 m ways become 11 m each)."""
    obs = Observation(step=0, positions=np.array([[0.0, 0.0], [10.0, 10.0]]),
                      targets=np.array([[20.0, 0.0], [10.0, 12.0]]),
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                      limits=Limits(), bounds=np.array([[-50.0, 50.0], [-50.0, 50.0]]),
                      reassign=True)

    def order(fixed):
        schedule = SetupSchedule(Budget(generations=1), {"swaps": 0.0, "resolve": 0.0})
        return Assign().step(obs, AssignState(), Deadline.never(), schedule, 0.5, None,
                             fixed)[0]

    assert order(None).tolist() == [1, 0]
    assert order(np.array([True, False])) is None
