"""Deadlocks in 3D: a UAV whose target lies straight below a settled one escapes across,
level, and comes in from the side; a stalled 3D swarm escalates as a 2D one does."""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners.guided import GuidedPlanner, GuidedStages
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.escalate import Escalation
from eospp.planners.stages.escape import Escapes, EscapeState
from eospp.problem.step import StepProblem
from eospp.results.metrics import compute_metrics, result_summary
from eospp.scenario.reader import scenario_from_dict
from eospp.world.loop import run, simulate

LIMITS = {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, 2.0], "d_uav": 1.5, "d_obs": 1.0,
          "max_vertical_speed": 1.0}


def blocked_column(max_steps: int = 200):
    """Five UAVs on their targets, a plus of 5 m arms at 8.5 m, and a sixth hovering 1.5 m
    (d_uav) above the centre one, its target 5 m below that one: its straight way down
    runs through a settled UAV (the state wall-over-10 of `eospp scenarios generate
    wall-over --seed 0` held for 1,000 steps after its climb, in its expanded target
    block). The assignment is fixed: no swap takes the deadlock away."""
    targets = [[10.0, 10.0, 8.5], [15.0, 10.0, 8.5], [5.0, 10.0, 8.5], [10.0, 15.0, 8.5],
               [10.0, 5.0, 8.5], [10.0, 10.0, 3.5]]
    start = [list(t) for t in targets]
    start[5] = [10.0, 10.0, 10.0]
    return scenario_from_dict({
        "name": "blocked-column",
        "workspace": {"bounds": [[0.0, 20.0], [0.0, 20.0], [0.0, 20.0]]},
        "swarm": {"start": {"kind": "points", "points": start},
                  "target": {"kind": "points", "points": targets}, "assignment": "fixed"},
        "limits": LIMITS, "obstacles": [],
        "run": {"max_steps": max_steps, "arrival_tolerance": 0.25,
                "collision_distance": 0.5}})


def test_a_uav_above_a_settled_one_on_its_way_down_escapes_across_and_arrives():
    result = run(blocked_column(), "eospp", seed=0, budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.success, m.outcome  # it hovered above the settled UAV to the end
    assert m.safety_violations == 0 and m.workspace_violations == 0
    assert m.steps <= 80
    # it came down beside the settled UAV, not through it
    path = result.positions[:, 5]
    assert np.max(np.hypot(path[:, 0] - 10.0, path[:, 1] - 10.0)) > 1.5


def _problem(positions: np.ndarray) -> StepProblem:
    return StepProblem.build(
        positions, positions.copy(), speed_levels=np.array([0.0, 1.0, 2.0]), tau=0.2,
        d_uav=1.5, bounds=np.array([[0.0, 20.0], [0.0, 20.0], [0.0, 20.0]]),
        obstacle_centers=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 3)))


def test_a_steep_escape_goes_across_to_the_side_with_most_room_and_keeps_that_sub_goal():
    stage = Escapes()
    # UAV 0 above UAV 1, its anchor straight below; UAV 2 to the east, so it goes west
    pos = np.array([[10.0, 10.0, 10.0], [10.0, 10.0, 8.5], [13.0, 10.0, 10.0]])
    anchors = np.array([[10.0, 10.0, 3.5], [10.0, 10.0, 8.5], [13.0, 10.0, 10.0]])
    escape = np.array([stage.escape_steps, 0, 0])
    turned, state = stage.turn_3d(_problem(pos), anchors, escape, EscapeState())
    assert np.allclose(turned[0], [10.0 - stage.escape_reach, 10.0, 10.0])
    assert np.array_equal(turned[1:], anchors[1:])
    # one step on, from elsewhere: the same sub-goal, until the escape ends
    moved = pos + np.array([[0.0, 0.3, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    again, state = stage.turn_3d(_problem(moved), anchors, escape - 1, state)
    assert np.allclose(again[0], turned[0])
    done, state = stage.turn_3d(_problem(moved), anchors, np.zeros(3, dtype=int), state)
    assert np.array_equal(done, anchors) and np.isnan(state.across).all()
    # a way that is not steep turns about the vertical, as before
    slant = anchors.copy()
    slant[0] = [16.0, 10.0, 8.0]
    side, _ = stage.turn_3d(_problem(pos), slant, escape, EscapeState())
    assert side[0, 1] != 10.0 and np.isclose(np.linalg.norm(side[0] - pos[0]),
                                             stage.escape_reach)


def fly(scenario, escapes: Escapes, escalation: Escalation, generations: int = 5,
        seed: int = 0):
    """A run of the default planner with these escape and escalation parameters."""
    settings = PlannerSettings()
    budget = Budget(generations=generations)
    rng = np.random.default_rng(seed)
    stages = GuidedStages(settings, budget, rng, escapes=escapes, escalation=escalation)
    instance = scenario.instantiate(np.random.default_rng(seed))
    planner = GuidedPlanner(settings, budget, rng, stages)
    return simulate(instance, planner, rng=np.random.default_rng(seed + 1), seed=seed)


def test_a_3d_deadlock_no_uav_escapes_from_escalates_to_sub_goals_and_arrives():
    blind = Escapes(stall_steps=10**6)  # no UAV of its own takes a sub-goal
    # no escalation at all
    stuck = fly(blocked_column(), blind, Escalation(stall_steps=10**6, frozen_steps=10**6))
    assert compute_metrics(stuck).outcome == "timeout"
    # the default thresholds: the column freezes, so the stall enters at the sub-goals at
    # once (52 steps); without the frozen rule it climbs priority and one way first (132)
    for escalation, climbs, steps in ((Escalation(), 1, 52),
                                      (Escalation(frozen_steps=10**6), 3, 132)):
        result = fly(blocked_column(), blind, escalation)
        m = compute_metrics(result)
        assert m.success, m.outcome
        assert m.safety_violations == 0 and m.workspace_violations == 0
        assert len(result.positions) - 1 == steps
        counts = result_summary(result)["escalation"]
        assert counts["stalls"] == 1 and counts["escalations"] == climbs
        at = counts["steps_at_level"]
        assert at["subgoal"] > 0
        assert (at["priority"] > 0 and at["one_way"] > 0) == (climbs == 3)
