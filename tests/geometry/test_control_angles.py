"""The one home of what differs between a 2D and a 3D control: its angles."""

from __future__ import annotations

import math

import numpy as np

from eospp.geometry.distance import norms
from eospp.geometry.heading import (
    angles,
    angles_of,
    control_angles,
    heading_of,
    level_elevations,
    velocity,
    velocity_3d,
)


def test_a_2d_control_has_a_heading_and_a_3d_one_an_elevation_too():
    assert [a.name for a in control_angles(2)] == ["heading"]
    assert [(a.name, a.low, a.high) for a in control_angles(3)] == [
        ("heading", 0.0, 2.0 * math.pi), ("elevation", -0.5 * math.pi, 0.5 * math.pi)]


def test_angles_and_velocity_are_one_path_for_2d_and_3d_and_invert_each_other():
    rng = np.random.default_rng(4)
    planar, spatial = rng.normal(size=(50, 2)), rng.normal(size=(50, 3))
    heading, elevation = angles(planar)
    assert elevation is None
    np.testing.assert_array_equal(heading, heading_of(planar))  # the 2D code's own bits
    psi, phi = angles(spatial)
    for got, want in zip((psi, phi), angles_of(spatial), strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(velocity(norms(planar), heading, None), planar, atol=1e-12)
    np.testing.assert_allclose(velocity(norms(spatial), psi, phi), spatial, atol=1e-12)
    np.testing.assert_array_equal(velocity(norms(spatial), psi, phi),
                                  velocity_3d(norms(spatial), psi, phi))


def test_norms_measure_2d_vectors_as_the_planar_code_always_has():
    v = np.random.default_rng(5).normal(size=(40, 2)) * 1e3
    np.testing.assert_array_equal(norms(v), np.hypot(v[:, 0], v[:, 1]))
    w = np.random.default_rng(6).normal(size=(40, 3))
    np.testing.assert_array_equal(norms(w), np.linalg.norm(w, axis=1))


def test_a_3d_control_without_elevations_flies_level_and_a_2d_one_has_none():
    assert level_elevations(None, 3, 2) is None
    assert level_elevations(np.ones(3), 3, 2) is None
    np.testing.assert_array_equal(level_elevations(None, 3, 3), np.zeros(3))
    np.testing.assert_array_equal(level_elevations([0.1, 0.2, 0.3], 3, 3), [0.1, 0.2, 0.3])


def test_lifted_puts_planar_positions_at_the_altitude_and_keeps_3d_ones():
    from eospp.geometry.lift import lifted

    flat = np.array([[[1.0, 2.0], [3.0, 4.0]]])  # (T+1, N, 2)
    up = lifted(flat, 7.5)
    assert up.shape == (1, 2, 3) and np.array_equal(up[..., :2], flat)
    assert np.all(up[..., 2] == 7.5)
    solid = np.array([[1.0, 2.0, 3.0]])
    assert lifted(solid, 7.5) is solid  # not copied


def test_heights_are_the_z_of_3d_positions_and_none_for_planar_ones():
    from eospp.geometry.lift import heights

    assert heights(np.array([[1.0, 2.0], [3.0, 4.0]])) is None
    np.testing.assert_array_equal(heights(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])),
                                  [3.0, 6.0])
