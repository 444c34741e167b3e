"""The world ↔ planner interface in 2D and 3D (issue 12)."""

import numpy as np
import pytest

from eospp.observation import Limits, Observation, Plan, velocity_3d


def _observation(d: int, **changes) -> Observation:
    fields = dict(step=0, positions=np.array([[1.0] * d, [4.0] * d]),
                  targets=np.full((2, d), 8.0), obstacle_centers=np.zeros((0, d)),
                  obstacle_radii=np.zeros(0), obstacle_velocities=np.zeros((0, d)),
                  obstacle_clearance=1.0, limits=Limits(), bounds=[[0.0, 10.0]] * d)
    fields.update(changes)
    return Observation(**fields)


def test_the_dimension_is_the_rows_of_bounds():
    assert _observation(2).dimension == 2
    o = _observation(3)
    assert o.dimension == 3 and o.velocities.shape == (2, 3)
    assert o.cylinder_centers.shape == (0, 2) and o.cylinder_z.shape == (0, 2)


@pytest.mark.parametrize("changes, field", [
    (dict(positions=np.zeros((2, 2))), "positions"),
    (dict(targets=np.zeros((2, 2))), "targets"),
    (dict(bounds=[[0.0, 1.0]] * 4), "bounds"),
    (dict(cylinder_centers=[[5.0, 5.0]], cylinder_radii=[1.0]), "cylinder"),
    (dict(cylinder_centers=[[5.0, 5.0]], cylinder_radii=[1.0], cylinder_z=[[3.0, 1.0]]),
     "cylinder_z"),
])
def test_bad_3d_observations_name_their_field(changes, field):
    with pytest.raises(ValueError, match=field):
        _observation(3, **changes)


def test_cylinders_are_3d_only():
    with pytest.raises(ValueError, match="3D workspace"):
        _observation(2, cylinder_centers=[[5.0, 5.0]], cylinder_radii=[1.0],
                     cylinder_z=[[0.0, 3.0]])


def test_a_vertical_speed_limit_is_3d_only():
    # a 2D observation has no vertical to limit, so the planners ask for the limit, never
    # for the dimension
    with pytest.raises(ValueError, match=r"limits\.max_vertical_speed: needs a 3D workspace"):
        _observation(2, limits=Limits(max_vertical_speed=1.0))
    with pytest.raises(ValueError, match="uav_vertical_speeds: needs a 3D workspace"):
        _observation(2, uav_vertical_speeds=[1.0, 1.0])
    assert _observation(2).vertical_speeds() is None
    assert _observation(3, limits=Limits(max_vertical_speed=1.0)).vertical_speeds() == 1.0


def test_a_3d_plan_flies_its_speed_along_heading_and_elevation():
    rng = np.random.default_rng(0)
    speeds, psi = rng.uniform(0, 2, 50), rng.uniform(0, 2 * np.pi, 50)
    phi = rng.uniform(-np.pi / 2, np.pi / 2, 50)
    plan = Plan(levels=np.zeros(50, int), headings=psi, speeds=speeds, feasible=True,
                elevations=phi)
    v = plan.velocities
    assert v.shape == (50, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), speeds)
    np.testing.assert_allclose(v[:, 2], speeds * np.sin(phi))
    np.testing.assert_allclose(np.arctan2(v[:, 1], v[:, 0]) % (2 * np.pi), psi, atol=1e-12)
    np.testing.assert_array_equal(velocity_3d(speeds, psi, np.zeros(50))[:, :2],
                                  Plan(plan.levels, psi, speeds, True).velocities)


def test_a_2d_plan_flies_level_in_3d_and_a_3d_plan_not_in_2d():
    flat = Plan(levels=np.zeros(2, int), headings=np.array([0.0, 1.0]),
                speeds=np.array([1.0, 2.0]), feasible=True)
    v = flat.velocities_in(3)
    assert v.shape == (2, 3) and not v[:, 2].any()
    tall = Plan(levels=np.zeros(2, int), headings=np.zeros(2), speeds=np.ones(2),
                feasible=True, elevations=np.full(2, 0.5))
    with pytest.raises(ValueError, match="3D plan"):
        tall.velocities_in(2)


def test_a_mixed_swarm_carries_radii_and_speed_tables():
    plain = _observation(2)
    assert not plain.mixed
    np.testing.assert_array_equal(plain.radii(), [0.75, 0.75])
    np.testing.assert_array_equal(plain.speed_table()[1], Limits().speed_levels)
    mixed = _observation(2, uav_radii=[0.5, 1.0],
                         uav_speed_levels=[[0.0, 1.0, 3.0], [0.0, 1.5, 1.5]])
    assert mixed.mixed and mixed.speed_table().shape == (2, 3)
    np.testing.assert_array_equal(mixed.radii(), [0.5, 1.0])


@pytest.mark.parametrize("changes, field", [
    (dict(uav_radii=[0.5]), "uav_radii"),
    (dict(uav_radii=[0.5, 0.0]), "uav_radii"),
    (dict(uav_speed_levels=[[0.0, 1.0], [0.5, 1.0]]), "uav_speed_levels"),
    (dict(uav_speed_levels=[[0.0, 1.0], [0.0, -1.0]]), "uav_speed_levels"),
])
def test_bad_class_data_names_its_field(changes, field):
    with pytest.raises(ValueError, match=field):
        _observation(2, **changes)
