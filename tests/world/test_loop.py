"""`World`, the steppable loop `simulate` and the environments share."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.observation import Plan
from eospp.scenario import Faults, builtin_scenario
from eospp.world.loop import World, executed_separation, executed_separations, simulate
from eospp.world.record import Outcome


class Straight:
    """Top speed towards the targets, never overshooting."""

    name = "straight"

    def plan(self, obs):
        d = obs.targets - obs.positions
        step = np.asarray(obs.limits.speed_levels) * obs.limits.tau
        levels = (step[None, :] <= np.linalg.norm(d, axis=1)[:, None]).sum(axis=1) - 1
        return Plan(levels=levels, headings=np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi),
                    speeds=np.asarray(obs.limits.speed_levels)[levels], feasible=True)


def _noisy():
    return dataclasses.replace(builtin_scenario("wind"), faults=Faults(position_noise=0.1))


def test_observe_draws_the_fault_noise_once_per_step_however_often_asked() -> None:
    world = World(_noisy().instantiate(np.random.default_rng(0)), np.random.default_rng(1))
    first = world.observe()
    assert world.observe() is first
    world.step(Straight().plan(first))
    assert not np.array_equal(world.observe().positions, first.positions)


def test_stepping_the_world_by_hand_is_simulate() -> None:
    instance = _noisy().instantiate(np.random.default_rng(0))
    reference = simulate(instance, Straight(), rng=np.random.default_rng(1))
    world = World(instance, np.random.default_rng(1))
    positions = [world.positions.copy()]
    while not world.done:
        outcome = world.step(Straight().plan(world.observe()))
        positions.append(outcome.record["positions"])
    assert world.outcome == reference.outcome
    assert np.array_equal(np.array(positions), reference.positions)
    # After the end, observe() shows the final state (an environment's last observation).
    assert world.step_index == reference.steps
    assert world.observe().positions.shape == (9, 2)


class Interrupted(Straight):
    """Ctrl-C while the planner prepares (loading, or waiting for its agent processes)."""

    def prepare(self, obs):
        raise KeyboardInterrupt


def test_a_ctrl_c_while_the_planner_prepares_ends_the_run_as_interrupted() -> None:
    # the one step loop's guard covers `prepare` too (the process flight waits there for
    # its agents): an empty record, not a traceback
    instance = builtin_scenario("calm").instantiate(np.random.default_rng(0))
    result = simulate(instance, Interrupted(), rng=np.random.default_rng(1))
    assert result.outcome == Outcome.INTERRUPTED and result.steps == 0


def test_per_uav_separation_has_the_swarm_minimum_and_a_lone_uav_has_none() -> None:
    rng = np.random.default_rng(0)
    start = rng.uniform(0.0, 20.0, size=(12, 2))
    end = start + rng.uniform(-0.4, 0.4, size=(12, 2))
    per_uav = executed_separations(start, end, 3.0)
    assert per_uav.shape == (12,) and per_uav.min() == executed_separation(start, end, 3.0)
    assert np.isinf(executed_separations(start[:1], end[:1], 3.0)).all()


def test_the_run_times_out_at_max_steps() -> None:
    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=2))
    world = World(sc.instantiate(np.random.default_rng(0)))
    world.step(Straight().plan(world.observe()))
    assert not world.done
    assert world.step(Straight().plan(world.observe())).outcome == Outcome.TIMEOUT


class Swapper(Straight):
    """Straight, but asks at step 0 that UAVs 0 and 1 exchange targets."""

    def plan(self, obs):
        order = np.arange(len(obs.positions))
        if obs.step == 0:
            order[[0, 1]] = order[[1, 0]]
        swapped = dataclasses.replace(obs, targets=obs.targets[order])
        return dataclasses.replace(super().plan(swapped), assignment=order)


def _calm(assignment: str | None = None):
    sc = builtin_scenario("calm")
    return sc if assignment is None else dataclasses.replace(sc, assignment=assignment)


def test_a_plan_reassigns_under_auto_and_the_record_shows_it() -> None:
    sc = _calm()
    assert sc.assignment == "auto"
    world = World(sc.instantiate(np.random.default_rng(0)), np.random.default_rng(1),
                  planner_assigns=True)
    before = world.assignment.copy()
    obs = world.observe()
    assert obs.reassign
    done = world.step(Swapper().plan(obs))
    assert np.array_equal(world.assignment[[0, 1]], before[[1, 0]])
    assert np.array_equal(world.assignment[2:], before[2:])
    assert np.array_equal(done.record["assignment"], world.assignment)  # the step flew it
    assert np.array_equal(world.initial["assignment"], before)


def test_a_reassignment_must_be_a_permutation_and_only_under_auto() -> None:
    world = World(_calm().instantiate(np.random.default_rng(0)), np.random.default_rng(1),
                  planner_assigns=True)
    plan = Straight().plan(world.observe())
    for bad in (np.zeros(9, dtype=int), np.arange(8), np.arange(9) + 0.5):
        with pytest.raises(ValueError, match=r"plan\.assignment"):
            world.step(dataclasses.replace(plan, assignment=bad))
    assert world.step_index == 0  # refused before anything moved
    fixed = World(_calm("hungarian").instantiate(np.random.default_rng(0)),
                  np.random.default_rng(1), planner_assigns=True)
    by_hand = World(_calm().instantiate(np.random.default_rng(0)))  # as the environments
    for world in (fixed, by_hand):
        assert not world.observe().reassign
        with pytest.raises(ValueError, match="takes no planner's assignment"):
            world.step(dataclasses.replace(plan, assignment=np.arange(9)))


def test_an_explicit_rule_wins_over_the_planners_own() -> None:
    from eospp.planners.capt import CAPTPlanner
    from eospp.problem.assignment import assign_targets

    sc = builtin_scenario("scale-100")
    inst = sc.instantiate(np.random.default_rng(0))
    squared = assign_targets(inst.start, inst.targets, squared=True)
    hungarian = assign_targets(inst.start, inst.targets)
    assert not np.array_equal(squared, hungarian)
    own = World(inst, assign=CAPTPlanner.assign)
    assert np.array_equal(own.assignment, squared)
    imposed = World(dataclasses.replace(inst, scenario=dataclasses.replace(
        sc, assignment="hungarian")), assign=CAPTPlanner.assign)
    assert np.array_equal(imposed.assignment, hungarian)
