"""The coevolution in 3D (issue 12): its per-UAV terms are the step problem's, its answer is
judged by the step problem, and a 64-UAV block flies into a sparser block with it."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.optimizers.budget import Budget
from eospp.optimizers.coevolution import CoevolutionConfig, CoevolutionOptimizer, _Step3
from eospp.problem.step import CollisionCheck, StepProblem
from eospp.scenario import parse_scenario
from eospp.world.loop import run


def block(n_side: int, spacing: float, center) -> np.ndarray:
    """(n³, 3) float, m: a cubic block of points."""
    g = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + center


def crowded_problem(check: CollisionCheck = CollisionCheck.SWEPT) -> StepProblem:
    """A 4 x 4 x 4 block at 2 m (d_uav 1.5) near a moving sphere, a building, the floor and
    the ceiling, posed in a drifting frame (the building moves), with max_vertical_speed."""
    start = block(4, 2.0, (10.0, 10.0, 5.0))
    return StepProblem.build(
        start, start * 1.5 + [4.0, 3.0, 2.0], speed_levels=np.array([0.0, 0.75, 1.5, 2.0]),
        tau=0.2, d_uav=1.5, bounds=np.array([[0.0, 40.0], [0.0, 40.0], [1.5, 8.5]]),
        obstacle_centers=[[14.5, 10.0, 6.0]], obstacle_radii=[0.5],
        obstacle_velocities=[[0.2, 0.0, 0.0]], cylinder_centers=[[10.0, 14.3]],
        cylinder_radii=[0.5], cylinder_z=[[0.0, 7.0]], cylinder_velocity=[0.1, 0.0, 0.0],
        max_vertical_speed=1.0, collision_check=check)


@pytest.mark.parametrize("check", list(CollisionCheck))
def test_the_3d_per_uav_terms_are_the_step_problems_change(check) -> None:
    """For every UAV and candidate: the local distance, penalty and violation change equal
    the change of the step problem's own totals when only that UAV switches."""
    pb = crowded_problem(check)
    assert len(pb.pair_i) and len(pb.near_uav) and len(pb.near_cylinder_uav)
    rng = np.random.default_rng(1)
    step = _Step3(pb, CoevolutionConfig())
    levels = rng.integers(0, 4, pb.size)
    headings = rng.uniform(0.0, 2.0 * np.pi, pb.size)
    elevations = rng.uniform(-1.5, 1.5, pb.size)
    mean_d, vio, pen = step.totals(levels, headings, elevations)
    assert vio > 0.0 and pen > 0.0  # the context is crowded: the terms are exercised
    for i in range(0, pb.size, 3):
        rows = np.array([i])
        cand_l, cand_h, cand_e, _ = step.candidates(rows, levels, headings, elevations,
                                                    np.full(pb.size, 0.3), rng)
        dist, pen_i, vio_i = step.local(rows, cand_l, cand_h, cand_e, levels, headings,
                                        elevations)
        for c in range(cand_l.shape[1]):
            lv, hd, el = levels.copy(), headings.copy(), elevations.copy()
            lv[i], hd[i], el[i] = cand_l[0, c], cand_h[0, c], cand_e[0, c]
            m2, v2, p2 = step.totals(lv, hd, el)
            assert (m2 - mean_d) * pb.size == pytest.approx(dist[0, c] - dist[0, 0], abs=1e-9)
            assert v2 - vio == pytest.approx(vio_i[0, c] - vio_i[0, 0], abs=1e-9)
            assert p2 - pen == pytest.approx(pen_i[0, c] - pen_i[0, 0], abs=1e-9)


def test_the_3d_coevolution_answer_is_feasible_with_elevations_as_judged_by_the_problem():
    pb = crowded_problem()
    r = CoevolutionOptimizer().minimize(pb, Budget(generations=3), np.random.default_rng(0))
    assert r.elevations is not None and r.elevations.shape == (pb.size,)
    assert np.all(np.abs(r.elevations) <= 0.5 * np.pi)
    ev = pb.evaluate(r.levels[None, :], r.headings[None, :], r.elevations[None, :])
    assert r.feasible and ev.violation[0] == r.violation == 0.0
    assert r.nit == 3
    # it moves the swarm towards the targets: better than hovering
    hover = pb.evaluate(np.zeros((1, pb.size), np.int64), r.headings[None, :])
    assert ev.mean_distance[0] < hover.mean_distance[0]


BLOCK_64 = """
name = "block-64"
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0], [0.0, 30.0]]
[swarm.start]
kind = "grid"
rows = 4
cols = 4
layers = 4
spacing = 2.0
center = [15.0, 15.0, 10.0]
[swarm.target]
kind = "grid"
rows = 4
cols = 4
layers = 4
spacing = 4.0
center = [24.0, 24.0, 13.0]
rotation = 30.0
[limits]
speed_levels = [0.0, 0.75, 1.5, 2.0]
d_uav = 1.5
max_vertical_speed = 1.0
[run]
max_steps = 200
"""


def test_a_64_uav_3d_block_flies_into_a_sparser_block_with_the_coevolution() -> None:
    """The default planner runs the coevolution in 3D: every UAV of the block
    arrives, including the interior targets, with no safety violation."""
    sc = parse_scenario(BLOCK_64)
    r = run(sc, "eospp", seed=0, budget=Budget(generations=2))
    assert r.planner == "eospp-guided" and r.success
    assert np.all(r.generations == 2)
    assert r.min_separation.min() >= sc.limits.d_uav - 1e-9
    from eospp.results.metrics import makespan_lower_bound
    assert r.steps <= 1.2 * makespan_lower_bound(r)
