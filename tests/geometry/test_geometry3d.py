"""3D distances over a step (points, spheres, finite vertical cylinders), checked against
dense sampling as tests/geometry/test_geometry.py checks the 2D ones."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial import cKDTree

from eospp.geometry.distance import (
    cylinder_distance,
    cylinder_nearest_points,
    min_distance_nd,
    min_distance_over_step,
    min_distance_to_ball,
    min_distance_to_cylinder,
    min_distance_xy,
    segment_min_distance,
)

S = np.linspace(0.0, 1.0, 2001)  # dense samples of the step's time fraction
H = S[1] - S[0]
EXACT = 1e-12  # the cylinder search's bracket in s: results within |d| * EXACT of the minimum


def dense_min(f: Callable[[np.ndarray], np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """Oracle: min over s in [0, 1] of a function convex in s, by 201 samples refined twice
    around the best one (as tests/conftest.py's `dense_min_distance`). f maps s (..., K) to
    (..., K); the result is an upper bound within |d| * 1e-6 of the true minimum."""
    center = np.full((*shape, 1), 0.5)
    half = 0.5
    best = np.full(shape, np.inf)
    for _ in range(3):
        s = np.clip(center + np.linspace(-half, half, 201), 0.0, 1.0)
        values = f(s)
        k = np.argmin(values, axis=-1)[..., None]
        best = np.minimum(best, np.take_along_axis(values, k, -1)[..., 0])
        center = np.take_along_axis(s, k, -1)
        half = 2.0 * half / 200
    return best


def random_motions(rng: np.random.Generator, n: int, dim: int = 3
                   ) -> tuple[np.ndarray, np.ndarray]:
    r0 = rng.normal(scale=2.0, size=(n, dim))
    d = rng.normal(scale=2.0, size=(n, dim))
    d[0] = 0.0  # hovering
    r0[1] = -0.37 * d[1]  # through the other point
    d[2] = 0.5 * r0[2]  # moving apart
    d[3] = -0.5 * r0[3]  # approaching, not reaching
    return r0, d


# --- point to point, any dimension -----------------------------------------------------------

def test_general_form_agrees_with_the_2d_component_form(rng):
    r0 = rng.normal(scale=2.0, size=(9, 2))
    d = rng.normal(scale=2.0, size=(6, 9, 2))
    d[:, 0] = 0.0
    d[0, 1] = -r0[1]  # meets the other point at s = 1
    xy = min_distance_xy(r0[:, 0], r0[:, 1], d[..., 0], d[..., 1])
    assert np.allclose(min_distance_nd(r0, d), xy, rtol=1e-14, atol=1e-15)
    assert np.array_equal(min_distance_over_step(r0, d), xy)  # 2D keeps the hot path


def test_3d_point_to_point_matches_dense_sampling(rng, dense_min_distance):
    r0, d = random_motions(rng, 1000)
    closed = min_distance_over_step(r0, d)
    step = np.linalg.norm(d, axis=-1)
    sampled = np.linalg.norm(r0[:, None] + S[:, None] * d[:, None], axis=-1).min(-1)
    assert np.all(closed <= sampled + 1e-12)
    assert np.all(sampled - closed <= 0.5 * H * step + 1e-12)
    assert np.allclose(closed, dense_min_distance(r0, d), rtol=0.0,
                       atol=1e-9 + 1e-6 * step.max())
    assert closed[0] == pytest.approx(np.linalg.norm(r0[0]), rel=1e-14)
    assert closed[1] == pytest.approx(0.0, abs=1e-12)


def test_3d_segment_min_distance_is_closest_approach_in_time():
    # A climbs along z through (0, 0, 0) at s = 0.5; B crosses there then
    met = segment_min_distance(np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]),
                               np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert met == pytest.approx(0.0, abs=1e-12)
    # ...B 0.5 m higher: at s the gap is (1 - 2s, 0, 2s - 1.5), smallest at s = 5/8.
    over = segment_min_distance(np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]),
                                np.array([-1.0, 0.0, 0.5]), np.array([1.0, 0.0, 0.5]))
    assert over == pytest.approx(np.sqrt(2.0) / 4.0, rel=1e-12)


def test_3d_broadcasts_a_population_against_pairs(rng):
    r0 = rng.normal(size=(7, 3))
    d = rng.normal(size=(5, 7, 3))
    out = min_distance_over_step(r0, d)
    assert out.shape == (5, 7)
    assert np.allclose(out, [[min_distance_nd(r0[k], d[p, k]) for k in range(7)]
                             for p in range(5)], rtol=1e-14)


# --- point to a moving sphere ----------------------------------------------------------------

def test_sphere_gap_is_centre_distance_minus_radius_for_moving_spheres(rng):
    p0 = rng.uniform(-5.0, 5.0, size=(300, 3))
    p1 = p0 + rng.normal(scale=2.0, size=(300, 3))
    c0 = rng.uniform(-5.0, 5.0, size=(300, 3))
    c1 = c0 + rng.normal(scale=1.0, size=(300, 3))  # the sphere moves too
    radius = rng.uniform(0.5, 3.0, size=300)
    rel0 = p0 - c0
    closed = min_distance_to_ball(rel0, (p1 - c1) - rel0, radius)
    points = p0[:, None] + S[:, None] * (p1 - p0)[:, None]
    centers = c0[:, None] + S[:, None] * (c1 - c0)[:, None]
    sampled = np.linalg.norm(points - centers, axis=-1).min(-1) - radius
    step = np.linalg.norm((p1 - c1) - rel0, axis=-1)
    assert np.all(closed <= sampled + 1e-12)
    assert np.all(sampled - closed <= 0.5 * H * step + 1e-12)
    assert np.any(closed < 0.0)  # some paths enter a sphere: the gap is then negative


# --- the point to a finite vertical cylinder, static --------------------------------------------

RADIUS, BOTTOM, TOP = 2.0, 1.0, 6.0


def surface_oracle(points: np.ndarray) -> np.ndarray:
    """Signed distance by brute force: the distance to a dense sampling of the cylinder's
    surface (side and both caps), negative for points strictly inside. (K, 3) -> (K,)."""
    theta = np.linspace(0.0, 2.0 * np.pi, 721)[:-1]
    heights = np.linspace(BOTTOM, TOP, 501)
    side = np.stack([np.repeat(RADIUS * np.cos(theta)[None], len(heights), 0),
                     np.repeat(RADIUS * np.sin(theta)[None], len(heights), 0),
                     np.repeat(heights[:, None], len(theta), 1)], axis=-1).reshape(-1, 3)
    rho = np.linspace(0.0, RADIUS, 201)
    disc = np.stack([np.outer(rho, np.cos(theta)), np.outer(rho, np.sin(theta))], -1)
    disc = disc.reshape(-1, 2)
    caps = [np.column_stack([disc, np.full(len(disc), z)]) for z in (BOTTOM, TOP)]
    surface = np.vstack([side, *caps])
    out, _ = cKDTree(surface).query(points)
    inside = ((np.hypot(points[:, 0], points[:, 1]) < RADIUS) & (points[:, 2] > BOTTOM)
              & (points[:, 2] < TOP))
    return np.where(inside, -out, out)


def test_cylinder_distance_matches_a_dense_sampling_of_its_surface(rng):
    points = np.column_stack([rng.uniform(-5.0, 5.0, size=(150, 2)),
                              rng.uniform(-3.0, 10.0, size=150)])
    points[:5] = [[0.0, 0.0, 3.5], [0.0, 0.0, 9.0], [0.0, 0.0, -2.0],  # axis: in, over, under
                  [4.0, 0.0, 3.0], [3.0, 0.0, 8.0]]  # beside the side, beyond the top rim
    exact = cylinder_distance(points, RADIUS, BOTTOM, TOP)
    oracle = surface_oracle(points)
    # sample cells are 0.0175 m (angle) by 0.01 m (height, radius): within 0.02 m
    assert np.all(np.abs(exact - oracle) <= 0.02)
    outside = oracle > 0.0
    assert np.all(exact[outside] <= oracle[outside] + 1e-12)  # the true distance is the min
    assert exact[:5] == pytest.approx([-2.0, 3.0, 3.0, 2.0, np.hypot(1.0, 2.0)], abs=1e-12)


def test_the_nearest_point_of_a_cylinder_is_at_its_distance_and_on_it(rng):
    points = np.column_stack([rng.uniform(-5.0, 5.0, size=(300, 2)),
                              rng.uniform(-3.0, 10.0, size=300)])
    d = cylinder_distance(points, RADIUS, BOTTOM, TOP)
    q = cylinder_nearest_points(points, RADIUS, BOTTOM, TOP)
    outside = d > 0.0
    assert outside.sum() > 200
    np.testing.assert_allclose(np.linalg.norm(points - q, axis=1)[outside], d[outside],
                               rtol=1e-12, atol=1e-12)
    assert np.all(cylinder_distance(q, RADIUS, BOTTOM, TOP) <= 1e-12)  # on the solid
    assert np.array_equal(q[~outside], points[~outside])  # a point inside is its own
    # no point of the surface is nearer (dense sampling of side and caps)
    assert np.all(np.linalg.norm(points - q, axis=1)[outside]
                  <= surface_oracle(points[outside]) + 1e-12)


def test_cylinder_distance_is_convex_along_lines(rng):
    a = rng.uniform(-6.0, 6.0, size=(500, 3)) + np.array([0.0, 0.0, 3.5])
    b = rng.uniform(-6.0, 6.0, size=(500, 3)) + np.array([0.0, 0.0, 3.5])
    t = rng.uniform(size=(500, 1))
    mid = cylinder_distance(t * a + (1 - t) * b, RADIUS, BOTTOM, TOP)
    chord = (t[:, 0] * cylinder_distance(a, RADIUS, BOTTOM, TOP)
             + (1 - t[:, 0]) * cylinder_distance(b, RADIUS, BOTTOM, TOP))
    assert np.all(mid <= chord + 1e-12)


# --- the point to a cylinder over a step -------------------------------------------------------

def swept_oracle(r0: np.ndarray, d: np.ndarray, radius=RADIUS, bottom=BOTTOM, top=TOP
                 ) -> np.ndarray:
    def f(s: np.ndarray) -> np.ndarray:
        return cylinder_distance(r0[..., None, :] + s[..., None] * d[..., None, :],
                                 np.asarray(radius)[..., None], np.asarray(bottom)[..., None],
                                 np.asarray(top)[..., None])
    return dense_min(f, r0.shape[:-1])


def test_swept_cylinder_distance_matches_dense_sampling(rng):
    n = 1500
    r0 = np.column_stack([rng.uniform(-6.0, 6.0, size=(n, 2)), rng.uniform(-3.0, 10.0, n)])
    d = rng.normal(scale=3.0, size=(n, 3))
    d[0] = 0.0  # hovering
    d[1] = [0.0, 0.0, 8.0]  # climbing
    closed = min_distance_to_cylinder(r0, d, RADIUS, BOTTOM, TOP)
    step = np.linalg.norm(d, axis=-1)
    sampled = cylinder_distance(r0[:, None] + S[:, None] * d[:, None], RADIUS, BOTTOM,
                                TOP).min(-1)
    assert np.all(closed <= sampled + EXACT * step + 1e-15)
    assert np.all(sampled - closed <= 0.5 * H * step + 1e-12)
    oracle = swept_oracle(r0, d)
    assert np.all(closed <= oracle + EXACT * step + 1e-15)
    assert np.all(oracle - closed <= 1e-6 * step + 1e-12)
    assert closed[0] == cylinder_distance(r0[0], RADIUS, BOTTOM, TOP)
    # the paths of all kinds are there: missing, grazing and entering the cylinder
    assert (closed > 0.5).any() and (closed < 0.0).any()


@pytest.mark.parametrize(
    ("start", "move", "expected"),
    [([-5.0, 0.0, 7.5], [10.0, 0.0, 0.0], TOP + 1.5 - TOP),  # over the top cap
     ([-5.0, 1.0, -1.0], [10.0, 0.0, 0.0], BOTTOM + 1.0),  # under the bottom cap
     ([-5.0, 0.0, 3.5], [10.0, 0.0, 0.0], -RADIUS),  # through the axis: depth 2 (side)
     ([-5.0, 0.0, 2.0], [10.0, 0.0, 0.0], -(2.0 - BOTTOM)),  # through it, near the bottom
     ([0.0, 0.0, -4.0], [0.0, 0.0, 14.0], -RADIUS),  # up along the axis: depth 2 at mid
     ([-5.0, 3.0, 3.5], [10.0, 0.0, 0.0], 1.0),  # beside the side: 1 m off
     ([RADIUS + 2.0, 0.0, TOP], [-2.0, 0.0, 2.0], np.sqrt(2.0)),  # past the top rim
     ([RADIUS + 1.0, 0.0, TOP + 3.0], [-1.0, 0.0, -3.0], 0.0),  # lands on the rim
     ([5.0, 0.0, 3.0], [3.0, 0.0, 0.0], 3.0),  # moving away: minimum at the start
     ([1.0, 0.0, 12.0], [0.0, 0.0, -4.0], 2.0)],  # sinking towards the top: at the end
    ids=["over", "under", "axis", "axis-low", "along-axis", "beside", "rim", "onto-rim",
         "away", "towards"])
def test_swept_cylinder_distance_special_paths(start, move, expected):
    closed = min_distance_to_cylinder(np.array(start), np.array(move), RADIUS, BOTTOM, TOP)
    assert closed == pytest.approx(expected, abs=EXACT * np.linalg.norm(move) + 1e-15)


def test_moving_cylinder_is_the_relative_motion():
    # A point hovering at (0, 0, 3.5) and a cylinder sliding 10 m in x under it: the same as
    # the point crossing a static cylinder through its axis.
    point, cyl0, cyl_move = np.array([0.0, 0.0, 3.5]), np.array([-5.0, 0.0, 0.0]), [10, 0, 0]
    rel0 = point - cyl0
    closed = min_distance_to_cylinder(rel0, np.zeros(3) - cyl_move, RADIUS, BOTTOM, TOP)
    assert closed == pytest.approx(-RADIUS, abs=1e-10)


def test_swept_cylinder_broadcasts_population_uavs_and_cylinders(rng):
    p, n, m = 4, 6, 5
    starts = rng.uniform(-8.0, 8.0, size=(n, 3))  # (N, 3)
    moves = rng.normal(scale=2.0, size=(p, n, 3))  # (P, N, 3)
    centers = rng.uniform(-4.0, 4.0, size=(m, 2))
    radius = rng.uniform(0.5, 2.0, size=m)
    z = np.sort(rng.uniform(-2.0, 6.0, size=(m, 2)), axis=1)
    base = np.column_stack([centers, np.zeros(m)])
    rel0 = starts[:, None, :] - base[None]  # (N, M, 3)
    closed = min_distance_to_cylinder(rel0[None], moves[:, :, None, :], radius, z[:, 0],
                                      z[:, 1])
    assert closed.shape == (p, n, m)
    r0 = np.broadcast_to(rel0[None], (p, n, m, 3))
    d = np.broadcast_to(moves[:, :, None, :], (p, n, m, 3))
    oracle = swept_oracle(r0, d, radius, z[:, 0], z[:, 1])
    step = np.linalg.norm(d, axis=-1)
    assert np.all(closed <= oracle + EXACT * step + 1e-15)
    assert np.all(oracle - closed <= 1e-6 * step + 1e-12)
