"""The 3D step problem against a dense-sampling oracle of the motion (separation, spheres,
cylinders with their caps, the workspace in z), and max_vertical_speed."""

from __future__ import annotations

import numpy as np
import pytest

from eospp import portable
from eospp.geometry.distance import cylinder_distance
from eospp.geometry.heading import velocity_3d
from eospp.problem.step import StepProblem

LEVELS = np.array([0.0, 0.75, 1.5, 2.0])
TAU = 0.2
D_UAV = 1.5
DELTA = 1.0
S = np.linspace(0.0, 1.0, 2001)  # samples of the step's time fraction
TOL = 1e-6  # m: the oracle's sampling error (|d| · ΔS² / 8 for a curvature ~1/m)


def crowded_problem(rng: np.random.Generator, check: str = "swept",
                    vz: float | None = 1.0) -> StepProblem:
    """A dozen UAVs in a small box near its floor and ceiling, among spheres (one moving)
    and two cylinders, one low enough that its cap can be flown over."""
    positions = np.column_stack([rng.uniform(1.0, 7.0, 12), rng.uniform(1.0, 7.0, 12),
                                 rng.uniform(0.3, 3.7, 12)])
    return StepProblem.build(
        positions, positions + rng.normal(0.0, 3.0, (12, 3)), speed_levels=LEVELS,
        tau=TAU, d_uav=D_UAV, bounds=[[0.0, 8.0], [0.0, 8.0], [0.0, 4.0]],
        obstacle_centers=[[3.0, 3.0, 2.0], [6.0, 2.0, 1.0]], obstacle_radii=[0.8, 0.4],
        obstacle_velocities=[[0.0, 0.0, 0.0], [-1.0, 0.5, 0.5]], obstacle_clearance=1.0,
        cylinder_centers=[[2.0, 6.0], [6.0, 6.0]], cylinder_radii=[0.7, 1.0],
        cylinder_z=[[0.0, 1.5], [0.0, 10.0]], cylinder_clearance=1.0,
        collision_check=check, delta=DELTA, max_vertical_speed=vz)


def oracle(pb: StepProblem, levels: np.ndarray, headings: np.ndarray,
           elevations: np.ndarray, endpoint: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean distance, violation and penalty (P,) by sampling every UAV's motion densely,
    every pair and every obstacle (no pruning), from the velocities the plan commands."""
    limit = np.arcsin(np.minimum(1.0, np.divide(
        pb.max_vertical_speed or np.inf, LEVELS, out=np.full(4, np.inf), where=LEVELS > 0)))
    phi = np.clip(elevations, -limit[levels], limit[levels])
    moved = TAU * velocity_3d(LEVELS[levels], headings, phi)  # (P, N, 3)
    s = np.array([1.0]) if endpoint else S
    path = pb.positions[None, :, None, :] + moved[:, :, None, :] * s[None, None, :, None]
    end = pb.positions + moved
    mean_d = np.linalg.norm(pb.targets - end, axis=-1).mean(axis=-1)
    lo, hi = pb.bounds[:, 0], pb.bounds[:, 1]
    violation = (np.maximum(lo - end, 0.0) + np.maximum(end - hi, 0.0)).sum(axis=(1, 2))
    penalty = np.zeros(len(levels))
    n = pb.size

    def add(need: float, gaps: np.ndarray, swept_gaps: np.ndarray) -> None:
        nonlocal violation, penalty
        violation = violation + np.maximum(need - gaps.min(axis=-1), 0.0)
        penalty = penalty + np.maximum(need + DELTA - swept_gaps.min(axis=-1), 0.0) ** 2

    full = pb.positions[None, :, None, :] + moved[:, :, None, :] * S[None, None, :, None]
    for i in range(n):
        for j in range(i + 1, n):
            add(D_UAV, np.linalg.norm(path[:, i] - path[:, j], axis=-1),
                np.linalg.norm(full[:, i] - full[:, j], axis=-1))
    for c, r, v, cl in zip(pb.obstacle_centers, pb.obstacle_radii, pb.obstacle_velocities,
                           pb.obstacle_clearance, strict=True):
        centre = c + TAU * v * s[:, None]
        centre_full = c + TAU * v * S[:, None]
        for i in range(n):
            add(r + cl, np.linalg.norm(path[:, i] - centre, axis=-1),
                np.linalg.norm(full[:, i] - centre_full, axis=-1))
    axis = np.column_stack([pb.cylinder_centers, np.zeros(len(pb.cylinder_radii))])
    for a, r, (b, t) in zip(axis, pb.cylinder_radii, pb.cylinder_z, strict=True):
        for i in range(n):
            add(pb.cylinder_clearance, cylinder_distance(path[:, i] - a, r, b, t),
                cylinder_distance(full[:, i] - a, r, b, t))
    return mean_d, violation, penalty


@pytest.mark.parametrize("check", ["swept", "endpoint"])
def test_3d_terms_match_dense_sampling(rng: np.random.Generator, check: str) -> None:
    pb = crowded_problem(rng, check)
    p = 16
    levels = rng.integers(0, 4, (p, pb.size))
    headings = rng.uniform(0.0, 2.0 * np.pi, (p, pb.size))
    elevations = rng.uniform(-np.pi / 2, np.pi / 2, (p, pb.size))
    mean_d, violation, penalty = pb.terms(levels, headings, elevations)
    want_d, want_v, want_p = oracle(pb, levels, headings, elevations,
                                    endpoint=check == "endpoint")
    assert len(pb.near_cylinder_uav) and len(pb.near_uav) and len(pb.pair_i)
    np.testing.assert_allclose(mean_d, want_d, rtol=0, atol=1e-12)
    # swept minima are below or at the samples' and within the sampling error of them
    assert np.all(violation >= want_v - 1e-9)
    np.testing.assert_allclose(violation, want_v, rtol=0, atol=pb.size * 10 * TOL)
    np.testing.assert_allclose(penalty, want_p, rtol=1e-6, atol=pb.size * 10 * TOL)
    assert (violation > 0).any()


def test_cylinder_cap_is_flown_over_and_its_side_is_not(rng: np.random.Generator) -> None:
    """A UAV 1.2 m above a low building's roof (clearance 1): level flight over it is
    feasible, sinking 0.4 m into the margin is not (0.2 m short); the same UAV beside the
    wall of a taller one, flying at it, is 0.2 m short of the side's clearance."""
    pb = StepProblem.build(
        [[5.0, 5.0, 3.2]], [[9.0, 5.0, 3.2]], speed_levels=LEVELS, tau=TAU, d_uav=D_UAV,
        bounds=[[0.0, 10.0], [0.0, 10.0], [0.0, 6.0]], cylinder_centers=[[5.0, 5.0]],
        cylinder_radii=[2.0], cylinder_z=[[0.0, 2.0]], cylinder_clearance=1.0)
    level = pb.evaluate(np.array([[3]]), np.array([[0.0]]), np.array([[0.0]]))
    down = pb.evaluate(np.array([[3]]), np.array([[0.0]]), np.array([[-np.pi / 2]]))
    assert level.violation[0] == 0.0
    assert down.violation[0] == pytest.approx(0.2, abs=1e-9)  # ends 0.8 m above the roof
    side = StepProblem.build(
        [[5.0, 1.8, 3.2]], [[5.0, 9.0, 3.2]], speed_levels=LEVELS, tau=TAU, d_uav=D_UAV,
        bounds=[[0.0, 10.0], [0.0, 10.0], [0.0, 6.0]], cylinder_centers=[[5.0, 5.0]],
        cylinder_radii=[2.0], cylinder_z=[[0.0, 5.0]], cylinder_clearance=1.0)
    towards = side.evaluate(np.array([[3]]), np.array([[np.pi / 2]]), np.array([[0.0]]))
    assert towards.violation[0] == pytest.approx(0.2, abs=1e-9)  # ends 0.8 m from the wall


def test_workspace_in_z(rng: np.random.Generator) -> None:
    pb = StepProblem.build([[5.0, 5.0, 0.2]], [[5.0, 5.0, 0.2]], speed_levels=LEVELS,
                           tau=TAU, d_uav=D_UAV, bounds=[[0.0, 10.0], [0.0, 10.0],
                                                         [0.0, 6.0]])
    down = pb.evaluate(np.array([[3]]), np.array([[0.0]]), np.array([[-np.pi / 2]]))
    assert down.violation[0] == pytest.approx(0.2, abs=1e-12)


@pytest.mark.parametrize("vz", [0.0, 0.5, 1.0, 5.0])
def test_max_vertical_speed_bounds_every_flown_elevation(rng: np.random.Generator,
                                                         vz: float) -> None:
    pb = crowded_problem(rng, vz=vz)
    levels = rng.integers(0, 4, (50, pb.size))
    phi = pb.flown_elevations(levels, rng.uniform(-3.0, 3.0, (50, pb.size)))
    v = pb.commanded_velocities(levels, rng.uniform(0, 6.0, (50, pb.size)), phi)
    assert np.abs(v[..., 2]).max() <= vz + 1e-12
    assert np.abs(phi).max() <= np.pi / 2
    # the speed is kept: only the direction tilts back towards level
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), LEVELS[levels], atol=1e-12)


def test_3d_pair_pruning_is_exact_with_the_kd_tree(rng: np.random.Generator) -> None:
    """Above DENSE_PAIRS_UP_TO UAVs the pairs come from a 3D k-d tree: the same terms."""
    block = np.stack(np.meshgrid(*[np.arange(5) * 2.0] * 3, indexing="ij"), -1).reshape(-1, 3)
    block = block + rng.uniform(-0.2, 0.2, block.shape) + 5.0  # 125 UAVs
    kw = dict(speed_levels=LEVELS, tau=TAU, d_uav=D_UAV,
              bounds=[[0.0, 20.0], [0.0, 20.0], [0.0, 20.0]])
    pb = StepProblem.build(block, block + 3.0, **kw)
    i, j = np.triu_indices(len(block), 1)
    close = np.linalg.norm(block[i] - block[j], axis=1) < D_UAV + DELTA + 2 * 2.0 * TAU
    assert set(zip(pb.pair_i.tolist(), pb.pair_j.tolist(), strict=True)) == set(
        zip(i[close].tolist(), j[close].tolist(), strict=True))
    assert len(pb.pair_i) > 100


def test_a_2d_problem_refuses_elevations() -> None:
    pb = StepProblem.build([[1.0, 1.0]], [[2.0, 2.0]], speed_levels=LEVELS, tau=TAU,
                           d_uav=D_UAV, bounds=[[0.0, 4.0], [0.0, 4.0]])
    assert pb.dimension == 2
    with pytest.raises(ValueError, match="elevations"):
        pb.evaluate(np.zeros((1, 1), int), np.zeros((1, 1)), np.zeros((1, 1)))



def test_commanded_velocities_are_one_path_and_a_2d_control_flies_no_elevation(
        rng: np.random.Generator) -> None:
    flat = StepProblem.build([[1.0, 1.0], [3.0, 1.0]], [[2.0, 2.0], [3.0, 3.0]],
                             speed_levels=LEVELS, tau=TAU, d_uav=D_UAV,
                             bounds=[[0.0, 4.0], [0.0, 4.0]])
    levels, headings = np.array([[1, 3]]), np.array([[0.5, 2.0]])
    assert flat.flown_elevations(levels, None) is None
    with pytest.raises(ValueError, match="elevations: a 2D problem has none"):
        flat.flown_elevations(levels, np.zeros((1, 2)))
    v = flat.commanded_velocities(levels, headings)
    speeds = LEVELS[levels]
    assert np.array_equal(v, np.stack([speeds * portable.cos(headings),
                                       speeds * portable.sin(headings)], axis=-1))
    pb = crowded_problem(rng)
    levels = rng.integers(0, len(LEVELS), (3, pb.size))
    headings, phi = rng.uniform(0, 6.28, (3, pb.size)), rng.uniform(-1.5, 1.5, (3, pb.size))
    want = velocity_3d(LEVELS[levels], headings, pb.flown_elevations(levels, phi))
    assert np.array_equal(pb.commanded_velocities(levels, headings, phi), want)
