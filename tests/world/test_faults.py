"""Faults of SPEC §7 (`[faults]`, `[[wind.gusts]]`): each does what it says, and the swarm
survives it (success and no collision on the paper's formation with an obstacle)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.problem.assignment import assign_targets
from eospp.scenario import Dropout, Faults, Gust, Obstacle, Wind, builtin_scenario
from eospp.world.loop import _observe, run, simulate

GENERATIONS = 20


def _calm(**faults) -> object:
    sc = builtin_scenario("calm")
    return dataclasses.replace(sc, faults=Faults(**faults))


class Recorder:
    """Flies straight to the targets at top speed and keeps every observation it got."""

    name = "recorder"

    def __init__(self, level: int = 3):
        self.seen: list[Observation] = []
        self.level = level

    def plan(self, observation: Observation) -> Plan:
        self.seen.append(observation)
        d = observation.targets - observation.positions
        steps = np.asarray(observation.limits.speed_levels) * observation.limits.tau
        # The fastest level up to self.level that does not overshoot the target.
        fits = steps[None, : self.level + 1] <= np.linalg.norm(d, axis=1)[:, None]
        levels = fits.sum(axis=1) - 1
        return Plan(levels=levels, headings=np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi),
                    speeds=np.asarray(observation.limits.speed_levels)[levels], feasible=True)


def test_position_noise_is_unbiased_gaussian_of_the_given_std() -> None:
    sc = _calm(position_noise=0.05)
    inst = sc.instantiate(np.random.default_rng(0))
    pos = inst.start
    active = np.ones(len(pos), dtype=bool)
    assignment = assign_targets(pos, inst.targets)
    rng = np.random.default_rng(1)
    errors = np.array([_observe(inst, 0, pos, active, assignment, inst.obstacles_at(0),
                                rng).positions - pos for _ in range(2000)])
    assert abs(errors.mean()) < 0.002
    assert errors.std() == pytest.approx(0.05, rel=0.03)
    # Targets are never noisy, and without noise the planner sees the truth.
    obs = _observe(inst, 0, pos, active, assignment, inst.obstacles_at(0), rng)
    assert np.array_equal(obs.targets, inst.targets[assignment])
    clean = _observe(dataclasses.replace(inst, scenario=_calm()), 0, pos, active, assignment,
                     inst.obstacles_at(0), rng)
    assert np.array_equal(clean.positions, pos)


def test_sensing_range_hides_obstacles_farther_than_range_from_every_uav() -> None:
    sc = dataclasses.replace(_calm(sensing_range=5.0), obstacles=(
        Obstacle((30.0, 37.0), 1.0),   # boundary 4 m from the top row (y = 32): seen
        Obstacle((30.0, 39.0), 1.0),   # boundary 6 m away: hidden
        Obstacle((50.0, 50.0), 2.0, velocity=(-2.0, -2.0))))  # far now, closer later
    inst = sc.instantiate(np.random.default_rng(0))
    pos = inst.start
    active = np.ones(len(pos), dtype=bool)
    a = assign_targets(pos, inst.targets)
    obs = _observe(inst, 0, pos, active, a, inst.obstacles_at(0), np.random.default_rng(0))
    assert obs.obstacle_centers.tolist() == [[30.0, 37.0]]
    assert obs.obstacle_radii.tolist() == [1.0]
    # O(t) changes as the world moves: the moving obstacle comes within range later.
    later = _observe(inst, 40, pos, active, a, inst.obstacles_at(40), np.random.default_rng(0))
    assert len(later.obstacle_centers) == 2
    assert later.obstacle_velocities.tolist()[1] == [-2.0, -2.0]


def test_dropout_hovers_for_good_and_the_rest_are_reassigned_with_hungarian() -> None:
    sc = _calm(dropouts=(Dropout(uav=4, step=10),))
    rec = Recorder()
    result = simulate(sc.instantiate(np.random.default_rng(0)), rec,
                      rng=np.random.default_rng(0))
    assert result.success
    p = result.positions
    assert np.array_equal(p[10:, 4], np.repeat(p[10:11, 4], len(p) - 10, axis=0))
    assert not result.active[11:, 4].any() and result.active[:11, 4].all()
    assert (result.assignment[11:, 4] == -1).all()
    # Re-assigned at step 10 on the positions then, by the Hungarian algorithm.
    others = np.flatnonzero(result.active[11])
    expected = assign_targets(p[10, others], result.target_points)
    assert np.array_equal(result.assignment[11, others], expected)
    # The planner sees 8 UAVs, and the hovering one as an obstacle of radius 0, clearance d_uav.
    obs = rec.seen[10]
    assert len(obs.positions) == 8
    assert obs.obstacle_centers.tolist()[-1] == p[10, 4].tolist()
    assert obs.obstacle_radii[-1] == 0.0 and obs.obstacle_clearance[-1] == sc.limits.d_uav
    # Success is judged on the UAVs still flying.
    final = np.linalg.norm(p[-1, others] - result.target_points[result.assignment[-1, others]],
                           axis=1)
    assert (final <= sc.run.arrival_tolerance).all()


def test_every_uav_dropping_out_ends_the_run_without_planning_for_nobody() -> None:
    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, faults=Faults(dropouts=tuple(Dropout(uav=i, step=3)
                                                              for i in range(9))))
    result = run(sc, seed=0, budget=Budget(generations=2))
    assert result.steps == 3 and result.outcome == "timeout"


def test_gusts_are_piecewise_constant_and_added_to_the_executed_motion() -> None:
    sc = dataclasses.replace(builtin_scenario("calm"), wind=Wind(
        velocity=(0.25, 0.5), onset_step=5,
        gusts=(Gust(step=12, velocity=(0.0, -0.8)), Gust(step=20, velocity=(0.3, 0.0)))))
    inst = sc.instantiate(np.random.default_rng(0))
    assert inst.wind_at(4).tolist() == [0.0, 0.0]
    assert inst.wind_at(5).tolist() == [0.25, 0.5]
    assert inst.wind_at(11).tolist() == [0.25, 0.5]
    assert inst.wind_at(12).tolist() == [0.0, -0.8]
    assert inst.wind_at(19).tolist() == [0.0, -0.8]
    assert inst.wind_at(400).tolist() == [0.3, 0.0]
    result = simulate(inst, Recorder(level=1), rng=np.random.default_rng(0))
    speeds = np.asarray(sc.limits.speed_levels)[result.levels]
    commanded = speeds[..., None] * np.stack([np.cos(result.headings),
                                              np.sin(result.headings)], axis=-1)
    moved = np.diff(result.positions, axis=0)
    expected = sc.limits.tau * (commanded + result.wind[:, None, :])
    assert np.allclose(moved, expected, atol=1e-12)
    assert result.wind[12].tolist() == [0.0, -0.8]


FAULTS = {
    "position noise 0.05 m": {"faults": Faults(position_noise=0.05)},
    "sensing range 4 m": {"faults": Faults(sensing_range=4.0)},
    "dropout of UAV 4 at step 15": {"faults": Faults(dropouts=(Dropout(uav=4, step=15),))},
    "gusts": {"wind": Wind(velocity=(0.25, 0.5), onset_step=5,
                           gusts=(Gust(step=25, velocity=(-0.6, 0.0)),
                                  Gust(step=45, velocity=(0.0, -0.8))))},
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_swarm_survives_each_fault_on_the_paper_formation_with_an_obstacle(
        fault: str, seed: int) -> None:
    """Three seeds here; benchmarks/faults.py flies 30 per fault (docs/robustness.md)."""
    sc = dataclasses.replace(builtin_scenario("obstacle-blocking"), **FAULTS[fault])
    result = run(sc, seed=seed, budget=Budget(generations=GENERATIONS))
    assert result.outcome == "success", result.collision or result.outcome
