"""The guided planner's set-up within the deadline: a piece that would not fit is deferred
and done on a later step, and the plan is valid and checked either way. A fake clock that
advances a fixed tick per reading, and fixed cost predictions: no timing in these tests."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import pytest

from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.filling import Filling, FillState
from eospp.planners.guided import GuidedPlanner
from eospp.planners.stages.assign import Assign
from eospp.planners.stages.guide import GuideState
from eospp.problem.guidance import GraphBuild, GuidanceField
from eospp.problem.step import StepProblem
from eospp.scenario import builtin_scenario
from eospp.world.loop import World
from eospp.world.registry import make_planner

if TYPE_CHECKING:
    from conftest import FakeClock  # the `fake_clock` fixture's class

DEFER_LIMIT = Assign().defer_limit
TICK = 1e-6  # s, what each reading of the fake clock advances it by


def planner_and_world(name: str = "narrow-gap") -> tuple[GuidedPlanner, World]:
    sc = builtin_scenario(name)
    # a time budget (so set-up is deadline-aware) that the counted limit ends first
    planner = make_planner("eospp", sc, np.random.default_rng(0),
                           Budget(seconds=0.005, generations=2))
    assert isinstance(planner, GuidedPlanner)
    # fixed predictions, s: nothing below depends on how fast this machine is
    planner.stages.schedule.unit = {"build": 0.0, "solve": 0.0, "resolve": 0.0, "swaps": 0.0}
    # the warm-up model the decay stops at
    planner.stages.schedule.calibrated = dict(planner.stages.schedule.unit)
    return planner, World(sc.instantiate(np.random.default_rng(0)),
                          assign=planner.assign, planner_assigns=True)


def checked(planner: GuidedPlanner, observation: Observation, plan: Plan) -> None:
    """The plan is a valid command and its feasibility is the step problem's verdict."""
    n_levels = len(observation.limits.speed_levels)
    assert plan.levels.shape == plan.headings.shape == (len(observation.positions),)
    assert np.all((plan.levels >= 0) & (plan.levels < n_levels))
    assert np.all(np.isfinite(plan.headings))
    assert np.all((plan.headings >= 0.0) & (plan.headings < 2.0 * np.pi))
    targets = observation.targets if plan.assignment is None else \
        observation.targets[plan.assignment]
    problem = planner.problem(dataclasses.replace(observation, targets=targets))
    verdict = problem.evaluate(plan.levels[None, :], plan.headings[None, :])
    assert bool(verdict.feasible[0]) == plan.feasible


def deadline(clock: FakeClock, seconds: float) -> Deadline:
    return Deadline(clock, clock.now + seconds)


def test_a_re_solve_that_does_not_fit_waits_for_a_step_where_it_does(fake_clock):
    planner, world = planner_and_world()
    planner.stages.schedule.seconds["resolve"] = 1.0  # s predicted, more than the step has
    clock = fake_clock(TICK)
    first = world.observe()
    plan = planner._plan(first, deadline(clock, 0.5))
    assert planner.stages.assign_state.resolve  # deferred: the world's assignment stands this step
    assert plan.assignment is None
    checked(planner, first, plan)
    world.step(plan)
    second = world.observe()
    plan = planner._plan(second, deadline(clock, 10.0))  # room now
    assert not planner.stages.assign_state.resolve
    seconds = planner.stages.schedule.seconds
    assert "resolve" in seconds and seconds["resolve"] < 1.0
    checked(planner, second, plan)


def test_a_deferred_piece_predicts_less_each_step_so_a_stale_measurement_does_not_bar_it(
        fake_clock):
    planner, world = planner_and_world()
    planner.stages.schedule.seconds["resolve"] = 1.0
    clock = fake_clock(TICK)
    observation = world.observe()
    planner._plan(observation, deadline(clock, 0.5))
    assert planner.stages.schedule.seconds["resolve"] == 0.9


def test_a_re_solve_no_step_holds_gives_way_to_the_swaps_after_the_defer_limit(fake_clock):
    # 3d-scale-1000's re-solve (1,000 x 1,000 times) once ran at step 40, 681 ms into a
    # 0.2 s step, after the decay had shrunk its prediction 40 times: it never runs; after
    # DEFER_LIMIT steps the planner stops waiting for it (the world's assignment stands and
    # the swaps improve it every step)
    planner, world = planner_and_world()
    # s, the model's for 9 UAVs: more than any step holds
    planner.stages.schedule.unit["resolve"] = planner.stages.schedule.calibrated["resolve"] = 1.0
    clock = fake_clock(TICK)
    for step in range(DEFER_LIMIT + 10):
        observation = world.observe()
        plan = planner._plan(observation, deadline(clock, 0.5))
        assert planner.stages.assign_state.resolve == (step < DEFER_LIMIT - 1)
        if planner.stages.assign_state.resolve:
            assert plan.assignment is None
        assert planner.stages.schedule.seconds["resolve"] >= 1.0  # it never ran
        checked(planner, observation, plan)
        world.step(plan)
    assert "swaps" in planner.stages.schedule.seconds  # the swap pass ran once it stopped waiting


def test_without_a_time_limit_every_piece_runs_on_the_first_step():
    planner, world = planner_and_world()
    # never fits a time limit; a counted budget has none
    planner.stages.schedule.seconds["resolve"] = 1e9
    observation = world.observe()
    planner._plan(observation, Deadline.never())
    assert not planner.stages.assign_state.resolve
    stages = planner.stages
    assert stages.assign_state.field is not None and stages.guide_state.field is not None
    # the planning field took over the assignment field's graph (same discs)
    assert planner.stages.guide_state.field._geom is planner.stages.assign_state.field._geom


def test_a_field_whose_shortest_paths_do_not_fit_is_solved_over_steps(fake_clock):
    planner, world = planner_and_world()
    observation = world.observe()
    problem = planner.problem(observation)
    per = 0.02 / 28 ** 2  # s per target and disc²: 20 ms a target here
    planner.stages.schedule.unit["solve"] = per
    planner.stages.schedule.floor_es = 0.0
    clock = fake_clock(TICK)
    assert planner.stages.field(problem, deadline(clock, 0.05)) is None  # straight lines meanwhile
    pending = planner.stages.guide_state.pending
    assert pending is not None and planner.stages.guide_state.field is None
    solved = len(problem.targets) - pending.unsolved().size
    assert 0 < solved < len(problem.targets)
    # (re-measured on the fake clock: keep the prediction)
    planner.stages.schedule.unit["solve"] = per
    for _ in range(10):
        field = planner.stages.field(problem, deadline(clock, 0.05))
        planner.stages.schedule.unit["solve"] = per
        if field is not None:
            break
    assert field is pending and not field.unsolved().size
    assert planner.stages.guide_state.field is field and planner.stages.guide_state.pending is None


def _tight_blocks(count: int) -> StepProblem:
    """`count` 3 x 3 target grids at 2 m (tight for d_uav 1.5), 12 m apart, UAVs below."""
    block = 2.0 * np.array([[c, r] for r in range(3) for c in range(3)], dtype=float)
    targets = np.vstack([block + np.array([10.0 + 12.0 * k, 60.0]) for k in range(count)])
    return StepProblem.build(
        targets - np.array([0.0, 40.0]), targets, speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2,
        d_uav=1.5, bounds=np.array([[0.0, 12.0 * count + 20.0], [0.0, 100.0]]),
        obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 2)))


def test_the_filling_expands_the_clusters_that_fit_and_the_rest_on_later_steps(fake_clock):
    problem = _tight_blocks(6)
    filling = Filling()
    *_, whole = filling.step(problem, FillState())  # no deadline: every cluster now
    assert len(whole.clusters) == 6
    clock = fake_clock(TICK)
    targets, formation, state = filling.step(problem, FillState(),
                                             deadline(clock, 0.0))  # no time at all
    assert targets is problem.targets and formation is None
    assert state.is_current(problem.targets) and len(state.pending) == 6
    steps = 0
    while state.pending:  # a few clock readings a step: a cluster or two each
        *_, state = filling.step(problem, state, deadline(clock, 4 * TICK))
        steps += 1
        assert steps < 50
    assert steps > 1
    assert [c.members.tolist() for c in state.clusters] == \
        [c.members.tolist() for c in whole.clusters]
    for mine, theirs in zip(state.clusters, whole.clusters, strict=True):
        np.testing.assert_array_equal(mine.expanded, theirs.expanded)


def test_the_planner_s_filling_keeps_the_es_share_of_the_step(fake_clock):
    planner, _ = planner_and_world("calm")
    problem = _tight_blocks(3)
    planner.stages.schedule.floor_es = 0.4  # s: the ES needs that much of the step
    clock = fake_clock(TICK)
    targets, _ = planner.stages._filling_step(problem, deadline(clock, 0.3))
    assert targets is problem.targets and len(planner.stages.fill_state.pending) == 3
    planner.stages._filling_step(problem, deadline(clock, 10.0))
    assert not planner.stages.fill_state.pending and len(planner.stages.fill_state.clusters) == 3


def _forty(targets: np.ndarray) -> StepProblem:
    """40 UAVs (above ES_UP_TO: the field in sorted target order) on a line, one disc."""
    positions = np.column_stack([np.linspace(5.0, 95.0, 40), np.full(40, 10.0)])
    return StepProblem.build(
        positions, targets, speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 100.0], [0.0, 100.0]]),
        obstacle_centers=np.array([[50.0, 40.0]]), obstacle_radii=np.array([5.0]),
        obstacle_velocities=np.zeros((1, 2)))


def test_a_stale_field_steers_each_uav_at_its_own_target_or_not_at_all(fake_clock):
    # A new target set whose shortest paths do not fit the step: the last field (sorted,
    # for the old targets) must not steer UAV i at the old set's i-th target.
    planner, _ = planner_and_world()
    planner.stages.schedule.floor_es = 0.0
    rng = np.random.default_rng(1)
    old = np.column_stack([rng.uniform(5.0, 95.0, 40), np.full(40, 80.0)])
    new = np.column_stack([rng.uniform(5.0, 95.0, 40), np.full(40, 60.0)])
    clock = fake_clock(TICK)
    stages = planner.stages
    assert stages.field(_forty(old), deadline(clock, 10.0)) is stages.guide_state.field
    # s a target: the new field cannot be solved this step
    planner.stages.schedule.unit["solve"] = 1.0
    problem = _forty(new)
    _, cost, _ = planner.stages.guide(problem, None, deadline(clock, 0.05))
    assert planner.stages.guide_state.pending is not None  # deferred
    np.testing.assert_array_equal(cost, np.hypot(*(new - problem.positions).T))
    # the same target points, another UAV order (a swap): queried by target point
    swapped = old[::-1]
    problem = _forty(swapped)
    _, cost, heading = planner.stages.guide(problem, None, deadline(clock, 0.05))
    truth = GuidanceField.build(swapped, problem.obstacle_centers,
                                problem.obstacle_radii + problem.obstacle_clearance,
                                problem.bounds, inflation=0.5 * problem.delta)
    want_cost, want_heading = truth.cost_and_direction(problem.positions)
    np.testing.assert_allclose(cost, want_cost, rtol=1e-9)
    np.testing.assert_allclose(heading, want_heading, atol=1e-9)


SOLVE_COST = 1e-3  # s of the fake clock each target's shortest paths take (the model: 0)


@pytest.fixture
def slow_solves(monkeypatch):
    """A fake clock on which every target's shortest-path solve takes SOLVE_COST s: a
    machine far slower than the planner's model says (it predicts no cost)."""
    from conftest import FakeClock

    clock = FakeClock(TICK)
    solve = GuidanceField.solve

    def timed(field: GuidanceField, index) -> None:
        todo = np.intersect1d(np.asarray(index).reshape(-1), field.unsolved())
        solve(field, index)
        clock.now += SOLVE_COST * todo.size

    monkeypatch.setattr(GuidanceField, "solve", timed)
    return clock


def _spread(n: int, discs: int = 5) -> StepProblem:
    """n UAVs on a square grid (3 m) below their targets (4 m grid), a row of `discs` discs
    (1 m) between."""
    side = int(np.ceil(np.sqrt(n)))
    grid = np.array([[c, r] for r in range(side) for c in range(side)], dtype=float)[:n]
    width = 4.0 * side + 20.0
    return StepProblem.build(
        10.0 + 3.0 * grid, 10.0 + 4.0 * grid + np.array([0.0, 3.0 * side + 10.0]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, width], [0.0, width + 3.0 * side + 10.0]]),
        obstacle_centers=np.column_stack([np.linspace(10.0, width - 10.0, discs),
                                          np.full(discs, 3.0 * side + 15.0)]),
        obstacle_radii=np.full(discs, 1.0), obstacle_velocities=np.zeros((discs, 2)))


@pytest.mark.parametrize("n", [1_000, 10_000])
def test_shortest_paths_slower_than_predicted_are_cut_part_way_and_resumed(n: int, slow_solves):
    # the model predicts the new field's shortest paths cost nothing, each takes 1 ms: they
    # are cut where the step's deadline falls, and go on over the next steps, the last
    # field (here straight lines) steering meanwhile; no step ends past its deadline
    planner, _ = planner_and_world()
    schedule = planner.stages.schedule
    schedule.floor_es = 0.01  # s the rest of the step needs
    problem = _spread(n)
    clock, budget, steps = slow_solves, 0.05, 0
    while True:
        step = deadline(clock, budget)
        field = planner.stages.field(problem, step)
        assert clock.now <= step.end - schedule.floor_es  # the rest of the step still fits
        pending = planner.stages.guide_state.pending
        steps += 1
        if field is not None:
            break
        assert pending is not None and 0 < pending.n_solved < n  # cut part-way
        assert steps < 2 * n * SOLVE_COST / (budget - schedule.floor_es)
    assert steps > 1 and not field.unsolved().size and planner.stages.guide_state.field is field


def test_a_step_whose_assignment_field_solves_slower_than_predicted_ends_by_its_deadline(
        slow_solves):
    # scale-1000-obstacles: the assign stage's field (1,000 targets round 50 pillars) was
    # solved at once whenever the model said it fitted; 1 ms a target on this clock, a
    # step of 0.2 s would end a second late. Cut part-way, the step ends in time, flies
    # the cheap layer's plan, and the next steps go on with the rest
    planner, world = planner_and_world("scale-1000-obstacles")
    clock = slow_solves
    solved = []
    for _ in range(2):
        observation = world.observe()
        step = deadline(clock, 0.2)
        plan = planner._plan(observation, step)
        assert clock.now <= step.end
        field = planner.stages.assign_state.field
        assert field is not None and 0 < field.n_solved < len(observation.targets)
        solved.append(field.n_solved)
        checked(planner, observation, plan)
        assert (plan.levels > 0).any()
        world.step(plan)
    assert solved[1] > solved[0]


def _behind_a_building(n: int) -> StepProblem:
    """n UAVs on a 3 m grid at 10 m up, their targets (a 4 m grid) behind a building as
    tall as the workspace (no way over it)."""
    side = int(np.ceil(np.sqrt(n)))
    grid = np.array([[c, r] for r in range(side) for c in range(side)], dtype=float)[:n]
    width = 4.0 * side + 20.0
    start = np.column_stack([10.0 + 3.0 * grid, np.full(n, 10.0)])
    target = np.column_stack([10.0 + 4.0 * grid + np.array([0.0, 3.0 * side + 30.0]),
                              np.full(n, 10.0)])
    return StepProblem.build(
        start, target, speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, width], [0.0, width + 3.0 * side + 30.0], [0.0, 40.0]]),
        obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 3)),
        cylinder_centers=np.array([[0.5 * width, 3.0 * side + 20.0]]),
        cylinder_radii=np.array([0.3 * width]), cylinder_z=np.array([[0.0, 40.0]]))


@pytest.mark.parametrize("n", [1_000, 10_000])
def test_the_3d_field_s_shortest_paths_are_cut_part_way_and_resumed(n: int, slow_solves):
    # the buildings' footprint field for a new target set: its shortest paths were solved
    # inside the step's queries, all at once; now as the deadline leaves, the UAVs aiming
    # straight at their targets meanwhile, and the field steers once every one is solved
    planner, _ = planner_and_world()
    schedule = planner.stages.schedule
    schedule.floor_es = 0.01  # s the rest of the step needs
    guidance, problem = planner.stages.guidance, _behind_a_building(n)
    clock, budget, state, steps = slow_solves, 0.05, GuideState(), 0
    while True:
        step = deadline(clock, budget)
        anchors, _, state = guidance.anchors_3d(problem, state, step, schedule)
        assert clock.now <= step.end - schedule.floor_es  # the rest of the step still fits
        steps += 1
        if state.pending is None:
            break
        assert 0 < state.pending.n_solved < n and state.field is None  # cut part-way
        np.testing.assert_array_equal(anchors, problem.targets)  # straight meanwhile
        assert steps < 2 * n * SOLVE_COST / (budget - schedule.floor_es)
    assert steps > 1 and state.field is not None and not state.field.unsolved().size
    assert not np.array_equal(anchors, problem.targets)  # round the building now


GRAPH_COST = 5e-5  # s of the fake clock each bitangent candidate of a field's graph takes


@pytest.fixture
def slow_graphs(monkeypatch, slow_solves):
    """`slow_solves`' clock, on which a field's graph also takes GRAPH_COST s a unit of its
    work (`GraphBuild.advance`) while the model predicts none."""
    clock = slow_solves
    advance = GraphBuild.advance

    def timed(graph: GraphBuild, units: int) -> bool:
        before = graph.remaining
        out = advance(graph, units)
        clock.now += GRAPH_COST * (before - graph.remaining)
        return out

    monkeypatch.setattr(GraphBuild, "advance", timed)
    return clock


@pytest.mark.parametrize("n", [1_000, 10_000])
def test_a_field_s_graph_slower_than_predicted_is_cut_part_way_and_resumed(n: int,
                                                                          slow_graphs):
    # 40 discs, 3,120 bitangent candidates of 50 us each: 0.16 s of graph, 0.04 s a step
    # for it; the graph is cut where the step's deadline falls and goes on over the next
    # steps (straight lines meanwhile), then its shortest paths likewise
    planner, _ = planner_and_world()
    schedule = planner.stages.schedule
    schedule.floor_es = 0.01  # s the rest of the step needs
    problem = _spread(n, discs=40)
    clock, budget, steps, left = slow_graphs, 0.05, 0, []
    while planner.stages.guide_state.pending is None:
        step = deadline(clock, budget)
        field = planner.stages.field(problem, step)
        assert clock.now <= step.end - schedule.floor_es  # the rest of the step still fits
        assert field is None  # straight lines while the graph is built
        steps += 1
        assert steps < 10
        left += [g.remaining for g in schedule.graphs]
    assert steps > 2 and left == sorted(left, reverse=True) and 0 < left[0] < 4 * 780
    assert not schedule.graphs  # taken over by the field
    pending = planner.stages.guide_state.pending
    whole = GuidanceField.build(pending.targets, problem.obstacle_centers,
                                problem.obstacle_radii + problem.obstacle_clearance,
                                problem.bounds, inflation=0.5 * problem.delta, eager=False)
    for mine, theirs in zip(pending._geom, whole._geom, strict=True):
        assert np.array_equal(mine, theirs)  # the one-go graph, bit for bit


def test_the_schedule_keeps_the_seconds_of_the_graphs_it_holds_only(slow_graphs):
    # three disc sets, each graph cut part-way: the oldest is evicted (GRAPHS at once) and
    # its seconds with it, so the seconds held are the held graphs' and no id of a freed
    # graph lingers for a new one to inherit
    planner, _ = planner_and_world()
    schedule = planner.stages.schedule
    schedule.floor_es = 0.01
    problem = _spread(100, discs=40)
    for k in range(3):
        centers = problem.obstacle_centers + np.array([0.0, 0.1 * k])
        field = schedule.build_field(deadline(slow_graphs, 0.05), problem.targets, centers,
                                     problem.obstacle_radii, problem.bounds, 0.5, None)
        assert field is None  # cut part-way
    assert len(schedule.graphs) == 2
    assert set(schedule.graph_seconds) == {id(g) for g in schedule.graphs}
    assert all(s > 0.0 for s in schedule.graph_seconds.values())


def test_a_step_whose_rest_alone_overruns_the_budget_still_builds_and_solves_its_field(
        slow_graphs):
    # 1,000 UAVs on 2 ms of CPU: the rest of the step (building the step problem, the
    # cheap layer) measured longer than the whole budget, so no set-up piece ever fitted
    # and scale-1000-obstacles flew straight lines into its pillars for 500 steps. Each
    # step now gives the field's graph and its shortest paths PROGRESS of the budget, by
    # the step's deadline
    planner, _ = planner_and_world()  # a 5 ms budget
    schedule = planner.stages.schedule
    schedule.floor_es = 1.0  # s: the rest of the step alone is longer than the budget
    problem = _spread(100, discs=20)  # 760 candidates (38 ms), 100 solves (0.1 s)
    clock, field, steps = slow_graphs, None, 0
    while field is None:
        step = deadline(clock, 0.005)
        planner.stages.begin(step)
        field = planner.stages.field(problem, step)
        planner.stages.field(problem, step)  # a second piece of the step: no more time
        assert clock.now <= step.end
        steps += 1
        assert steps < 300
    # 0.138 s of work at PROGRESS x 5 ms = 1.25 ms a step, shared by the step's pieces
    assert 0.138 / 0.00125 <= steps < 1.2 * 0.138 / 0.00125 and not field.unsolved().size
    assert planner.stages.guide_state.field is field


def test_the_planning_field_is_the_assignment_s_when_their_discs_and_targets_agree(
        slow_solves):
    # scale-1000-obstacles (above `es_up_to`: the planning field on the sorted targets,
    # no settled discs): its planning field and the assignment's are one field, solved
    # once; as two, the assignment's was solved first and the planning one's 1,000
    # shortest paths waited, the swarm steering by straight lines for 270 steps on 30 ms
    planner, world = planner_and_world("scale-1000-obstacles")
    observation = world.observe()
    planner._plan(observation, deadline(slow_solves, 0.2))
    stages = planner.stages
    assert stages.assign_state.field is not None
    assert stages.guide_state.pending is stages.assign_state.field
