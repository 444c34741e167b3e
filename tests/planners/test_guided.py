"""The guided preset (issue 11): the default planner is never stuck and keeps the paper's
hard constraints. Counted budgets, so every run here is deterministic for its seed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.experiments.reproduce import paper_scenarios
from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.optimizers.coevolution import CoevolutionState
from eospp.planners.guided import GuidedPlanner
from eospp.planners.settings import PlannerSettings, Preset
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.planners.stages.seed import crab_headings, obvious_candidates, paced_levels
from eospp.problem.dynamics import Dynamics
from eospp.problem.horizon import ARRIVED, Guide, HorizonProblem, HorizonWeights
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.scenario.reader import parse_scenario
from eospp.world.loop import World, run
from eospp.world.registry import make_planner

ES_UP_TO = Search().es_up_to
yield_right = Guidance().yield_right

HEADER = """
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0]]
[run]
max_steps = {max_steps}
arrival_tolerance = {tolerance}
"""


def scenario(body: str, max_steps: int = 300, tolerance: float = 0.25):
    return parse_scenario(HEADER.format(max_steps=max_steps, tolerance=tolerance) + body,
                          default_name="test", source="test.toml")


def fly(sc, seed: int = 0, generations: int = 10):
    result = run(sc, "eospp", seed=seed, budget=Budget(generations=generations))
    return result, compute_metrics(result)


def discs(points, radius: float) -> str:
    return "".join(f"[[obstacles]]\ncenter = [{x}, {y}]\nradius = {radius}\n"
                   for x, y in points)


def test_guided_is_the_default_and_reproduce_keeps_the_paper():
    assert PlannerSettings().preset == Preset.GUIDED
    assert builtin_scenario("calm").planner.preset == "guided"
    assert all(s.planner.preset == "paper" for s in paper_scenarios())
    planner = make_planner("eospp", builtin_scenario("calm"), np.random.default_rng(0),
                           Budget(generations=1))
    assert isinstance(planner, GuidedPlanner)


def test_the_horizon_predicts_the_executed_motion_when_nothing_changes():
    # One UAV 1.5 m from its target (three full steps and one of 0.3 m: it arrives inside
    # the horizon) and an obstacle crossing far away at constant velocity; no wind.
    sc = scenario("""
[swarm]
start = { kind = "points", points = [[10.0, 10.0]] }
target = { kind = "points", points = [[10.9, 11.2]] }
[[obstacles]]
center = [40.0, 40.0]
radius = 1.0
velocity = [0.5, -0.25]
""", max_steps=10, tolerance=0.01)
    result = run(sc, "eospp", seed=0, budget=Budget(generations=5))
    assert result.success and result.steps == 4
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=5))
    obs = Observation(step=0, positions=result.positions[0], targets=result.target_points,
                      obstacle_centers=result.obstacle_centers[0],
                      obstacle_radii=result.obstacle_radii, obstacle_velocities=[[0.5, -0.25]],
                      obstacle_clearance=[1.0], limits=sc.limits, bounds=sc.bounds)
    problem = planner.problem(obs)
    horizon = HorizonProblem(problem, planner.stages.guide(problem)[0], steps=5)
    xs, ys = horizon.rollout(result.levels[:1], result.headings[:1])
    predicted = np.stack([xs[:, 0], ys[:, 0]], axis=-1)  # (H + 1, N, 2)
    np.testing.assert_allclose(predicted[:5], result.positions, atol=1e-9)
    np.testing.assert_allclose(predicted[5], predicted[4], atol=1e-12)  # and stays
    for k in range(5):
        np.testing.assert_allclose(horizon.obstacle_centers_at(k), result.obstacle_centers[k],
                                   atol=1e-12)


def test_a_rollout_that_races_a_crossing_obstacle_scores_a_conflict():
    # Heading east at full speed meets an obstacle crossing northwards 3 steps ahead;
    # hovering does not: only the horizon sees it (the first step is safe either way).
    positions = np.array([[10.0, 30.0]])
    pb = StepProblem.build(positions, [[20.0, 30.0]], speed_levels=np.array([0, .75, 1.5, 2.]),
                           tau=0.2, d_uav=1.5, bounds=np.array([[0, 60.0], [0, 60.0]]),
                           obstacle_centers=[[11.6, 27.0]], obstacle_radii=[0.5],
                           obstacle_velocities=[[0.0, 3.0]], obstacle_clearance=1.0)
    race, hover = np.array([[3], [0]]), np.zeros((2, 1))
    one = HorizonProblem(pb, Guide.straight(pb.targets), steps=1).evaluate(race, hover)
    five = HorizonProblem(pb, Guide.straight(pb.targets), steps=5).evaluate(race, hover)
    assert np.all(one.violation == 0.0) and np.all(five.violation == 0.0)
    assert one.log_fitness[0] < one.log_fitness[1]  # one step ahead, racing looks best
    assert five.log_fitness[0] > five.log_fitness[1]  # five steps ahead it does not


def test_a_swarm_that_has_arrived_stays():
    sc = builtin_scenario("calm")
    targets = sc.target_positions()
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=5))
    obs = Observation(step=0, positions=targets, targets=targets,
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=[],
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=[],
                      limits=sc.limits, bounds=sc.bounds)
    plan = planner.plan(obs)
    assert plan.feasible and np.all(plan.levels == 0)


def test_obvious_candidates_hover_go_straight_and_stop_on_the_target():
    sc = builtin_scenario("calm")
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    start, targets = sc.start_positions(), sc.target_positions()
    targets = targets[GuidedPlanner.assign(start, targets)]  # as the world assigns them: no
    # two UAVs close head-on (the raw order crosses the grid, and those would yield)
    targets[0] = start[0] + [0.1, 0.0]  # UAV 0 is almost there
    obs = Observation(step=0, positions=start, targets=targets,
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=[],
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=[],
                      limits=sc.limits, bounds=sc.bounds)
    problem = planner.problem(obs)
    guide, _, heading = planner.stages.guide(problem)
    levels, headings = obvious_candidates(problem, guide, heading)
    assert np.all(levels[0] == 0)  # hover
    assert levels[1, 0] == 1 and np.all(levels[1, 1:] == 3)  # each its own best level
    assert {tuple(np.unique(row[1:])) for row in levels[2:]} == {(1,), (2,), (3,)}
    assert np.all(headings == heading[None, :])  # along the guidance heading
    # UAV 0 has arrived (it is a disc in the field now); a UAV in sight heads at its target
    k = int(np.argmax(np.hypot(*(start - start[0]).T)))  # far from UAV 0's disc
    assert np.isclose(np.cos(heading[k] - np.arctan2(*(targets[k] - start[k])[::-1])), 1.0)


SWAP_LINE = """
[swarm]
start = { kind = "points", points = [[20.0, 30.0], [40.0, 30.0]] }
target = { kind = "points", points = [[40.0, 30.0], [20.0, 30.0]] }
assignment = "fixed"
"""

SWAP_CROSS = """
[swarm]
start = { kind = "points", points = [[20.0, 30.0], [40.0, 30.0], [30.0, 20.0], [30.0, 40.0]] }
target = { kind = "points", points = [[40.0, 30.0], [20.0, 30.0], [30.0, 40.0], [30.0, 20.0]] }
assignment = "fixed"
"""


@pytest.mark.parametrize("body", [SWAP_LINE, SWAP_CROSS], ids=["head-on", "through-centre"])
def test_symmetric_swaps_resolve_without_a_safety_violation(body: str):
    sc = scenario(body, max_steps=200)
    _, m = fly(sc)
    assert m.success, m.outcome
    assert m.safety_violations == 0
    assert m.min_separation >= sc.limits.d_uav - 1e-9


def test_a_u_shaped_pocket_across_the_straight_paths_is_left_around_its_rim():
    # A U of overlapping discs opening towards the swarm: flying straight ends in the
    # pocket, where every straight-line distance to the targets has a local minimum.
    u = ([(x, 32.0) for x in np.arange(20.0, 41.0, 2.0)]
         + [(20.0, y) for y in np.arange(22.0, 32.0, 2.0)]
         + [(40.0, y) for y in np.arange(22.0, 32.0, 2.0)])
    sc = scenario("""
[swarm]
start = { kind = "grid", rows = 1, cols = 3, spacing = 3.0, center = [30.0, 12.0] }
target = { kind = "grid", rows = 1, cols = 3, spacing = 3.0, center = [30.0, 50.0] }
""" + discs(u, 1.5), max_steps=250)
    _, m = fly(sc)
    assert m.success, m.outcome
    assert m.safety_violations == 0


def test_two_large_discs_leaving_a_6_m_gap_are_passed():
    sc = scenario("""
[swarm]
start = { kind = "grid", rows = 1, cols = 3, spacing = 8.0, center = [30.0, 10.0] }
target = { kind = "grid", rows = 1, cols = 3, spacing = 8.0, center = [30.0, 50.0] }
""" + discs([(17.0, 30.0), (43.0, 30.0)], 10.0), max_steps=250)
    _, m = fly(sc)
    assert m.success, m.outcome
    assert m.safety_violations == 0


def test_a_large_swarm_runs_the_coevolution_on_the_guided_anchors():
    sc = builtin_scenario("scale-100")
    assert sc.size > ES_UP_TO
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    start, targets = sc.start_positions(), sc.target_positions()
    obs = Observation(step=0, positions=start, targets=targets[:len(start)],
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=[],
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=[],
                      limits=sc.limits, bounds=sc.bounds)
    plan = planner.plan(obs)
    assert plan.feasible
    assert isinstance(planner.stages.search_state.coevolution, CoevolutionState)


def test_the_guidance_field_is_rebuilt_only_when_the_static_obstacles_change():
    sc = builtin_scenario("calm")
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    start, targets = sc.start_positions(), sc.target_positions()

    def problem(centers, velocities):
        m = len(centers)
        return planner.problem(Observation(
            step=0, positions=start, targets=targets, obstacle_centers=centers,
            obstacle_radii=[1.0] * m, obstacle_velocities=velocities,
            obstacle_clearance=[1.0] * m, limits=sc.limits, bounds=sc.bounds))

    a = planner.stages.field(problem([[10.0, 10.0]], [[0.0, 0.0]]))
    assert planner.stages.field(problem([[10.0, 10.0]], [[0.0, 0.0]])) is a
    # a moving obstacle is not part of the field
    assert planner.stages.field(problem([[10.0, 10.0], [50.0, 50.0]],
                                 [[0.0, 0.0], [1.0, 0.0]])) is a
    assert planner.stages.field(problem([[10.0, 12.0]], [[0.0, 0.0]])) is not a


def test_the_horizon_is_a_planner_setting_read_from_the_scenario_file():
    sc = scenario(SWAP_LINE + "[planner]\nhorizon = 3\n")
    assert sc.planner.horizon == 3
    with pytest.raises(ValueError, match="horizon"):
        scenario(SWAP_LINE + "[planner]\nhorizon = 0\n")
    with pytest.raises(ValueError, match="horizon"):
        dataclasses.replace(PlannerSettings(), horizon=0)


# --- under acceleration limits (issue 13) --------------------------------------------------

ACCEL_PAIR = """
[swarm]
start = { kind = "points", points = [[10.0, 10.0], [10.0, 20.0]] }
target = { kind = "points", points = [[40.0, 25.0], [40.0, 35.0]] }
assignment = "fixed"
[dynamics]
max_acceleration = 1.0
max_turn_rate = 60.0
"""


def test_the_plant_aware_rollout_predicts_the_executed_motion_when_nothing_changes():
    # Two UAVs far from their targets (in sight, nothing in the way, no wind), already
    # moving along the line to them: the rollout's plant, commanding the same level towards
    # the target every step, is what the world flies for the plan repeated.
    sc = scenario(ACCEL_PAIR)
    world = World(sc.instantiate(np.random.default_rng(0)))
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    start = world.observe()
    aim = start.targets - start.positions
    headings = np.arctan2(aim[:, 1], aim[:, 0])
    for level in (1, 1, 3, 3):  # speed up, then ask for the top level: limits bind
        world.step(_plan(np.full(2, level), headings))
    obs = world.observe()
    assert np.all(np.hypot(*obs.velocities.T) > 0.5)  # it starts from its current velocity
    problem = planner.problem(obs)
    horizon = HorizonProblem(problem, Guide.straight(problem.targets), steps=5)
    xs, ys = horizon.rollout(np.full((1, 2), 3), headings[None, :])
    for k in range(6):
        np.testing.assert_allclose(np.column_stack([xs[k, 0], ys[k, 0]]), world.positions,
                                   atol=1e-9)
        world.step(_plan(np.full(2, 3), headings))
    speeds = np.hypot(np.diff(xs[:, 0], axis=0), np.diff(ys[:, 0], axis=0)) / 0.2  # (H, N)
    np.testing.assert_allclose(np.diff(speeds, axis=0), 0.2, atol=1e-9)  # ramps at a τ


def test_the_plant_aware_rollout_brakes_to_stop_on_the_target():
    # A UAV at the top speed 3 m from its target: the rollout brakes in time and comes to
    # rest on it (its last stopping point is the target), rather than passing it.
    pb = StepProblem.build([[10.0, 30.0]], [[13.0, 30.0]],
                           speed_levels=np.array([0, .75, 1.5, 2.]), tau=0.2, d_uav=1.5,
                           bounds=np.array([[0, 60.0], [0, 60.0]]), velocities=[[2.0, 0.0]],
                           dynamics=Dynamics(1.0))
    horizon = HorizonProblem(pb, Guide.straight(pb.targets), steps=20)
    xs, _, stops = horizon.plant_rollout(np.array([[3]]), np.zeros((1, 1)))
    assert xs.max() <= 13.0 + 1e-9
    np.testing.assert_allclose(xs[-1, 0, 0], 13.0, atol=1e-6)
    np.testing.assert_allclose(stops[-1, 0, 0], [13.0, 30.0], atol=1e-6)


def test_the_guided_planner_under_acceleration_limits_arrives_near_the_bound():
    # Four UAVs behind an obstacle on their straight paths, targets 2 m apart, 1 m/s²:
    # the guided planner with the plant-aware horizon (not the paper ES it fell back to)
    # arrives within 1.15 x the acceleration-aware bound, with no violation.
    sc = scenario("""
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 2.0, center = [10.0, 20.0] }
target = { kind = "grid", rows = 2, cols = 2, spacing = 2.0, center = [26.0, 20.0] }
[[obstacles]]
center = [18.0, 20.0]
radius = 2.0
[dynamics]
max_acceleration = 1.0
""", max_steps=200)
    result, m = fly(sc)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.infeasible_steps == 0
    assert m.steps <= 1.15 * m.lower_bound_steps, (m.steps, m.lower_bound_steps)
    flown = np.diff(result.positions, axis=0) / result.tau
    change = np.linalg.norm(np.diff(np.vstack([np.zeros((1, 4, 2)), flown]), axis=0), axis=2)
    assert change.max() <= 1.0 * result.tau + 1e-9


def _plan(levels: np.ndarray, headings: np.ndarray) -> Plan:
    speeds = np.array([0.0, 0.75, 1.5, 2.0])[levels]
    return Plan(levels=levels, headings=np.mod(headings, 2 * np.pi), speeds=speeds,
                feasible=True, generations=0, evaluations=0, message="")
# -- assignment (issue 11, item 2) ------------------------------------------------------

TWO_SIDES = """
[swarm]
start = {{ kind = "points", points = [[10.0, 20.0], [10.0, 40.0]] }}
target = {{ kind = "points", points = [[50.0, 20.0], [50.0, 40.0]] }}
{rule}
{obstacles}
"""
WALL = discs([(30.0, 1.5 + 3.0 * k) for k in range(11)], 1.5)  # x = 30, y 0..34.5


def test_the_first_plan_assigns_on_guidance_distances():
    # A wall across the lower half: both ways must pass above it, so the straight-line
    # assignment (UAV 0 to the lower target: 40 m each in a straight line) has ways of
    # 49.7 and 40 m around it, the crossed one 45.6 m each: shorter by more than the
    # hysteresis, so the first plan exchanges them.
    sc = scenario(TWO_SIDES.format(rule="", obstacles=WALL), max_steps=3)
    result, metrics = fly(sc, generations=2)
    assert np.array_equal(result.assignment[0], [0, 1])  # the world's, on straight lines
    assert np.array_equal(result.assignment[1], [1, 0])  # the first step flew the other
    assert result.assignment_rule == "auto"
    paper = run(sc.with_planner(preset="paper"), "eospp", seed=0,
                budget=Budget(generations=2))
    assert np.array_equal(paper.assignment, np.tile([0, 1], (len(paper.assignment), 1)))
    # the makespan bound does not depend on the planner's assignment
    assert compute_metrics(paper).makespan_lower_bound == metrics.makespan_lower_bound
    imposed = scenario(TWO_SIDES.format(rule='assignment = "hungarian"', obstacles=WALL),
                       max_steps=3)
    result, _ = fly(imposed, generations=2)
    assert np.array_equal(result.assignment, np.tile([0, 1], (len(result.assignment), 1)))


def test_the_paper_preset_keeps_hungarian_and_the_guided_one_assigns_makespan_first():
    from eospp.problem.assignment import assign_targets
    from eospp.world.loop import World

    sc = builtin_scenario("scale-100")
    inst = sc.instantiate(np.random.default_rng(0))
    rng = np.random.default_rng(0)
    paper = make_planner("eospp", sc.with_planner(preset="paper"), rng, Budget(generations=1))
    assert not hasattr(paper, "assign")  # the world's default: SPEC §1's Hungarian
    hungarian = World(inst).assignment
    assert np.array_equal(hungarian, assign_targets(inst.start, inst.targets))
    guided = World(inst, assign=make_planner("eospp", sc, rng, Budget(generations=1)).assign)
    way = np.linalg.norm(inst.start - inst.targets[guided.assignment], axis=1)
    paper_way = np.linalg.norm(inst.start - inst.targets[hungarian], axis=1)
    assert way.max() < paper_way.max() - 2.0  # 15.7 m against 18.0 m


def test_online_swaps_never_oscillate():
    # Two UAVs that trade places every step: each step the other assignment is shorter
    # by 25 m, far above the hysteresis. They swap once; then both keep their targets.
    sc = scenario(TWO_SIDES.format(rule="", obstacles=""))
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    from eospp.world.loop import World

    obs = World(sc.instantiate(np.random.default_rng(0))).observe()
    targets = np.array([[15.0, 30.0], [40.0, 30.0]])
    sides = (np.array([[45.0, 30.0], [10.0, 30.0]]), np.array([[10.0, 30.0], [45.0, 30.0]]))
    changes = 0
    for step in range(30):
        seen = dataclasses.replace(obs, step=step, positions=sides[step % 2], targets=targets)
        order = planner.stages.reassign(seen)
        if order is not None:
            assert np.array_equal(np.sort(order), [0, 1])
            targets = targets[order]
            changes += 1
    assert changes == 1


def test_a_dropout_reassigns_the_freed_target():
    # UAV 0 drops out at step 2; UAV 1 then takes the target UAV 0 had (31.6 m against
    # 42.4 m to its own), and arrives there.
    sc = scenario("""
[swarm]
start = { kind = "points", points = [[10.0, 10.0], [10.0, 20.0]] }
target = { kind = "points", points = [[40.0, 10.0], [40.0, 50.0]] }
[[faults.dropouts]]
uav = 0
step = 2
""")
    result, metrics = fly(sc)
    assert np.array_equal(result.assignment[0], [0, 1])
    assert np.array_equal(result.assignment[-1], [-1, 0])
    assert result.outcome == "success" and metrics.safety_violations == 0


# -- wind, queues and makespan (issue 11's "not fixed" list) ----------------------------

LEVELS = np.array([0.0, 0.75, 1.5, 2.0])
BOUNDS = np.array([[0.0, 60.0], [0.0, 60.0]])
DRIFT = np.array([0.25, 0.5])  # m/s, the `wind` scenario's


def landing(problem, levels: np.ndarray, headings: np.ndarray, drift: np.ndarray):
    """(N, 2) m: where one step of eq. (2) with a uniform drift puts the UAVs."""
    step = (problem.speed_levels[levels] * problem.tau)[:, None]
    return (problem.positions + step * np.column_stack([np.cos(headings), np.sin(headings)])
            + problem.tau * drift)


def test_crab_headings_hold_the_track_against_a_drift():
    track = np.linspace(-np.pi, np.pi, 13)
    shift = 0.2 * DRIFT  # m per step
    for length in (0.15, 0.3, 0.4):
        h = crab_headings(track, np.full(len(track), length), shift)
        ground = length * np.column_stack([np.cos(h), np.sin(h)]) + shift
        g = np.column_stack([np.cos(track), np.sin(track)])
        cross = ground[:, 0] * g[:, 1] - ground[:, 1] * g[:, 0]
        np.testing.assert_allclose(cross, 0.0, atol=1e-12)  # on the track, drift and all
        assert np.all((ground * g).sum(axis=1) > 0.0)
        # flying the track's own heading is blown off it
        plain = length * g + shift
        assert np.abs(plain[:, 0] * g[:, 1] - plain[:, 1] * g[:, 0]).max() > 0.05


def test_station_keeping_under_a_steady_drift_lands_on_the_target():
    # A UAV 6 cm from its target in the `wind` scenario's drift (0.11 m a step): the seed
    # that allows for the drift lands within the arrival band, the calm one is blown off it,
    # and the horizon ranks the first ahead of the second and of hover, even against a
    # turn (the UAV last flew downwind).
    target = np.array([[30.0, 30.0]])
    pb = StepProblem.build([[30.03, 30.05]], target, speed_levels=LEVELS, tau=0.2,
                           d_uav=1.5, bounds=BOUNDS)
    guide = Guide.straight(pb.targets)
    heading = np.arctan2(*(target - pb.positions)[0][::-1])[None]
    windy_l, windy_h = obvious_candidates(pb, guide, heading, DRIFT)
    calm_l, calm_h = obvious_candidates(pb, guide, heading)
    windy = landing(pb, windy_l[1], windy_h[1], DRIFT)
    calm = landing(pb, calm_l[1], calm_h[1], DRIFT)
    assert np.hypot(*(windy - target).T)[0] <= ARRIVED
    assert np.hypot(*(calm - target).T)[0] > ARRIVED
    downwind = np.array([np.arctan2(DRIFT[1], DRIFT[0])])
    hp = HorizonProblem(pb, guide, steps=5, drift=DRIFT, previous=downwind)
    score = hp.evaluate(np.array([windy_l[1], calm_l[1], [0]]),
                        np.array([windy_h[1], calm_h[1], [0.0]])).log_fitness
    assert score[0] < score[1] and score[0] < score[2]


def test_the_turn_in_a_drift_is_measured_on_the_ground_track():
    # Flying the crab heading that keeps last step's ground track costs no turn; flying the
    # track's own heading (the calm rule's zero turn) does, since the drift bends it.
    pb = StepProblem.build([[10.0, 30.0]], [[50.0, 30.0]], speed_levels=LEVELS, tau=0.2,
                           d_uav=1.5, bounds=BOUNDS)
    east = np.zeros(1)
    crab = crab_headings(east, np.array([0.4]), 0.2 * DRIFT)
    weights = HorizonWeights(turn=1.0, makespan=0.0)
    base = HorizonWeights(turn=0.0, makespan=0.0)
    cost = []
    for h in (crab, east):
        with_turn = HorizonProblem(pb, Guide.straight(pb.targets), steps=1, drift=DRIFT,
                                   previous=east, weights=weights)
        without = HorizonProblem(pb, Guide.straight(pb.targets), steps=1, drift=DRIFT,
                                 previous=east, weights=base)
        levels, headings = np.array([[3]]), h[None, :]
        cost.append(float(with_turn.evaluate(levels, headings).log_fitness[0]
                          - without.evaluate(levels, headings).log_fitness[0]))
    assert abs(cost[0]) < 1e-12 and cost[1] > 1e-3


def test_the_uav_with_the_farthest_to_go_moves_first():
    # Two UAVs, one 20 m and one 5 m from its target; one may move this step. The sum of
    # costs-to-go cannot tell the two choices apart, the makespan term can.
    pb = StepProblem.build([[10.0, 10.0], [10.0, 40.0]], [[30.0, 10.0], [15.0, 40.0]],
                           speed_levels=LEVELS, tau=0.2, d_uav=1.5, bounds=BOUNDS)
    levels = np.array([[3, 0], [0, 3]])  # the far one moves / the near one moves
    headings = np.zeros((2, 2))
    guide = Guide.straight(pb.targets)
    flat = HorizonProblem(pb, guide, steps=1, weights=HorizonWeights(makespan=0.0))
    first = HorizonProblem(pb, guide, steps=1)
    a, b = flat.evaluate(levels, headings).log_fitness
    assert np.isclose(a, b)
    a, b = first.evaluate(levels, headings).log_fitness
    assert a < b


def test_later_uav_conflicts_of_the_rollout_count_only_with_the_peer_weight():
    # Two UAVs flying at each other 4 m apart: the first step is safe, the straight rollout
    # collides in step 3; both re-plan before that, so by default it costs nothing.
    pb = StepProblem.build([[20.0, 30.0], [24.0, 30.0]], [[40.0, 30.0], [4.0, 30.0]],
                           speed_levels=LEVELS, tau=0.2, d_uav=1.5, bounds=BOUNDS)
    levels, headings = np.array([[3, 3]]), np.array([[0.0, np.pi]])
    guide = Guide.straight(pb.targets)
    default = HorizonProblem(pb, guide, steps=5).evaluate(levels, headings)
    alone = HorizonProblem(pb, guide, steps=1).evaluate(levels, headings)
    counted = HorizonProblem(pb, guide, steps=5, weights=HorizonWeights(peer=1.0)
                             ).evaluate(levels, headings)
    assert default.violation[0] == 0.0
    assert counted.log_fitness[0] > default.log_fitness[0] + 1.0
    assert default.log_fitness[0] < alone.log_fitness[0] + 1.0  # stage costs only


def test_a_queue_at_a_gap_makes_progress():
    # `narrow-gap`: nine UAVs through a 2.5 m band. Waiting for conflicts between the
    # straight rollouts of UAVs that would merge took 154 steps at this budget; CBF, which
    # does not wait, takes 109 (docs/comparison.md).
    sc = builtin_scenario("narrow-gap")
    _, m = fly(sc, generations=5)
    assert m.success, m.outcome
    assert m.safety_violations == 0
    assert m.steps <= 125


def test_in_a_drift_a_uav_with_time_to_spare_paces_itself_to_arrive_with_the_last():
    # Two UAVs in the `wind` drift, 20 m and 5 m from their targets: the far one needs the
    # top level, the near one a slower level that still lands it before the far one (it
    # would otherwise keep station, turning every step, for most of the far one's flight).
    pb = StepProblem.build([[10.0, 10.0], [10.0, 40.0]], [[30.0, 10.0], [15.0, 40.0]],
                           speed_levels=LEVELS, tau=0.2, d_uav=1.5, bounds=BOUNDS)
    guide = Guide.straight(pb.targets)
    cost = np.hypot(*(pb.targets - pb.positions).T)
    heading = np.zeros(2)
    shift = 0.2 * DRIFT
    pace = paced_levels(pb, guide, cost, heading, shift)
    assert pace[0] == 3 and 0 < pace[1] < 3
    lengths = LEVELS * 0.2
    g = np.array([1.0, 0.0])
    progress = [g @ shift + np.sqrt(s * s - (shift @ shift - (g @ shift) ** 2))
                for s in lengths[[pace[1], 3]]]
    assert cost[1] / progress[0] <= cost[0] / progress[1]  # paced, still not the last
    hp = HorizonProblem(pb, guide, steps=5, drift=DRIFT, pace=pace)
    crab = crab_headings(heading, lengths[[3, 3]], shift)
    paced = crab_headings(heading, lengths[pace], shift)
    score = hp.evaluate(np.array([[3, 3], pace]), np.array([crab, paced])).log_fitness
    assert score[1] < score[0]
    # calm: no pace, the seeds fly the top level
    levels, _ = obvious_candidates(pb, guide, heading)
    assert np.all(levels[1] == 3)


def test_uavs_closing_head_on_yield_and_others_do_not():
    # a head-on pair 6 m apart, one flying the same way behind another, one that has arrived
    positions = np.array([[20.0, 30.0], [26.0, 30.0], [20.0, 10.0], [23.0, 10.0],
                          [40.0, 50.0], [44.0, 50.0]])
    targets = np.array([[40.0, 30.0], [0.0, 30.0], [50.0, 10.0], [53.0, 10.0],
                        [60.0, 50.0], [44.0, 50.0]])
    assert yield_right(positions, targets, 1.5).tolist() == [True, True, False, False,
                                                             False, False]



def test_a_crowded_crossing_in_sight_is_yielded_to_from_afar_a_sparse_one_is_not():
    # 16 UAVs on a circle of 20 m, each to the point 22 m out opposite: 11 close on each
    # head-on, so the crossing's disc (a yield_spacing arc each) is wider than the near
    # rule's roundabout, and each turns to pass tangent to it from its nearest far partner,
    # 67.5 degrees round (beyond yield_range, within yield_ahead)
    guidance = Guidance()

    def ring_of(count: int) -> tuple[np.ndarray, np.ndarray]:
        a = 2 * np.pi * np.arange(count) / count
        unit = np.column_stack([np.cos(a), np.sin(a)])
        return 30.0 + 20.0 * unit, 30.0 - 22.0 * unit

    positions, targets = ring_of(16)
    turn = guidance.yield_angles(positions, targets, 1.5)
    radius = 11 * guidance.yield_spacing * 1.5 / (2 * np.pi)  # m
    half = 20.0 * np.sin(np.radians(67.5) / 2)  # m, half the way to that partner
    assert radius > 0.5 * (guidance.yield_range + 1.0) * 1.5
    assert np.allclose(turn, np.arcsin(radius / half))
    assert np.all(turn < guidance.yield_angle)
    assert yield_right(positions, targets, 1.5).all()
    # out of sight of their targets (walls between): no far turn; nor without the far rule
    assert not guidance.yield_angles(positions, targets, 1.5, np.zeros(16, dtype=bool)).any()
    assert not Guidance(yield_ahead=0.0).yield_angles(positions, targets, 1.5).any()
    assert not Guidance(yield_ahead_up_to=15).yield_angles(positions, targets, 1.5).any()
    # 8 on the same circle: 5 close on each, the near rule's roundabout is wide enough
    assert not guidance.yield_angles(*ring_of(8), 1.5).any()


def test_the_far_turn_with_a_spread_takes_a_ring_not_two_facing_groups():
    # a wide arc (4.5 d_uav, a decentralised UAV's) turns two facing groups of 8 from afar,
    # and a ring of 16; with yield_spread only the ring, whose partners' ways spread
    a = 2 * np.pi * np.arange(16) / 16
    unit = np.column_stack([np.cos(a), np.sin(a)])
    ring, across = 30.0 + 20.0 * unit, 30.0 - 22.0 * unit
    group = np.array([[x, y] for x in (10.0, 12.5, 15.0, 17.5) for y in (28.0, 30.5)])
    other = group + np.array([30.0, 0.0])  # m, 30 m east
    facing, swapped = np.vstack([group, other]), np.vstack([other, group])
    wide = Guidance(yield_spacing=4.5)
    spread = Guidance(yield_spacing=4.5, yield_spread=np.pi / 4)
    assert wide.yield_angles(facing, swapped, 1.5).any()
    assert not spread.yield_angles(facing, swapped, 1.5).any()
    assert np.array_equal(spread.yield_angles(ring, across, 1.5),
                          wide.yield_angles(ring, across, 1.5))
    assert (spread.yield_angles(ring, across, 1.5) > 0.0).all()


def test_a_lone_head_on_pair_turns_only_when_near():
    # 20 m apart: beyond yield_range (9 m), and two need no wider roundabout than the near
    # rule's; 6 m apart: the near rule's full turn, in sight of the targets or not
    guidance = Guidance()
    targets = np.array([[50.0, 30.0], [10.0, 30.0]])
    far = np.array([[20.0, 30.0], [40.0, 30.0]])
    assert not guidance.yield_angles(far, targets, 1.5).any()
    close = np.array([[27.0, 30.0], [33.0, 30.0]])
    assert np.allclose(guidance.yield_angles(close, targets, 1.5, np.array([False, False])),
                       guidance.yield_angle)

def ring(count: int, radius: float) -> str:
    return f"""
[swarm]
start = {{ kind = "circle", count = {count}, radius = {radius}, center = [30, 30] }}
target = {{ kind = "circle", radius = {radius}, center = [30, 30], rotation = 180.0 }}
assignment = "fixed"
"""


@pytest.mark.parametrize("count", [2, 6], ids=["head-on pair", "ring of 6"])
def test_a_ring_to_antipodes_turns_into_a_roundabout(count: int):
    # Every UAV yields to its right, so each passes the centre with it on its left: the
    # sign of (start − c) × (p − c) where it comes closest to the centre c is the same for
    # all. Without the rule the ring of 6 jams at the centre and passes it on both sides.
    sc = scenario(ring(count, 10.0), max_steps=200)
    result, m = fly(sc)
    assert m.success, m.outcome
    assert m.safety_violations == 0
    assert m.min_separation >= sc.limits.d_uav - 1e-9
    pos = np.asarray(result.positions)  # (T, N, 2) m
    rel = pos - np.array([30.0, 30.0])
    closest = np.argmin(np.hypot(rel[..., 0], rel[..., 1]), axis=0)
    at = rel[closest, np.arange(count)]
    side = rel[0, :, 0] * at[:, 1] - rel[0, :, 1] * at[:, 0]
    assert np.all(side > 0.0), side
    assert m.steps <= 54  # straight at 2 m/s: 50 steps; the pair takes 53 (51 without
    # the rule: it yields early), the ring of 6 54 (58 without)
