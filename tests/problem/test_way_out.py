"""The way out after the step (`eospp.problem.way_out`): a step into a pocket between
closing discs is not feasible, a static world is judged by the step alone, and the default
planner keeps d_obs where it used to fly into such a pocket."""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners.eospp import PaperStages
from eospp.problem.dynamics import Dynamics
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics
from eospp.scenario.reader import parse_scenario
from eospp.world.loop import run

TAU = 0.2  # s
LEVELS = np.array([0.0, 0.75, 1.5, 2.0])  # m/s
BOUNDS = np.array([[0.0, 60.0], [0.0, 60.0]])  # m
# the crowd family's crowd-14 (`eospp scenarios generate crowd --count 20 --seed 0`): its
# seven discs (m, m/s) as they were at step 53 of the default planner's seed-0 run before
# the way out, and UAV 7 there, hovering between discs 1, 3, 5 and 6
RADII = np.array([1.936, 1.271, 1.506, 1.437, 1.149, 1.01, 1.244])
VELOCITIES = np.array([[1.072, 0.0], [-1.496, 0.0], [0.893, 0.0], [-0.927, 0.0],
                       [1.133, 0.0], [-0.794, 0.0], [1.18, 0.0]])
CENTERS = np.array([[27.8432, 35.72], [31.7594, 30.766], [29.2678, 25.518],
                    [30.9918, 26.582], [21.2998, 41.305], [27.9406, 29.87],
                    [27.162, 28.391]])
UAV = np.array([[29.789990500669372, 28.85582737226342]])
TARGET = np.array([[30.0, 54.5]])


def pocket(at_step: int, way_out_steps: int, velocities: np.ndarray = VELOCITIES,
           dynamics: Dynamics | None = None) -> StepProblem:
    """UAV 7's step problem at_step steps after step 53 (d_obs = 1 m), at rest."""
    return StepProblem.build(UAV, TARGET, speed_levels=LEVELS, tau=TAU, d_uav=1.5,
                             bounds=BOUNDS, obstacle_centers=CENTERS + at_step * TAU
                             * velocities, obstacle_radii=RADII,
                             obstacle_velocities=velocities, obstacle_clearance=1.0,
                             way_out_steps=way_out_steps, dynamics=dynamics,
                             velocities=np.zeros((1, 2)))


def every_command(n_headings: int = 720) -> tuple[np.ndarray, np.ndarray]:
    """Every level at n_headings evenly spaced headings: (P, 1) levels and headings."""
    levels, headings = np.meshgrid(np.arange(len(LEVELS)),
                                   np.arange(n_headings) * (2 * np.pi / n_headings))
    return levels.reshape(-1, 1), headings.reshape(-1, 1)


def test_a_step_into_a_closing_pocket_has_no_way_out():
    hover = (np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1)))
    # hovering keeps every margin over the step ...
    assert pocket(0, 0).evaluate(*hover).violation[0] == 0.0
    # ... into a state where no command does: the discs close in from both sides
    assert pocket(1, 0).evaluate(*every_command()).violation.min() > 0.0
    # the way out sees it a step ahead: no straight escape keeps d_obs after hovering
    assert pocket(0, 10).evaluate(*hover).violation[0] > 0.0


def test_under_acceleration_limits_the_braking_check_alone_misses_the_pocket():
    limits = Dynamics(max_acceleration=2.0)  # m/s²
    hover = (np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1)))
    # at rest, hovering keeps every margin over the step and braking (there is none) ...
    assert pocket(0, 0, dynamics=limits).evaluate(*hover).violation[0] == 0.0
    # ... but the discs close in: the escapes flown through the plant find no way out
    assert pocket(0, 10, dynamics=limits).evaluate(*hover).violation[0] > 0.0
    # far from the discs, at rest, every escape is open
    clear = StepProblem.build(UAV - [0.0, 12.0], TARGET, speed_levels=LEVELS, tau=TAU,
                              d_uav=1.5, bounds=BOUNDS, obstacle_centers=CENTERS,
                              obstacle_radii=RADII, obstacle_velocities=VELOCITIES,
                              obstacle_clearance=1.0, way_out_steps=10, dynamics=limits,
                              velocities=np.zeros((1, 2)))
    assert clear.way_out is not None and clear.evaluate(*hover).violation[0] == 0.0


def test_a_static_world_is_judged_by_the_step_alone():
    still = pocket(0, 10, np.zeros_like(VELOCITIES))
    assert still.way_out is None
    levels, headings = every_command(36)
    assert np.array_equal(still.evaluate(levels, headings).violation,
                          pocket(0, 0, np.zeros_like(VELOCITIES)).evaluate(
                              levels, headings).violation)


def test_the_paper_planner_poses_the_step_alone():
    assert PaperStages.way_out_steps == 0


def _points(a: np.ndarray) -> str:
    return "[" + ", ".join(f"[{x!r}, {y!r}]" for x, y in a.tolist()) + "]"


# crowd-14 from step 40 of that run: the swarm, each UAV's target and the discs then
START = np.array([[25.555349, 21.114783], [29.881387, 21.460154], [34.049213, 21.324528],
                  [25.465343, 22.807569], [30.200281, 23.880138], [34.000691, 23.239477],
                  [28.110945, 22.756318], [30.214888, 26.290709], [31.969075, 23.545098]])
TARGETS = np.array([[27.5, 49.5], [30.0, 49.5], [32.5, 49.5], [27.5, 52.0], [27.5, 54.5],
                    [32.5, 54.5], [30.0, 52.0], [30.0, 54.5], [32.5, 52.0]])
AT_40 = CENTERS - 13 * TAU * VELOCITIES


def test_the_default_planner_keeps_d_obs_among_the_crossing_discs():
    discs = "".join(f"\n[[obstacles]]\ncenter = [{c[0]!r}, {c[1]!r}]\nradius = {r!r}\n"
                    f"velocity = [{v[0]!r}, {v[1]!r}]\n"
                    for c, r, v in zip(AT_40.tolist(), RADII.tolist(), VELOCITIES.tolist(),
                                       strict=True))
    scenario = parse_scenario(f"""
name = "crowd-14-at-40"
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0]]
[swarm]
start = {{ kind = "points", points = {_points(START)} }}
target = {{ kind = "points", points = {_points(TARGETS)} }}
[limits]
tau = 0.2
speed_levels = [0.0, 0.75, 1.5, 2.0]
d_uav = 1.5
d_obs = 1.0
[run]
max_steps = 25
arrival_tolerance = 0.25
collision_distance = 0.5
{discs}""")
    metrics = compute_metrics(run(scenario, "eospp", seed=0, budget=Budget(generations=20)))
    # without the way out: 0.552 m in 5 steps of these 25 (steps 14-18)
    assert metrics.min_clearance >= 1.0
    assert metrics.safety_violations == 0


def test_discs_that_stand_for_other_uavs_are_left_out_of_the_way_out():
    # a decentralised agent poses its neighbours as moving discs (`obstacle_uavs`): their
    # motion is not a disc's rolling on, so only the real obstacles ask for a way out
    def built(uavs: np.ndarray) -> StepProblem:
        return StepProblem.build(UAV, TARGET, speed_levels=LEVELS, tau=TAU, d_uav=1.5,
                                 bounds=BOUNDS, obstacle_centers=CENTERS,
                                 obstacle_radii=RADII, obstacle_velocities=VELOCITIES,
                                 obstacle_clearance=1.0, way_out_steps=10,
                                 obstacle_uavs=uavs)
    assert built(np.zeros(len(RADII), dtype=bool)).way_out is not None
    assert built(np.ones(len(RADII), dtype=bool)).way_out is None
    hover = (np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1)))
    some = np.arange(len(RADII)) != 1  # disc 1 (closing at 1.5 m/s) is a disc, the rest UAVs
    assert built(some).way_out is not None
    assert built(some).evaluate(*hover).violation[0] <= pocket(0, 10).evaluate(
        *hover).violation[0]


def test_in_3d_the_escapes_up_and_down_climb_no_faster_than_the_uav_may():
    def built(climb: float | None) -> StepProblem:
        return StepProblem.build(np.array([[10.0, 10.0, 10.0]]), np.array([[50.0, 50.0, 10.0]]),
                                 speed_levels=LEVELS, tau=TAU, d_uav=1.5,
                                 bounds=np.array([[0.0, 60.0], [0.0, 60.0], [0.0, 30.0]]),
                                 obstacle_centers=np.array([[14.0, 10.0, 10.0]]),
                                 obstacle_radii=np.array([1.0]),
                                 obstacle_velocities=np.array([[-1.0, 0.0, 0.0]]),
                                 obstacle_clearance=1.0, way_out_steps=10,
                                 max_vertical_speed=climb)
    free, limited = built(None).way_out, built(0.5).way_out
    assert free is not None and limited is not None
    duration = 10 * TAU
    # up and down, the last two escapes: at the top speed, or at 0.5 m/s
    assert np.allclose(free.flee[0, -2:, 2], [2.0 * duration, -2.0 * duration])
    assert np.allclose(limited.flee[0, -2:, 2], [0.5 * duration, -0.5 * duration])
    assert np.array_equal(limited.flee[0, :-2], free.flee[0, :-2])  # level ones unchanged
