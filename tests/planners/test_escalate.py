"""The escalate stage: a stalled swarm escalates in levels and returns to normal on
progress; its last level (one UAV at a time along its geodesic around the others, held)
brings built symmetric deadlocks home with no safety violation; runs that make progress
never escalate."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.filling import in_sight
from eospp.planners.guided import GuidedPlanner, GuidedStages
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.assign import AssignState
from eospp.planners.stages.escalate import EscalateState, Escalation, Level
from eospp.planners.stages.escape import EscapeState
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics, result_summary
from eospp.results.storage import load_result, write_run
from eospp.scenario import builtin_scenario
from eospp.scenario.families import generate
from eospp.scenario.reader import scenario_from_dict
from eospp.world.loop import run, simulate
from eospp.world.registry import make_planner

LIMITS = {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, 2.0], "d_uav": 1.5, "d_obs": 1.0}


def _wall(y: float, x0: float, x1: float, r: float = 1.0) -> list[dict]:
    """Touching discs of radius r along y from x0 to x1 (centres), m."""
    return [{"center": [float(x), y], "radius": r} for x in np.arange(x0, x1 + 1e-9, 2 * r)]


def _scenario(name: str, start: list, target: list, obstacles: list, side: float,
              max_steps: int = 900):
    return scenario_from_dict({
        "name": name, "workspace": {"bounds": [[0.0, side], [0.0, side]]},
        "swarm": {"start": {"kind": "points", "points": start},
                  "target": {"kind": "points", "points": target}, "assignment": "fixed"},
        "limits": LIMITS, "obstacles": obstacles,
        "run": {"max_steps": max_steps, "arrival_tolerance": 0.25,
                "collision_distance": 0.5}})


def head_on_corridor():
    """Two UAVs head-on through a corridor 14 m long with room for one (the walls'
    clearance leaves a free band 2 m wide), each to a target beside the other's start."""
    walls = _wall(16.0, 13.0, 27.0) + _wall(22.0, 13.0, 27.0)
    return _scenario("head-on-corridor", [[5.0, 19.0], [35.0, 19.0]],
                     [[35.0, 24.0], [5.0, 14.0]], walls, 40.0)


def narrow_corridor():
    """Two UAVs head-on through a corridor 14 m long whose free band is 1 m wide: they
    cannot pass each other inside it (d_uav = 1.5 m)."""
    walls = _wall(16.5, 13.0, 27.0) + _wall(21.5, 13.0, 27.0)
    return _scenario("narrow-corridor", [[5.0, 19.0], [35.0, 19.0]],
                     [[35.0, 24.0], [5.0, 14.0]], walls, 40.0)


def cross_swap():
    """Four UAVs swapping through a cross of two corridors 2 m wide (the blocks'
    clearance off): each to beyond the end of the arm opposite."""
    block = []
    for cx, cy in ((14.0, 14.0), (26.0, 14.0), (14.0, 26.0), (26.0, 26.0)):
        block.append({"center": [cx, cy], "radius": 4.0})
    return _scenario("cross-swap", [[20.0, 4.0], [36.0, 20.0], [20.0, 36.0], [4.0, 20.0]],
                     [[20.0, 39.0], [1.0, 20.0], [20.0, 1.0], [39.0, 20.0]], block, 40.0)


def forced(stall_steps: int = 1, level_steps: int = 1) -> Escalation:
    """An escalation that climbs to the sequential level after a few steps of no progress,
    to test that level."""
    return Escalation(stall_steps=stall_steps, level_steps=level_steps)


def small_zigzag():
    """The first zigzag of `eospp scenarios generate zigzag --seed 0` with a 1 x 3 swarm."""
    data, _ = next(iter(generate("zigzag", 1, 0)))
    for end in ("start", "target"):
        data["swarm"][end].update(rows=1, cols=3)
    return scenario_from_dict(data)


def fly(scenario, escalation: Escalation, generations: int = 5, seed: int = 0,
        level: Level = Level.NORMAL):
    """A run of the default planner with these escalation parameters, from `level`."""
    settings = PlannerSettings()
    budget = Budget(generations=generations)
    rng = np.random.default_rng(seed)
    stages = GuidedStages(settings, budget, rng, escalation=escalation)
    instance = scenario.instantiate(np.random.default_rng(seed))
    stages.escalate_state = EscalateState(level=int(level), size=len(instance.start))
    planner = GuidedPlanner(settings, budget, rng, stages)
    return simulate(instance, planner, rng=np.random.default_rng(seed + 1), seed=seed)


def _two_abreast() -> StepProblem:
    """Two UAVs 10 m apart, each 20 m from its target straight ahead, no obstacles."""
    return StepProblem.build(
        np.array([[10.0, 10.0], [20.0, 10.0]]), np.array([[10.0, 30.0], [20.0, 30.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))


def test_a_swarm_that_makes_no_progress_climbs_the_levels_and_returns_to_normal_on_progress():
    problem = _two_abreast()
    stage, state = Escalation(stall_steps=3, level_steps=2, progress=0.5), EscalateState()
    stuck = np.array([20.0, 20.0])
    levels = []
    for _ in range(12):
        state = stage.watch(problem, stuck, state)
        levels.append(state.level)
    # step 1 sets the least value; 3 steps without progress: priority, then a level every 2
    assert levels == [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5]
    assert (state.stalls, state.escalations) == (1, 5)
    before = EscalateState(level=int(Level.ONE_WAY), best=40.0, size=2,
                           targets=problem.targets)
    after = stage.watch(problem, np.array([19.0, 20.0]), before)
    assert after.level == Level.NORMAL and after.best == 39.0
    kept = stage.watch(problem, np.array([19.0, 20.0]),
                       dataclasses.replace(before, level=int(Level.SEQUENTIAL)))
    assert kept.level == Level.SEQUENTIAL  # the last level is kept to the end
    # new targets (a swap, the filling's contraction) start the count again
    moved = dataclasses.replace(problem, targets=problem.targets + 0.5)
    fresh = stage.watch(moved, stuck, dataclasses.replace(state, level=int(Level.PRIORITY)))
    assert (fresh.since, fresh.at_level, fresh.best) == (0, 0, 40.0)
    assert stage.watch(moved, stuck, fresh).level == Level.PRIORITY  # no climb yet


def test_a_stall_that_comes_back_resumes_above_the_level_that_brought_progress():
    problem = _two_abreast()
    stage = Escalation(stall_steps=3, level_steps=2, progress=0.5)
    state = EscalateState(level=int(Level.SUBGOAL), best=40.0, size=2,
                          targets=problem.targets)
    state = stage.watch(problem, np.array([19.0, 20.0]), state)  # progress at the sub-goal
    assert state.level == Level.NORMAL
    levels = []
    for _ in range(4):
        state = stage.watch(problem, np.array([19.0, 20.0]), state)
        levels.append(state.level)
    assert levels == [0, 0, Level.REASSIGN, Level.REASSIGN]  # not priority again
    # new targets: the next stall starts from priority
    moved = dataclasses.replace(problem, targets=problem.targets + 0.5)
    state = dataclasses.replace(state, level=int(Level.NORMAL))
    for _ in range(4):
        state = stage.watch(moved, np.array([19.0, 20.0]), state)
    assert state.level == Level.PRIORITY


def test_a_swarm_in_which_no_uav_moves_is_stalled_at_once_and_starts_at_the_sub_goals():
    problem = _two_abreast()
    stage = Escalation(stall_steps=40, level_steps=25, progress=0.5, frozen_steps=4)
    state, levels = EscalateState(), []
    for _ in range(6):
        state = stage.watch(problem, np.array([20.0, 20.0]), state)
        levels.append(state.level)
    # step 1 sets the positions; 4 steps in which no UAV moved: a stall, at the sub-goals
    # (priority and one way would fly the plan it froze in)
    assert levels == [0, 0, 0, 0, Level.SUBGOAL, Level.SUBGOAL]
    assert (state.stalls, state.escalations) == (1, 1)
    # a stall that comes back above the sub-goals enters where the resume rule says
    resumed = stage.watch(problem, np.array([20.0, 20.0]), dataclasses.replace(
        state, level=int(Level.NORMAL), resume=int(Level.REASSIGN)))
    assert resumed.level == Level.REASSIGN
    # a swarm that moves without progress waits for stall_steps, and one all home never
    # stalls, however still
    moving, home = EscalateState(), EscalateState()
    for k in range(39):
        shifted = dataclasses.replace(problem, positions=problem.positions + 0.01 * (k % 2))
        moving = stage.watch(shifted, np.array([20.0, 20.0]), moving)
        home = stage.watch(problem, np.zeros(2), home)
    assert moving.level == home.level == Level.NORMAL
    assert moving.stalls == home.stalls == 0


def test_a_head_on_deadlock_the_normal_stages_cannot_resolve_escalates_and_arrives():
    stuck = fly(narrow_corridor(), Escalation(stall_steps=10**6))  # no escalation
    assert compute_metrics(stuck).outcome == "timeout"
    result = fly(narrow_corridor(), Escalation())  # the default thresholds
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.workspace_violations == 0
    counts = result_summary(result)["escalation"]
    # pinned: the first stall climbs one level and the swarm moves again, the second
    # resumes a level above the one that brought progress and climbs to the sequential
    # level (before the polish of normal steps: one stall, five escalations, 444 steps;
    # with the second stall from priority again, six escalations, 412; now 374)
    assert counts["stalls"] == 2 and counts["escalations"] == 5
    assert counts["steps_at_level"]["sequential"] > 0


def test_forced_escalation_in_a_head_on_corridor_arrives():
    # at thresholds of two steps the two stall while they meet in the corridor; a stall
    # that comes back resumes above the level that brought progress, and the normal
    # stages, with the cheap layer's last free option, pass each other before the
    # sequential level (87 steps; climbing from priority at every stall it was 181)
    result = fly(head_on_corridor(), forced(stall_steps=2))
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.workspace_violations == 0
    assert result_summary(result)["escalation"]["stalls"] >= 1
    again = fly(head_on_corridor(), forced(stall_steps=2))  # deterministic at a counted budget
    assert np.array_equal(again.positions, result.positions)


def test_two_uavs_face_to_face_in_a_corridor_at_the_sequential_level_push_clear_and_arrive():
    # the state in which the forced climb once reached the sequential level: side by side
    # in the corridor, 1.58 m apart (inside each other's discs), so that neither has a way
    # round the other: the push clears the lead's way. When the pushed UAV flew the lead's
    # field direction at its own point (inside the wall's margin band, it points across
    # the passage, into the lead) both held for 850 steps.
    walls = _wall(16.0, 13.0, 27.0) + _wall(22.0, 13.0, 27.0)
    scenario = _scenario("face-to-face", [[19.83, 18.11], [20.32, 19.62]],
                         [[35.0, 24.0], [5.0, 14.0]], walls, 40.0)
    settings, budget, rng = PlannerSettings(), Budget(generations=5), np.random.default_rng(0)
    stages = GuidedStages(settings, budget, rng, escalation=Escalation())
    stages.escalate_state = EscalateState(level=int(Level.SEQUENTIAL), size=2)
    planner = GuidedPlanner(settings, budget, rng, stages)
    messages, plan = [], planner.plan

    def recorded(observation):
        out = plan(observation)
        messages.append(out.message)
        return out

    planner.plan = recorded
    result = simulate(scenario.instantiate(np.random.default_rng(0)), planner,
                      rng=np.random.default_rng(1), seed=0)
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.workspace_violations == 0
    assert "pushes its way clear" in messages[0]


@pytest.mark.parametrize("build", [head_on_corridor, cross_swap, small_zigzag],
                         ids=["head-on corridor", "four through a cross", "small zigzag"])
def test_the_sequential_order_from_the_start_arrives_with_no_violation(build):
    # the fallback order alone, one UAV at a time, from a start where every UAV's way
    # round the others exists (docs/decisions.md, A fallback order that terminates)
    result = fly(build(), Escalation(), level=Level.SEQUENTIAL)
    m = compute_metrics(result)
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.workspace_violations == 0
    moving = np.any(np.diff(result.positions, axis=0) != 0.0, axis=2)  # (T, N)
    assert moving.sum(axis=1).max() == 1  # never two UAVs in motion at once
    assert result_summary(result)["escalation"]["steps_at_level"]["sequential"] == m.steps


def test_a_run_that_makes_progress_never_escalates_and_its_counts_reach_the_files(tmp_path):
    result = run(builtin_scenario("obstacle-blocking"), "eospp", seed=0,
                 budget=Budget(generations=5))
    write_run(result, tmp_path, figures=False)
    counts = json.loads((tmp_path / "metrics.json").read_text())["escalation"]
    assert counts["stalls"] == 0 and counts["escalations"] == 0
    assert counts["steps_at_level"]["normal"] == result.steps
    assert load_result(tmp_path / "trajectory.npz").escalation == result.escalation


def test_only_uavs_in_sight_of_their_points_fly_in_formation():
    # a UAV with a wall's clearance across its straight way keeps the field: straight, the
    # wall is a local minimum (a zigzag's swarm hovered under its last wall)
    wall = np.array([[x, 20.0] for x in np.arange(1.0, 30.0, 2.0)])
    problem = StepProblem.build(
        np.array([[10.0, 15.0], [10.0, 25.0]]), np.array([[11.0, 28.0], [12.0, 28.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=wall,
        obstacle_radii=np.ones(len(wall)), obstacle_velocities=np.zeros((len(wall), 2)),
        obstacle_clearance=1.0)
    assert in_sight(problem, np.array([0, 1]), problem.targets).tolist() == [False, True]


def _open_problem() -> StepProblem:
    return StepProblem.build(
        np.array([[10.0, 20.0], [30.0, 20.0], [20.0, 5.0]]),
        np.array([[35.0, 20.0], [12.0, 20.0], [20.0, 35.0]]),
        speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))


def test_one_way_holds_the_uavs_that_head_against_the_one_with_farthest_to_go():
    problem = _open_problem()
    cost = np.hypot(*(problem.targets - problem.positions).T)  # 25, 18, 30 m
    headings = np.array([0.1, np.pi - 0.1, 0.5 * np.pi])
    levels = np.full(3, 2, dtype=np.int64)
    state = EscalateState(level=int(Level.ONE_WAY), size=3)
    plan, _ = Escalation().step(problem, cost, levels, headings, None, state,
                                Deadline.never())
    # UAV 2 leads (north); UAVs 0 and 1 head east and west, not against it: all fly
    assert plan.levels.tolist() == [2, 2, 2] and plan.feasible
    headings[2] = 0.0  # the leader heads east: UAV 1 (west) holds, UAV 0 flies
    plan, _ = Escalation().step(problem, cost, levels, headings, None, state,
                                Deadline.never())
    assert plan.levels.tolist() == [2, 0, 2]


def test_entering_the_sub_goal_and_reassign_levels_sets_the_escape_timers_and_the_re_solve():
    problem = _open_problem()
    cost = np.array([25.0, 0.01, 30.0])  # UAV 1 has arrived
    stage = Escalation()
    escape = EscapeState(escape=np.array([0, 0, 3]))
    assign = AssignState(kept=np.array([True, False, True]))
    entered = EscalateState(level=int(Level.SUBGOAL), entered=True, size=3)
    _, escaping = stage.entered(problem, cost, entered, assign, escape, 10,
                                np.random.default_rng(0))
    assert np.abs(escaping.escape).tolist() == [10, 0, 3]  # UAV 2 keeps its own timer
    resolved, _ = stage.entered(problem, cost, dataclasses.replace(
        entered, level=int(Level.REASSIGN)), assign, escape, 10, np.random.default_rng(0))
    assert resolved.resolve and not resolved.kept.any()
    same = stage.entered(problem, cost, dataclasses.replace(entered, entered=False), assign,
                         escape, 10, np.random.default_rng(0))
    assert same == (assign, escape)  # only on entry


def test_the_escalation_parameters_are_planner_keys_that_reach_the_stage():
    scenario = scenario_from_dict({
        "name": "keys", "workspace": {"bounds": [[0.0, 20.0], [0.0, 20.0]]},
        "swarm": {"start": {"kind": "points", "points": [[2.0, 2.0]]},
                  "target": {"kind": "points", "points": [[18.0, 18.0]]}},
        "planner": {"escalate_after": 7, "escalate_level_steps": 3, "hold_margin": 0.4}})
    planner = make_planner("eospp", scenario, np.random.default_rng(0),
                           Budget(generations=1))
    assert planner.stages.escalation == Escalation(stall_steps=7, level_steps=3,
                                                   hold_margin=0.4)
