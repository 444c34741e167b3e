"""Closed-form minimum distances over one step, checked against dense sampling of s."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.geometry.distance import (
    closest_approach,
    endpoint_distance,
    min_distance_nd,
    min_distance_over_step,
    min_distance_xy,
    pair_differences,
    segment_min_distance,
)

S = np.linspace(0.0, 1.0, 2001)  # dense samples of the step's time fraction
H = S[1] - S[0]


def sampled_min(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
    """min over the 2001 samples of |rel_start + s rel_displacement|; (..., 2) -> (...)."""
    r0, d = np.broadcast_arrays(rel_start, rel_displacement)
    pts = r0[..., None, :] + S[:, None] * d[..., None, :]
    return np.linalg.norm(pts, axis=-1).min(axis=-1)


def random_relative_motions(rng: np.random.Generator, shape: tuple[int, ...]
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Random starts and displacements, with special cases mixed in along the first axis."""
    r0 = rng.normal(scale=2.0, size=(*shape, 2))
    d = rng.normal(scale=2.0, size=(*shape, 2))
    flat_r, flat_d = r0.reshape(-1, 2), d.reshape(-1, 2)
    flat_d[0] = 0.0  # no relative motion: the distance stays |r0|
    flat_r[1] = -0.37 * flat_d[1]  # passes exactly through the other point mid-step
    flat_d[2] = 0.5 * flat_r[2]  # moving apart: minimum at s = 0
    flat_d[3] = -0.5 * flat_r[3]  # approaching, not reaching: minimum at s = 1
    flat_d[4] = np.array([1e-155, -1e-155])  # tiny motion (dd is subnormal)
    return r0, d


def test_min_distance_over_step_matches_dense_sampling(rng, dense_min_distance):
    r0, d = random_relative_motions(rng, (2000,))
    closed = min_distance_over_step(r0, d)
    coarse = sampled_min(r0, d)
    step = np.linalg.norm(d, axis=-1)
    # The closed form is the true minimum: never above a sample, and the samples are at most
    # half a sample spacing of travel away from it.
    assert np.all(closed <= coarse + 1e-12)
    assert np.all(coarse - closed <= 0.5 * H * step + 1e-12)
    # The refined oracle pins it down to 1e-6 of the relative displacement.
    assert np.allclose(closed, dense_min_distance(r0, d), rtol=0.0, atol=1e-9 + 1e-6 * step.max())


def test_min_distance_over_step_special_cases(rng):
    r0, d = random_relative_motions(rng, (8,))
    closed = min_distance_over_step(r0, d)
    norm = np.linalg.norm
    assert closed[0] == pytest.approx(norm(r0[0]), abs=1e-15)
    assert closed[1] == pytest.approx(0.0, abs=1e-12)
    assert closed[2] == pytest.approx(norm(r0[2]), rel=1e-12)
    assert closed[3] == pytest.approx(norm(r0[3] + d[3]), rel=1e-12)
    assert closed[4] == pytest.approx(norm(r0[4]), rel=1e-12)
    assert np.all(np.isfinite(closed))


def test_min_distance_over_step_of_zero_displacement_is_the_start_distance(rng):
    r0 = rng.normal(scale=5.0, size=(50, 2))
    closed = min_distance_over_step(r0, np.zeros((50, 2)))
    assert np.array_equal(closed, np.linalg.norm(r0, axis=1))
    # Also when both points coincide and do not move.
    assert min_distance_over_step(np.zeros(2), np.zeros(2)) == 0.0


@pytest.mark.parametrize(
    ("start_shape", "disp_shape", "out_shape"),
    [((7, 2), (5, 7, 2), (5, 7)),  # (K, 2) starts against a population (P, K, 2)
     ((5, 1, 2), (1, 7, 2), (5, 7)),  # outer product of starts and displacements
     ((5, 7, 2), (2,), (5, 7)),  # one displacement for all
     ((2,), (2,), ())],
)
def test_min_distance_over_step_broadcasts(rng, dense_min_distance, start_shape, disp_shape,
                                           out_shape):
    r0 = rng.normal(scale=2.0, size=start_shape)
    d = rng.normal(scale=2.0, size=disp_shape)
    closed = min_distance_over_step(r0, d)
    assert closed.shape == out_shape
    step = np.linalg.norm(np.broadcast_to(d, (*out_shape, 2)), axis=-1)
    oracle = dense_min_distance(r0, d)
    assert np.all(closed <= oracle + 1e-12)
    assert np.all(oracle - closed <= 1e-6 * step + 1e-12)


def test_min_distance_xy_equals_vector_form_with_broadcasting(rng):
    r0 = rng.normal(scale=2.0, size=(9, 2))  # (K, 2)
    d = rng.normal(scale=2.0, size=(6, 9, 2))  # (P, K, 2)
    d[:, 0] = 0.0
    xy = min_distance_xy(r0[:, 0], r0[:, 1], d[..., 0], d[..., 1])
    assert xy.shape == (6, 9)
    assert np.array_equal(xy, min_distance_over_step(r0, d))
    assert np.all(xy <= sampled_min(r0, d) + 1e-12)


def test_segment_min_distance_matches_dense_sampling_of_both_motions(rng):
    a0 = rng.uniform(0.0, 10.0, size=(20, 15, 2))
    a1 = a0 + rng.normal(scale=2.0, size=(20, 15, 2))
    b0 = rng.uniform(0.0, 10.0, size=(15, 2))  # broadcasts against (P, K, 2)
    b1 = b0 + rng.normal(scale=2.0, size=(15, 2))
    a1[0, 0] = a0[0, 0]  # A hovers
    b1[1] = b0[1]  # B hovers
    a0[2, 2], a1[2, 2] = b1[2], b0[2]  # swap places: they meet mid-step
    closed = segment_min_distance(a0, a1, b0, b1)
    assert closed.shape == (20, 15)
    s = S[:, None]
    a = a0[..., None, :] + s * (a1 - a0)[..., None, :]
    b = b0[..., None, :] + s * (b1 - b0)[..., None, :]
    sampled = np.linalg.norm(a - b, axis=-1).min(axis=-1)
    rel_step = np.linalg.norm((a1 - a0) - (b1 - b0), axis=-1)
    assert np.all(closed <= sampled + 1e-12)
    assert np.all(sampled - closed <= 0.5 * H * rel_step + 1e-12)
    assert closed[2, 2] == pytest.approx(0.0, abs=1e-12)


def test_segment_min_distance_is_closest_approach_in_time_not_between_sets():
    # The two paths cross at (1, 0), but A is there at s = 0.5 and B at s = 0.75.
    closed = segment_min_distance(np.array([0.0, 0.0]), np.array([2.0, 0.0]),
                                  np.array([1.0, -3.0]), np.array([1.0, 1.0]))
    assert closed == pytest.approx(np.sqrt(0.2), rel=1e-12)  # at s = 0.7


def test_closest_approach_says_when_in_the_step_and_how_close():
    # the example above in 3D: the minimum sqrt(0.2) m at s = 0.7; a receding pair at s = 0,
    # one still closing at s = 1, and no relative motion at s = 0
    r0 = np.array([[-1.0, 3.0, 0.0], [1.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    d = np.array([[2.0, -4.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    s, dist = closest_approach(r0, d)
    np.testing.assert_allclose(s, [0.7, 0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(dist, [np.sqrt(0.2), 1.0, 1.0, np.sqrt(3.0)], rtol=1e-12)
    assert np.array_equal(dist, min_distance_nd(r0, d))


def test_endpoint_distance_is_the_distance_after_the_full_step(rng):
    r0 = rng.normal(size=(4, 3, 2))
    d = rng.normal(size=(4, 3, 2))
    assert np.allclose(endpoint_distance(r0, d), np.linalg.norm(r0 + d, axis=-1), rtol=1e-14)
    assert np.all(endpoint_distance(r0, d) >= min_distance_over_step(r0, d) - 1e-12)


@pytest.mark.parametrize("dimension", [2, 3])
def test_pair_differences_are_the_rows_differences_bit_for_bit(rng, dimension):
    points = rng.normal(scale=50.0, size=(40, dimension))
    i, j = rng.integers(0, 40, size=(2, 300))
    parts = pair_differences(points, i, j)
    assert len(parts) == dimension
    np.testing.assert_array_equal(np.stack(parts, axis=-1), points[i] - points[j])
