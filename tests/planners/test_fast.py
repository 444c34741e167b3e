"""The fast preset: per-UAV coevolution keeps the paper's constraints and reaches targets."""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.optimizers.coevolution import CoevolutionOptimizer, colour_classes
from eospp.problem.assignment import assign_targets
from eospp.problem.step import StepProblem
from eospp.scenario import builtin_scenario
from eospp.world.loop import run


def scale_problem(n: int) -> StepProblem:
    """The first planning step of the built-in scale-n (a grid to a larger rotated grid)."""
    sc = builtin_scenario(f"scale-{n}")
    start, points = sc.start_positions(), sc.target_positions()
    return StepProblem.build(start, points[assign_targets(start, points)],
                             speed_levels=np.asarray(sc.limits.speed_levels),
                             tau=sc.limits.tau, d_uav=sc.limits.d_uav,
                             bounds=np.asarray(sc.bounds))


def test_colour_classes_never_hold_both_uavs_of_an_interacting_pair():
    pb = scale_problem(100)
    classes = colour_classes(pb.size, pb.pair_i, pb.pair_j)
    colour = np.empty(pb.size, dtype=int)
    for c, members in enumerate(classes):
        colour[members] = c
    assert sorted(np.concatenate(classes).tolist()) == list(range(pb.size))
    assert np.all(colour[pb.pair_i] != colour[pb.pair_j])


def test_coevolution_answer_is_feasible_and_its_verdict_matches_the_problem():
    pb = scale_problem(100)
    r = CoevolutionOptimizer().minimize(pb, Budget(generations=2), np.random.default_rng(0))
    ev = pb.evaluate(r.levels[None, :], r.headings[None, :])
    assert r.feasible and ev.violation[0] <= 0.0
    assert r.nit == 2 and np.all((r.headings >= 0.0) & (r.headings < 2 * np.pi))


def test_fast_preset_with_counted_budget_is_reproducible_and_reaches_the_lower_bound():
    sc = builtin_scenario("obstacle-blocking").with_planner(preset="fast")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=120))
    a = run(sc, "eospp", seed=2, budget=Budget(generations=3))
    b = run(sc, "eospp", seed=2, budget=Budget(generations=3))
    assert a.planner == "eospp-fast" and a.success
    assert np.array_equal(a.positions, b.positions)
    assert np.all(a.generations == 3)
    assert a.min_separation.min() >= sc.limits.d_uav - 1e-9


def test_the_paper_preset_is_the_paper_planner():
    # the default is the guided preset (tests/planners/test_guided.py); `paper` is the ES
    sc = builtin_scenario("calm").with_planner(preset="paper")
    assert run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=2)),
               "eospp", seed=0, budget=Budget(generations=1)).planner == "eospp"


def test_a_uav_hovering_short_of_its_target_escapes_to_one_side_and_then_resumes():
    from eospp.optimizers.coevolution import CoevolutionConfig, _escapes

    pb = scale_problem(100)
    c = CoevolutionConfig()
    hovering = np.zeros(pb.size, bool)
    hovering[7] = True
    rng = np.random.default_rng(0)
    stall = escape = None
    for _ in range(c.stall_steps):
        stall, escape = _escapes(pb, c, hovering, stall, escape, rng)
    assert abs(escape[7]) == c.escape_steps and stall[7] == 0
    assert np.count_nonzero(escape) == 1
    for _ in range(c.escape_steps):
        stall, escape = _escapes(pb, c, None, stall, escape, rng)
    assert not escape.any()


def test_scale_100_fast_preset_arrives_within_1_2_lower_bounds_without_losing_separation():
    from eospp.results.metrics import compute_metrics

    sc = builtin_scenario("scale-100")
    r = run(sc, "eospp", seed=0, budget=Budget(generations=3))
    m = compute_metrics(r)
    assert m.success and m.steps <= 1.2 * m.lower_bound_steps
    assert m.min_separation >= sc.limits.d_uav - 1e-9


def test_a_target_inside_an_obstacles_detour_disc_is_reached():
    # A pillar (r 1.5 m, d_obs 1 m): the target 2.83 m from its centre keeps the clearance
    # (2.5 m) but lies inside the detour disc (2.5 + δ/2 = 3 m). The UAV 0.38 m short of it
    # flies onto it; before, every step towards it scored farther "around" the disc than
    # hovering, and scale-1000-obstacles timed out with ~200 UAVs hovering there.
    centre = np.array([10.0, 10.0])
    target = centre + np.array([0.0, -2.83])
    start = target + np.array([0.0, -0.38])
    pb = StepProblem.build(start[None], target[None], speed_levels=np.array([0.0, 0.75, 1.5, 2.0]),
                           tau=0.2, d_uav=1.5, bounds=np.array([[0.0, 20.0], [0.0, 20.0]]),
                           obstacle_centers=centre[None], obstacle_radii=np.array([1.5]),
                           obstacle_clearance=1.0)
    r = CoevolutionOptimizer().minimize(pb, Budget(generations=2), np.random.default_rng(0))
    step = pb.speed_levels[r.levels[0]] * pb.tau
    end = start + step * np.array([np.cos(r.headings[0]), np.sin(r.headings[0])])
    assert r.feasible and r.levels[0] > 0
    assert np.hypot(*(end - target)) < 0.25
