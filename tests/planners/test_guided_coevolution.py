"""The guided planner above ES_UP_TO: the coevolution on the guided anchors, with the right
of way to the UAV with farther to go (issue 11, docs/performance.md)."""

from __future__ import annotations

import numpy as np

from eospp.geometry.heading import wrap_heading
from eospp.optimizers.budget import Budget
from eospp.optimizers.coevolution import CoevolutionConfig, _Step
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.problem.guidance import GuidanceField
from eospp.problem.step import StepProblem
from eospp.results.metrics import result_summary
from eospp.scenario import parse_scenario
from eospp.world.loop import run
from eospp.world.registry import make_planner

COEVOLUTION = Search().coevolution
ES_UP_TO = Search().es_up_to
YIELD_ANGLE = Guidance().yield_angle
yield_right = Guidance().yield_right
LEVELS = np.array([0.0, 0.75, 1.5, 2.0])
BOUNDS = np.array([[0.0, 40.0], [0.0, 40.0]])

GRID_60 = """
name = "grid-60"
description = "60 UAVs, a 6x10 grid (2 m) expanding into a 4 m grid rotated by 30 degrees."
[workspace]
bounds = [[0.0, 120.0], [0.0, 120.0]]
[swarm]
start = { kind = "grid", rows = 6, cols = 10, spacing = 2.0, center = [60.0, 60.0] }
target = {kind = "grid", rows = 6, cols = 10, spacing = 4.0, center = [60.0, 60.0], rotation = 30.0}
[limits]
tau = 0.2
speed_levels = [0.0, 0.75, 1.5, 2.0]
d_uav = 1.5
d_obs = 1.0
[run]
max_steps = 200
"""


def test_a_60_uav_expanding_grid_arrives_at_its_bound_without_a_violation():
    sc = parse_scenario(GRID_60)
    assert sc.size > ES_UP_TO
    s = result_summary(run(sc, "eospp", seed=0, budget=Budget(generations=3)))
    assert s["success"] and s["safety_violations"] == 0
    # measured: 33 steps, the bound 32 (seeds 1, 2: 33, 36)
    assert s["steps"] <= 1.05 * s["makespan_lower_bound"]


def _pair(held: bool, alongside: bool = False) -> _Step:
    """UAV 0 at (10, 10) with 20 m to go east; UAV 1 at (11.6, 10), 3 m from its target
    north. 0 has precedence; `held`: its context hovers (else it flies its straight step);
    `alongside`: 1's context flies east with 0, turned aside from its own way."""
    pos = np.array([[10.0, 10.0], [11.6, 10.0]])
    pb = StepProblem.build(pos, np.array([[30.0, 10.0], [11.6, 13.0]]), speed_levels=LEVELS,
                           tau=0.2, d_uav=1.5, bounds=BOUNDS)
    step = _Step(pb, COEVOLUTION, priority=np.array([20.0, 3.0]))
    step.context = (np.array([0 if held else 3, 3]),
                    np.array([0.0, 0.0 if alongside else np.pi / 2]))
    return step


def _cost(step: _Step, uav: int, heading: float) -> float:
    """The right-of-way penalty of UAV `uav` flying its top level at `heading`."""
    levels, headings = step.context
    d = step.step_length[3]
    return float(step._in_the_way(np.array([uav]), np.array([[d * np.cos(heading)]]),
                                  np.array([[d * np.sin(heading)]]), levels, headings)[0, 0])


def test_the_uav_with_less_to_go_pays_for_standing_in_a_held_back_neighbours_way():
    assert COEVOLUTION.right_of_way > 0.0
    step = _pair(held=True)
    in_the_way = _cost(step, 1, np.pi)  # west, into UAV 0's straight step
    aside = _cost(step, 1, 0.0)  # east, out of it
    assert in_the_way > aside >= 0.0
    assert _cost(step, 0, 0.0) == 0.0  # precedence: UAV 0 pays nothing
    # a neighbour flying its own straight step needs no room made for it ...
    assert _cost(_pair(held=False), 1, np.pi) == 0.0
    # ... unless one runs alongside it, turned aside: then falling back out of its way pays
    step = _pair(held=False, alongside=True)
    assert _cost(step, 1, 0.0) > _cost(step, 1, -np.pi / 2) >= 0.0


def test_the_fast_preset_keeps_no_right_of_way():
    assert CoevolutionConfig().right_of_way == 0.0
    step = _pair(held=True)
    plain = _Step(step.pb, CoevolutionConfig(), priority=np.array([20.0, 3.0]))
    assert not plain.yields


def test_a_swap_of_targets_keeps_the_guidance_field_above_es_up_to():
    # Above ES_UP_TO the field holds no settled discs, so it depends on the set of targets
    # only: a swap between two UAVs must not rebuild it (and solve its Dijkstras again),
    # and the costs-to-go are those of a field built in the new order.
    sc = parse_scenario(GRID_60)
    planner = make_planner("eospp", sc, np.random.default_rng(0), Budget(generations=1))
    start = sc.start_positions()
    targets = sc.target_positions()[:len(start)]

    def problem(t: np.ndarray) -> StepProblem:
        return StepProblem.build(start, t, speed_levels=LEVELS, tau=0.2, d_uav=1.5,
                                 bounds=np.asarray(sc.bounds),
                                 obstacle_centers=np.array([[60.0, 40.0]]),
                                 obstacle_radii=np.array([1.5]), obstacle_clearance=1.0)

    first = planner.stages.field(problem(targets))
    swapped = targets.copy()
    swapped[[3, 40]] = swapped[[40, 3]]
    assert planner.stages.field(problem(swapped)) is first
    _, cost, heading = planner.stages.guide(problem(swapped))
    fresh = GuidanceField.build(swapped, [[60.0, 40.0]], [2.5], np.asarray(sc.bounds),
                                inflation=0.5, eager=False)
    want_cost, want_heading = fresh.cost_and_direction(start)
    assert np.allclose(cost, want_cost)
    # guide's are in [0, 2π), and a UAV closing head-on on another yields to its right
    want_heading = want_heading - YIELD_ANGLE * yield_right(start, swapped, 1.5)
    assert np.allclose(heading, wrap_heading(want_heading))
