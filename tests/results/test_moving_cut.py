"""The moving obstacle's swept cut: never above an optimum found by exhaustive search on a
lattice, above the straight line where the obstacle is in the way, and never above a flown
successful run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from eospp.geometry.distance import min_distance_over_step
from eospp.optimizers.budget import Budget
from eospp.results.bounds import congestion_lower_bound
from eospp.results.metrics import compute_metrics, makespan_lower_bound
from eospp.results.moving_cut import constant_velocities, moving_cut_bound, pair_times
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.scenario.families import generate
from eospp.world.loop import run

H = 0.25  # m, lattice spacing
TAU = 1.0  # s
SPEED = 0.5  # m/s
KEEP = 1.0  # m, the moving disc's keep-out radius
BOX = np.array([[-1.0, 5.0], [-3.0, 3.0]])  # m
NORTH = np.array([0.0, 0.5])  # m/s, the disc's velocity


def _lattice_optimum(start: np.ndarray, target: np.ndarray, origin: np.ndarray,
                     velocity: np.ndarray = NORTH) -> int:
    """Least steps in which one UAV flies from start to target on the lattice of spacing H,
    each step a move of at most SPEED τ whose swept motion keeps KEEP from the disc moving
    from origin at velocity and stays in BOX: breadth-first over the positions of each step.
    A lattice way is a way, so the continuous optimum is no more than this."""
    moves = np.array([[dx, dy] for dx in np.arange(-2, 3) * H for dy in np.arange(-2, 3) * H
                      if math.hypot(dx, dy) <= SPEED * TAU + 1e-9])
    here = np.array([start])
    for step in range(1, 60):
        o = origin + (step - 1) * TAU * velocity
        new = (here[:, None, :] + moves[None]).reshape(-1, 2)
        rel = np.repeat(here - o, len(moves), axis=0)
        sweep = np.tile(moves - velocity * TAU, (len(here), 1))
        ok = (min_distance_over_step(rel, sweep) >= KEEP) & np.all(
            (new >= BOX[:, 0] - 1e-9) & (new <= BOX[:, 1] + 1e-9), axis=1)
        here = np.unique(np.round(new[ok] / H).astype(int), axis=0) * H
        if np.any(np.linalg.norm(here - target, axis=1) < 1e-9):
            return step
    raise AssertionError("no way found")


@pytest.mark.parametrize("origin", [[2.0, -1.0], [2.0, -1.5], [2.0, -2.0], [1.5, -2.5],
                                    [3.0, -2.0]])
def test_the_swept_cut_never_exceeds_the_exhaustive_optimum(origin):
    origin = np.array(origin)
    start, target = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    optimum = _lattice_optimum(start, target, origin)
    bound = moving_cut_bound(start[None], target[None], None, origin[None], NORTH[None],
                             np.array([KEEP]), BOX, SPEED, TAU, 0.0)
    straight = math.ceil(4.0 / (SPEED * TAU))
    assert straight <= bound <= optimum


@settings(max_examples=12, deadline=None, derandomize=True)
@given(x=st.floats(0.5, 3.5), y=st.floats(-2.5, 2.5), angle=st.floats(0.0, 2 * math.pi),
       speed=st.floats(0.1, 0.6), end=st.floats(-2.0, 2.0))
def test_the_swept_cut_never_exceeds_the_exhaustive_optimum_anywhere(x, y, angle, speed,
                                                                     end):
    origin = np.array([x, y])
    velocity = speed * np.array([math.cos(angle), math.sin(angle)])
    start, target = np.array([0.0, 0.0]), np.array([4.0, round(end / H) * H])
    assume(np.linalg.norm(start - origin) >= KEEP + 0.1)
    bound = moving_cut_bound(start[None], target[None], None, origin[None], velocity[None],
                             np.array([KEEP]), BOX, SPEED, TAU, 0.0)
    assert bound <= _lattice_optimum(start, target, origin, velocity)


def test_the_swept_cut_rises_above_the_straight_line_where_the_disc_is_in_the_way():
    start, target = np.array([[0.0, 0.0]]), np.array([[4.0, 0.0]])
    blocked = moving_cut_bound(start, target, None, np.array([[2.0, -1.5]]), NORTH[None],
                               np.array([KEEP]), BOX, SPEED, TAU, 0.0)
    clear = moving_cut_bound(start, target, None, np.array([[2.0, -2.9]]), -NORTH[None],
                             np.array([KEEP]), BOX, SPEED, TAU, 0.0)  # moving away
    assert blocked > 8 == clear


def test_a_disc_whose_velocity_changes_in_the_record_is_not_steady():
    centers = np.array([[[0.0, 0.0], [1.0, 1.0]], [[0.0, 0.3], [1.0, 1.0]],
                        [[0.0, 0.6], [1.2, 1.0]]])
    velocities, steady = constant_velocities(centers, 0.2)
    assert steady.tolist() == [True, False]
    assert velocities[0] == pytest.approx([0.0, 1.5])


def _one_step(name: str):
    sc = builtin_scenario(name)
    return run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1)), "capt",
               seed=0, budget=Budget(generations=1))


def test_the_built_in_crossing_is_bounded_above_its_makespan_bound():
    # the three UAVs nearest the far column of targets meet the disc at the crossing's
    # middle (the default planner's runs at seeds 0-4 take 112-131 steps)
    result = _one_step("crossing")
    assert makespan_lower_bound(result) == 95
    assert congestion_lower_bound(result) == 96


# the three crossing UAVs the bound binds, each with a way round the disc (two via-points,
# found by a search over a 1 m x 0.5 m grid of them) and its steps at top speed
ROUND_THE_DISC = [
    ((14.0, 28.0), ((27.0, 24.5), (32.0, 24.0)), (52.0, 26.0), 95.84),  # behind it
    ((14.0, 30.0), ((31.0, 33.0), (36.0, 33.5)), (52.0, 34.0), 95.11),  # ahead of it
    ((14.0, 32.0), ((23.0, 32.5), (32.0, 33.0)), (52.0, 30.0), 95.00),  # ahead of it
]


@pytest.mark.parametrize(("start", "via", "target", "steps"), ROUND_THE_DISC)
def test_a_uav_alone_rounds_the_crossing_disc_no_sooner_than_its_swept_cut(start, via, target,
                                                                         steps):
    way = np.array([start, *via, target])
    lengths = np.linalg.norm(np.diff(way, axis=0), axis=1)
    t = np.arange(0.0, lengths.sum() / 2.0, 0.005)  # s, at 2 m/s along the way
    along = np.concatenate([[0.0], np.cumsum(lengths)])
    k = np.clip(np.searchsorted(along, 2.0 * t, side="right") - 1, 0, len(lengths) - 1)
    p = way[k] + ((2.0 * t - along[k]) / lengths[k])[:, None] * (way[k + 1] - way[k])
    disc = np.array([30.0, 16.5]) + t[:, None] * np.array([0.0, 1.5])
    # sampled every 0.005 s the two close at most 0.0175 m between samples: 0.01 m to spare
    # keeps the keep-out all the way
    assert np.linalg.norm(p - disc, axis=1).min() >= 3.5 + 0.01
    assert (lengths.sum() - 0.25) / 0.4 == pytest.approx(steps, abs=0.005)
    cut = pair_times(np.array([start]), np.array([target]), np.array([[30.0, 16.5]]),
                     np.array([[0.0, 1.5]]), np.array([3.5 - 1e-6]),
                     np.array([[0.0, 60.0], [0.0, 60.0]]), 2.0, 0.25)[0, 0]
    straight = (float(np.linalg.norm(np.subtract(target, start))) - 0.25) / 2.0  # s
    assert straight < cut <= (steps * 0.4 + 0.25) / 2.0


CROSSING = """
name = "small-crossing"
[workspace]
bounds = [[0.0, 30.0], [0.0, 30.0]]
[swarm]
start = {{ kind = "grid", rows = 1, cols = 2, spacing = 2.0, center = [4.0, 15.0] }}
target = {{ kind = "grid", rows = 1, cols = 2, spacing = 2.0, center = [26.0, 15.0] }}
[run]
max_steps = 300
[[obstacles]]
center = [{x}, {y}]
radius = 2.0
velocity = [0.0, {v}]
"""


@pytest.mark.parametrize(("x", "y", "v"), [(15.0, 6.0, 1.5), (12.0, 9.0, 1.0),
                                           (17.0, 24.0, -1.2)])
def test_no_flown_successful_run_beats_the_swept_cut(x, y, v):
    sc = parse_scenario(CROSSING.format(x=x, y=y, v=v))
    result = run(sc, "eospp", seed=0, budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.success and m.safety_violations == 0 and m.workspace_violations == 0
    assert m.steps >= m.lower_bound >= m.congestion_lower_bound > 0


def test_no_flown_successful_run_of_a_generated_crowd_beats_the_bound():
    for _, sc in generate("crowd", 2, seed=0):
        m = compute_metrics(run(sc, "eospp", seed=0, budget=Budget(generations=3)))
        assert m.success and m.safety_violations == 0 and m.workspace_violations == 0
        assert m.steps >= m.lower_bound >= m.congestion_lower_bound > 0
