"""The guided planner's stages: parameters declared once (default, range, description) and
checked, states passed in and returned rather than changed in place, and the presets as
assemblies of stages on one planner class."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.optimizers.budget import Budget, Deadline
from eospp.planners.eospp import EOSPPPlanner, PaperStages
from eospp.planners.fast import FastStages
from eospp.planners.guided import GuidedStages
from eospp.planners.params import described
from eospp.planners.presets import eospp_planner
from eospp.planners.schedule import SetupSchedule
from eospp.planners.settings import PlannerSettings, Preset
from eospp.planners.stages.assign import Assign
from eospp.planners.stages.escalate import Escalation
from eospp.planners.stages.escape import Escapes, EscapeState
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.problem.step import StepProblem

STAGES = (Assign, Guidance, Escapes, Escalation, Search)


@pytest.mark.parametrize("stage", STAGES, ids=lambda s: s.__name__)
def test_every_stage_parameter_declares_a_description_and_a_range_its_default_keeps(stage):
    rows = described(stage())
    assert rows
    for name, value, (low, high), doc in rows:
        assert doc, name
        assert (low is None or value >= low) and (high is None or value <= high), name


@pytest.mark.parametrize("bad, message", [
    (lambda: Escapes(stall_steps=0), "Escapes.stall_steps: must be >= 1, got 0"),
    (lambda: Escapes(stall_steps=2.5), "Escapes.stall_steps: must be an integer, got 2.5"),
    (lambda: Guidance(yield_angle=4.0), "Guidance.yield_angle: must be in [0.0, 3.14"),
    (lambda: Search(right_of_way=float("nan")), "Search.right_of_way: must be a number"),
    (lambda: Assign(defer_limit=True), "Assign.defer_limit: must be an integer, got True"),
    (lambda: Escalation(level_steps=0), "Escalation.level_steps: must be >= 1, got 0"),
])
def test_a_stage_parameter_out_of_its_range_is_refused_naming_the_field(bad, message):
    with pytest.raises(ValueError) as err:
        bad()
    assert str(err.value).startswith(message)


def _stalled_problem() -> StepProblem:
    return StepProblem.build(
        np.array([[10.0, 10.0], [20.0, 10.0]]), np.array([[10.0, 30.0], [20.0, 30.0]]),
        speed_levels=np.array([0.0, 1.0]), tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 40.0], [0.0, 40.0]]), obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, 2)))


def test_the_escape_stage_returns_its_next_state_and_leaves_the_one_it_was_given():
    stage, problem = Escapes(stall_steps=2), _stalled_problem()
    cost = np.array([20.0, 20.0])  # no progress: both stall
    state = EscapeState()
    for _ in range(3):
        before = dataclasses.replace(state)
        kept = None if state.stall is None else state.stall.copy()
        escape, state = stage.step(problem, cost, state, np.random.default_rng(0))
        assert before.stall is None or np.array_equal(before.stall, kept)
    assert np.all(escape != 0) and np.array_equal(state.escape, escape)
    # the same state and seed give the same answer: nothing hidden was changed
    again, _ = stage.step(problem, cost, before, np.random.default_rng(0))
    assert np.array_equal(again, escape)


def test_the_schedule_lets_every_piece_run_without_a_time_limit_and_defers_by_its_model():
    schedule = SetupSchedule(Budget(seconds=0.1), {"build": 1.0, "solve": 1.0,
                                                   "resolve": 1.0, "swaps": 0.5})
    assert schedule.fits(Deadline.never(), 1e9, None)
    now = [0.0]
    deadline = Deadline(lambda: now[0], 0.1)
    assert schedule.fits(deadline, 0.04, None)  # 0.1 - 0.04 >= 0.05 (SETUP_FLOOR of 0.1)
    assert not schedule.fits(deadline, 0.06, None)
    schedule.took("swaps", 2.0)
    schedule.defer("swaps", 9)
    assert schedule.predicted("swaps", 9) == pytest.approx(1.8)  # 0.9 of what it took
    for _ in range(20):
        schedule.defer("swaps", 9)
    assert schedule.predicted("swaps", 9) == 0.5  # never below the warm-up model's
    assert schedule.deferred["swaps"] == 21


def test_pieces_on_one_deadline_share_its_progress_floor_the_next_step_starts_its_own():
    """`advancing` gives the pieces on one deadline PROGRESS of the budget from the first
    of them, whenever the step's marks are cleared (`begin`); the next step's deadline
    starts its own (a reading kept from the step before had left a piece no floor)."""
    schedule = SetupSchedule(Budget(seconds=0.2), {"build": 1.0, "solve": 1.0,
                                                   "resolve": 1.0, "swaps": 0.5})
    now = [0.0]
    step = Deadline(lambda: now[0], 0.2)
    assert schedule.advancing(step, 0.3).end == pytest.approx(0.05)  # the assignment's
    now[0] = 0.01
    schedule.marks = {}  # `begin`
    assert schedule.advancing(step, 0.3).end == pytest.approx(0.05)  # the guide's: shared
    now[0] = 1.0
    later = Deadline(lambda: now[0], 1.2)
    assert schedule.advancing(later, 0.3).end == pytest.approx(1.05)  # its own


@pytest.mark.parametrize("preset, stages, name", [
    (Preset.PAPER, PaperStages, "eospp"), (Preset.FAST, FastStages, "eospp-fast"),
    (Preset.GUIDED, GuidedStages, "eospp-guided")])
def test_a_preset_is_the_one_planner_class_with_its_stages(preset, stages, name):
    planner = eospp_planner(PlannerSettings(preset=preset), Budget(generations=1),
                            np.random.default_rng(0))
    assert isinstance(planner, EOSPPPlanner) and type(planner.stages) is stages
    assert planner.name == name
    # only the guided preset chooses targets (the world's assign hook)
    assert hasattr(planner, "assign") == (preset == Preset.GUIDED)
    # the route is the one class's: no preset overrides a step of it
    for step in ("plan", "_plan", "_step", "problem"):
        assert getattr(type(planner), step) is getattr(EOSPPPlanner, step), step
