"""The guided planner's set-up within the deadline: a piece that would not fit is deferred
and done on a later step, and the plan is valid and checked either way. A fake clock that
advances a fixed tick per reading, and fixed cost predictions: no timing in these tests."""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.guided import GuidedPlanner
from eospp.scenario import builtin_scenario
from eospp.world.loop import World
from eospp.world.registry import make_planner

TICK = 1e-6  # s, what each reading of the fake clock advances it by


class Ticks:
    """A clock that advances TICK per reading: the cost of any work is its readings."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += TICK
        return self.now


def planner_and_world(name: str = "narrow-gap") -> tuple[GuidedPlanner, World]:
    sc = builtin_scenario(name)
    # a time budget (so set-up is deadline-aware) that the counted limit ends first
    planner = make_planner("eospp", sc, np.random.default_rng(0),
                           Budget(seconds=0.005, generations=2))
    assert isinstance(planner, GuidedPlanner)
    # fixed predictions, s: nothing below depends on how fast this machine is
    planner._unit = {"build": 0.0, "solve": 0.0, "resolve": 0.0, "swaps": 0.0,
                     "filling": 0.0}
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


def deadline(clock: Ticks, seconds: float) -> Deadline:
    return Deadline(clock, clock.now + seconds)


def test_a_re_solve_that_does_not_fit_waits_for_a_step_where_it_does():
    planner, world = planner_and_world()
    planner._seconds["resolve"] = 1.0  # s predicted, more than the step has
    clock = Ticks()
    first = world.observe()
    plan = planner._plan(first, deadline(clock, 0.5))
    assert planner._resolve  # deferred: the world's assignment stands this step
    assert plan.assignment is None
    checked(planner, first, plan)
    world.step(plan)
    second = world.observe()
    plan = planner._plan(second, deadline(clock, 10.0))  # room now
    assert not planner._resolve
    assert "resolve" in planner._seconds and planner._seconds["resolve"] < 1.0
    checked(planner, second, plan)


def test_a_deferred_piece_predicts_less_each_step_so_a_stale_measurement_does_not_bar_it():
    planner, world = planner_and_world()
    planner._seconds["resolve"] = 1.0
    clock = Ticks()
    observation = world.observe()
    planner._plan(observation, deadline(clock, 0.5))
    assert planner._seconds["resolve"] == 0.9


def test_without_a_time_limit_every_piece_runs_on_the_first_step():
    planner, world = planner_and_world()
    planner._seconds["resolve"] = 1e9  # never fits a time limit; a counted budget has none
    observation = world.observe()
    planner._plan(observation, Deadline.never())
    assert not planner._resolve
    assert planner._assign_field is not None and planner._field is not None
    # the planning field took over the assignment field's graph (same discs)
    assert planner._field._geom is planner._assign_field._geom


def test_a_field_whose_shortest_paths_do_not_fit_is_solved_over_steps():
    planner, world = planner_and_world()
    observation = world.observe()
    problem = planner.problem(observation)
    per = 0.02 / 28 ** 2  # s per target and disc²: 20 ms a target here
    planner._unit["solve"] = per
    planner._floor_es = 0.0
    clock = Ticks()
    assert planner.field(problem, deadline(clock, 0.05)) is None  # straight lines meanwhile
    pending = planner._pending
    assert pending is not None and planner._field is None
    solved = len(problem.targets) - pending.unsolved().size
    assert 0 < solved < len(problem.targets)
    planner._unit["solve"] = per  # (re-measured on the fake clock: keep the prediction)
    for _ in range(10):
        field = planner.field(problem, deadline(clock, 0.05))
        planner._unit["solve"] = per
        if field is not None:
            break
    assert field is pending and not field.unsolved().size
    assert planner._field is field and planner._pending is None


def test_the_filling_s_new_clusters_wait_when_they_do_not_fit():
    planner, world = planner_and_world("calm")
    problem = planner.problem(world.observe())
    planner._seconds["filling"] = 1.0
    planner._floor_es = 0.0
    clock = Ticks()
    targets, formation = planner._filling_step(problem, deadline(clock, 0.5))
    assert targets is problem.targets and formation is None
    assert not planner._filling.is_current(problem.targets)
    planner._filling_step(problem, deadline(clock, 10.0))
    assert planner._filling.is_current(problem.targets)
