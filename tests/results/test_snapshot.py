"""The snapshot bound (UAVs that must be in one thin strip at once need room across it):
never above an optimum found by exhaustive search, above the straight lines where groups
meet head-on, and never above a flown successful run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from eospp.geometry.distance import min_distance_over_step
from eospp.optimizers.budget import Budget
from eospp.results.bounds import congestion_lower_bound
from eospp.results.metrics import compute_metrics
from eospp.results.snapshot import snapshot_bound
from eospp.scenario import builtin_scenario
from eospp.scenario.families import generate
from eospp.world.loop import run

H = 0.5  # m, lattice spacing
D = 1.0  # m, separation
SPEED = 1.0  # m/s, with τ = 1 s


def _exhaustive_swap(starts: np.ndarray, ends: np.ndarray, box: np.ndarray) -> int:
    """Least steps in which two UAVs fly from starts (2, 2) m to ends (2, 2) m (each its
    own) on the lattice of spacing H in box (2, 2) m, each step a move of at most SPEED τ,
    their swept motion D apart: breadth-first over the joint positions."""
    xs = np.arange(box[0, 0], box[0, 1] + 1e-9, H)
    ys = np.arange(box[1, 0], box[1, 1] + 1e-9, H)
    pts = np.array([[x, y] for x in xs for y in ys])
    index = {tuple(np.round(p, 6)): i for i, p in enumerate(pts)}
    moves = np.array([[dx, dy] for dx in np.arange(-2, 3) * H for dy in np.arange(-2, 3) * H
                      if math.hypot(dx, dy) <= SPEED + 1e-9])
    succ = np.full((len(pts), len(moves)), -1)
    for i, p in enumerate(pts):
        for k, mv in enumerate(moves):
            succ[i, k] = index.get(tuple(np.round(p + mv, 6)), -1)
    a0, b0 = (index[tuple(np.round(p, 6))] for p in starts)
    goal = tuple(index[tuple(np.round(p, 6))] for p in ends)
    seen = {(a0, b0)}
    frontier = [(a0, b0)]
    rel_move = moves[:, None, :] - moves[None, :, :]  # (K, K, 2)
    for step in range(1, 40):
        new = []
        for a, b in frontier:
            ok = (succ[a][:, None] >= 0) & (succ[b][None, :] >= 0)
            sep = min_distance_over_step(np.broadcast_to(pts[a] - pts[b], rel_move.shape),
                                         rel_move)
            for ka, kb in zip(*np.nonzero(ok & (sep >= D)), strict=True):
                state = (int(succ[a, ka]), int(succ[b, kb]))
                if state not in seen:
                    seen.add(state)
                    new.append(state)
        if goal in seen:
            return step
        frontier = new
    raise AssertionError("no way found")


@pytest.mark.parametrize(("starts", "ends", "box"), [
    ([[0.0, 0.5], [4.0, 0.5]], [[4.0, 0.5], [0.0, 0.5]], [[0.0, 4.0], [0.0, 1.0]]),
    ([[0.0, 0.5], [4.0, 1.0]], [[4.0, 0.5], [0.0, 1.0]], [[0.0, 4.0], [0.0, 1.0]]),
    ([[0.0, 0.0], [3.0, 0.5]], [[3.0, 0.5], [0.0, 0.0]], [[0.0, 3.0], [0.0, 1.5]]),
])
def test_the_snapshot_never_exceeds_the_exhaustive_optimum(starts, ends, box):
    starts, ends, box = np.array(starts), np.array(ends), np.array(box)
    optimum = _exhaustive_swap(starts, ends, box)
    bound = snapshot_bound(starts, ends, D, SPEED, 1.0, 0.0, np.zeros((0, 2)), np.zeros(0),
                           box)
    assert bound <= optimum


def test_two_uavs_head_on_in_a_channel_need_more_than_their_straight_lines():
    # at step 2 both must be at the channel's middle point: they cannot, so 4 is ruled out
    starts, ends = np.array([[0.0, 0.5], [4.0, 0.5]]), np.array([[4.0, 0.5], [0.0, 0.5]])
    box = np.array([[0.0, 4.0], [0.0, 1.0]])
    bound = snapshot_bound(starts, ends, D, SPEED, 1.0, 0.0, np.zeros((0, 2)), np.zeros(0),
                           box)
    assert bound == 5 == _exhaustive_swap(starts, ends, box)  # tight here


def test_the_corridor_is_bounded_above_its_straight_lines():
    # at 12 s the six UAVs from x = 5 and x = 53 are all within x 28.75-29.25, 1.41 m apart
    # across at least, and the walls leave 6.46 m there: 120 steps are ruled out
    sc = builtin_scenario("corridor")
    result = run(dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1)),
                 "capt", seed=0, budget=Budget(generations=1))
    assert congestion_lower_bound(result) == 121


def test_no_flown_successful_counterflow_beats_the_bound():
    _, sc = next(iter(generate("counterflow", 1, seed=0)))
    m = compute_metrics(run(sc, "eospp", seed=0, budget=Budget(generations=3)))
    assert m.success and m.safety_violations == 0 and m.workspace_violations == 0
    assert m.steps >= m.lower_bound >= m.congestion_lower_bound >= 103
