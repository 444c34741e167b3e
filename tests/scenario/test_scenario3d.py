"""3D scenarios and mixed swarms (issue 12): the contract loads, bad input is one line naming
the field, formations and instances in 3D, and every 2D scenario stays as it was."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from eospp.geometry.distance import cylinder_distance
from eospp.observation import SEPARATION_MARGIN, required_separation
from eospp.scenario import (
    Formation,
    ObstacleKind,
    ScenarioError,
    UAVClass,
    builtin_names,
    builtin_scenario,
    parse_scenario,
    require_2d,
    require_single_class,
)
from eospp.scenario.formations import fibonacci_sphere

BUILTINS_3D = ("3d-calm", "3d-city", "3d-mixed", "3d-scale-1000", "show-takeoff-landing",
               "show-1000-3d", "show-5000-3d")
MIXED = ("mixed",)

WORKSPACE = "[workspace]\nbounds = [[0.0, 60.0], [0.0, 60.0], [0.0, 30.0]]\n"
SWARM = ('[swarm]\nstart  = { kind = "grid", rows = 3, cols = 3, layers = 3, spacing = 2.0, '
         'center = [30.0, 30.0, 15.0] }\n'
         'target = { kind = "sphere", radius = 12.0, center = [30.0, 30.0, 15.0] }\n')
BASE = WORKSPACE + SWARM
SPHERE = '[[obstacles]]\nkind = "sphere"\ncenter = [30.0, 30.0, 22.0]\nradius = 3.0\n'
CYLINDER = ('[[obstacles]]\nkind = "cylinder"\ncenter = [12.0, 48.0]\nradius = 4.0\n'
            'z = [0.0, 25.0]\n')
# The contract of issue 12, with its sphere at z = 22 (the issue's z = 20 is 3 m from the
# top of the start block, inside the 4 m clearance) and its building at (12, 48) (the
# issue's (20, 40) stands on a target point of the sphere)
CONTRACT = (BASE + "[limits]\nspeed_levels = [0.0, 0.75, 1.5, 2.0]\nmax_vertical_speed = 1.0\n"
            + SPHERE + CYLINDER + "[wind]\nvelocity = [0.25, 0.5, 0.0]\n")

TWO_D_GRID = '[swarm]\nstart = { kind = "grid", rows = 3, cols = 4, spacing = 2.5 }\n'
CLASSES = ('[[swarm.classes]]\ncount = 6\nradius = 0.5\nspeed_levels = [0.0, 1.0, 2.0, 3.0]\n'
           '[[swarm.classes]]\ncount = 6\nradius = 1.0\nspeed_levels = [0.0, 0.5, 1.0]\n')


def test_the_contract_loads_as_a_3d_scenario():
    s = parse_scenario(CONTRACT)
    assert s.dimensions == 3 and s.size == 27
    assert s.bounds == ((0.0, 60.0), (0.0, 60.0), (0.0, 30.0))
    assert s.start_positions().shape == (27, 3) and s.target_positions().shape == (27, 3)
    assert s.limits.max_vertical_speed == 1.0
    ball, building = s.obstacles
    assert ball.kind == ObstacleKind.SPHERE and ball.center == (30.0, 30.0, 22.0)
    assert ball.velocity == (0.0, 0.0, 0.0) and ball.z is None
    assert building.kind == ObstacleKind.CYLINDER and building.center == (12.0, 48.0)
    assert building.z == (0.0, 25.0) and building.velocity == (0.0, 0.0, 0.0)
    assert s.wind.velocity == (0.25, 0.5, 0.0)


def test_the_issues_literal_example_is_rejected_naming_the_point_in_the_clearance():
    literal = CONTRACT.replace("[30.0, 30.0, 22.0]", "[30.0, 30.0, 20.0]")
    with pytest.raises(ScenarioError, match=r"swarm\.start: point 22 .*obstacles\[0\]"):
        parse_scenario(literal)
    literal = CONTRACT.replace("[12.0, 48.0]", "[20.0, 40.0]")
    with pytest.raises(ScenarioError, match=r"swarm\.target: .*obstacles\[1\].*inside"):
        parse_scenario(literal)


# (TOML text, the field the message must name, a word saying what is wrong)
REJECTED_3D = {
    "cylinder-without-z": (BASE + CYLINDER.replace("z = [0.0, 25.0]\n", ""),
                           "obstacles[0].z", "missing (a cylinder needs z = [bottom, top])"),
    "2-element-center": (WORKSPACE + SWARM.replace("[30.0, 30.0, 15.0] }\ntarget",
                                                   "[30.0, 30.0] }\ntarget"),
                         "swarm.start.center", "must have 3 numbers in a 3D workspace, got 2"),
    "sphere-start-without-count": (
        WORKSPACE + '[swarm]\nstart = { kind = "sphere", radius = 5.0, '
        'center = [30.0, 30.0, 15.0] }', "swarm.start.count", "missing"),
    "no-center-in-3d": (WORKSPACE + '[swarm]\nstart = { kind = "grid", layers = 2 }',
                        "swarm.start.center", "missing"),
    "no-formation-in-3d": (WORKSPACE, "swarm.start", "no default formation"),
    "no-target-in-3d": (WORKSPACE + SWARM.split("target")[0], "swarm.target",
                        "no default formation"),
    "2d-points-in-3d": (WORKSPACE + '[swarm]\nstart = { kind = "points", points = '
                        '[[1.0, 1.0]] }', "swarm.start.points[0]", "3 numbers"),
    "four-row-workspace": ("[workspace]\nbounds = [[0.0, 1.0], [0.0, 1.0], [0.0, 1.0], "
                           "[0.0, 1.0]]", "workspace.bounds", "third row"),
    "flat-z": ("[workspace]\nbounds = [[0.0, 60.0], [0.0, 60.0], [5.0, 5.0]]",
               "workspace.bounds[2]", "max must be > min"),
    "sphere-2-center": (BASE + "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 1.0",
                        "obstacles[0].center", "3 numbers"),
    "sphere-2-velocity": (BASE + "[[obstacles]]\ncenter = [5.0, 5.0, 5.0]\nradius = 1.0\n"
                          "velocity = [1.0, 0.0]", "obstacles[0].velocity", "3 numbers"),
    "sphere-with-z": (BASE + SPHERE + "z = [0.0, 1.0]", "obstacles[0].z", "only a cylinder"),
    "moving-cylinder": (BASE + SPHERE + CYLINDER + "velocity = [1.0, 0.0, 0.0]",
                        "obstacles[1].velocity", "static"),
    "cylinder-3-center": (BASE + CYLINDER.replace("[12.0, 48.0]", "[12.0, 48.0, 0.0]"),
                          "obstacles[0].center", "axis [x, y], got 3"),
    "cylinder-upside-down": (BASE + CYLINDER.replace("[0.0, 25.0]", "[25.0, 0.0]"),
                             "obstacles[0].z", "top must be > bottom"),
    "cylinder-one-z": (BASE + CYLINDER.replace("[0.0, 25.0]", "[25.0]"), "obstacles[0].z",
                       "two numbers"),
    "bad-obstacle-kind": (BASE + SPHERE.replace('"sphere"', '"box"'), "obstacles[0].kind",
                          "one of"),
    "2d-wind-in-3d": (BASE + "[wind]\nvelocity = [0.25, 0.5]", "wind.velocity", "3 numbers"),
    "2d-gust-in-3d": (BASE + "[wind]\nvelocity = [0.25, 0.5, 0.0]\n[[wind.gusts]]\nstep = 3\n"
                      "velocity = [0.0, 1.0]", "wind.gusts[0].velocity", "3 numbers"),
    "blocking-in-3d": (BASE + '[random_obstacles]\nplacement = "blocking"',
                       "random_obstacles.placement", "2D only"),
    "zero-vertical-speed": (BASE + "[limits]\nmax_vertical_speed = 0.0",
                            "limits.max_vertical_speed", "> 0"),
    "start-above-the-workspace": (BASE.replace("[30.0, 30.0, 15.0] }\ntarget",
                                               "[30.0, 30.0, 29.0] }\ntarget"),
                                  "swarm.start", "outside"),
    "start-in-building": (BASE + CYLINDER.replace("[12.0, 48.0]", "[30.0, 24.5]"),
                          "swarm.start", "obstacles[0]"),
    "start-in-building-clearance": (BASE + CYLINDER.replace("[12.0, 48.0]", "[30.0, 23.5]"),
                                    "swarm.start", "obstacles[0]"),
    "target-in-sphere-clearance": (BASE + SPHERE.replace("[30.0, 30.0, 22.0]",
                                                         "[30.0, 30.0, 27.0]"),
                                   "swarm.target", "clearance sphere"),
    "layers-too-tight": (BASE.replace("spacing = 2.0", "spacing = 1.0"), "swarm.start",
                         "d_uav"),
    # the 3D keys in a 2D workspace
    "sphere-formation-in-2d": ('[swarm]\ntarget = { kind = "sphere", radius = 5.0 }',
                               "swarm.target.kind", "3D workspace"),
    "layers-in-2d": ('[swarm]\nstart = { kind = "grid", layers = 2 }', "swarm.start.layers",
                     "3D workspace"),
    "cylinder-in-2d": ('[[obstacles]]\nkind = "cylinder"\ncenter = [5.0, 5.0]\nradius = 1.0\n'
                       "z = [0.0, 1.0]", "obstacles[0].kind", "3D workspace"),
    "vertical-speed-in-2d": ("[limits]\nmax_vertical_speed = 1.0", "limits.max_vertical_speed",
                             "3D workspace"),
    "3d-wind-in-2d": ("[wind]\nvelocity = [0.25, 0.5, 0.0]", "wind.velocity", "two numbers"),
    # mixed swarms
    "classes-sum": (TWO_D_GRID + CLASSES.replace("count = 6", "count = 5", 1), "swarm.classes",
                    "sum to 11 but swarm.start has 12"),
    "class-no-levels": (TWO_D_GRID + "[[swarm.classes]]\ncount = 12\nradius = 0.5",
                        "swarm.classes[0].speed_levels", "missing"),
    "class-no-count": (TWO_D_GRID + "[[swarm.classes]]\nradius = 0.5\nspeed_levels = [0, 1]",
                       "swarm.classes[0].count", "missing"),
    "class-no-radius": (TWO_D_GRID + "[[swarm.classes]]\ncount = 12\nspeed_levels = [0, 1]",
                        "swarm.classes[0].radius", "missing"),
    "class-zero-radius": (TWO_D_GRID + CLASSES.replace("radius = 0.5", "radius = 0.0"),
                          "swarm.classes[0].radius", "> 0"),
    "class-no-hover": (TWO_D_GRID + CLASSES.replace("[0.0, 0.5, 1.0]", "[0.5, 1.0]"),
                       "swarm.classes[1].speed_levels", "first level must be 0"),
    "class-decreasing": (TWO_D_GRID + CLASSES.replace("[0.0, 0.5, 1.0]", "[0.0, 1.0, 0.5]"),
                         "swarm.classes[1].speed_levels", "strictly increasing"),
    "class-cannot-move": (TWO_D_GRID + CLASSES.replace("[0.0, 0.5, 1.0]", "[0.0, 1e-12]"),
                          "swarm.classes[1].speed_levels", "tau"),
    "class-unknown-key": (TWO_D_GRID + CLASSES + 'colour = "red"',
                          "swarm.classes[1].colour", "unknown"),
    "class-vertical-speed-in-2d": (TWO_D_GRID + CLASSES + "max_vertical_speed = 1.0",
                                   "swarm.classes[1].max_vertical_speed", "3D workspace"),
    "classes-not-tables": (TWO_D_GRID + "classes = 3", "swarm.classes", "array of tables"),
    "large-class-too-close": (TWO_D_GRID.replace("2.5", "1.9") + CLASSES, "swarm.start",
                              "sum of their classes' radii"),
    "targets-too-close-for-the-largest": (
        TWO_D_GRID + 'target = { kind = "circle", radius = 3.5 }\n' + CLASSES,
        "swarm.target", "largest class"),
}


@pytest.mark.parametrize(("text", "field", "problem"), REJECTED_3D.values(),
                         ids=REJECTED_3D.keys())
def test_bad_3d_and_mixed_input_is_one_line_naming_the_field(text, field, problem):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(field + ":") or f" {field}" in message, message
    assert problem in message, message


# --- formations in 3D ---------------------------------------------------------------------------

def test_grid_with_layers_is_a_block_layer_by_layer():
    f = Formation(kind="grid", rows=2, cols=3, layers=4, spacing=2.0, center=(10.0, 20.0, 5.0))
    pts = f.positions()
    assert f.size() == 24 and pts.shape == (24, 3)
    assert np.allclose(pts.mean(axis=0), (10.0, 20.0, 5.0))
    assert np.allclose(np.unique(pts[:, 2]), [2.0, 4.0, 6.0, 8.0])
    assert np.all(np.diff(pts[:, 2]) >= 0.0)  # z-major order
    flat = Formation(kind="grid", rows=2, cols=3, spacing=2.0, center=(10.0, 20.0)).positions()
    assert np.allclose(pts[:6, :2], flat)  # each layer is the 2D grid
    assert np.isclose(pdist(pts).min(), 2.0)


def test_grid_without_layers_circle_and_line_lie_horizontal_at_the_centre_height():
    for kind in ("grid", "circle", "line"):
        f = Formation(kind=kind, center=(30.0, 30.0, 12.5), radius=8.0, count=7, rotation=20.0)
        flat = dataclasses.replace(f, center=(30.0, 30.0)).positions(7)
        pts = f.positions(7)
        assert pts.shape == (len(flat), 3)
        assert np.allclose(pts[:, 2], 12.5)
        assert np.allclose(pts[:, :2], flat)  # same points, same rotation, as in 2D


def test_points_take_three_coordinates():
    f = Formation(kind="points", points=((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))
    assert f.dimensions == 3
    assert np.array_equal(f.positions(), [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])


@pytest.mark.parametrize("n", [1, 2, 9, 27, 100, 1000])
def test_fibonacci_sphere_spreads_n_points_evenly_over_the_sphere(n):
    unit = fibonacci_sphere(n)
    assert unit.shape == (n, 3)
    assert np.allclose(np.linalg.norm(unit, axis=1), 1.0)
    assert np.all(np.abs(unit[:, 2]) < 1.0)  # no point at a pole
    assert np.allclose(unit[:, 2].mean(), 0.0, atol=1e-12)  # equal-area bands
    if n >= 9:  # neighbours about sqrt(4π/n) apart: none much closer
        assert pdist(unit).min() > 0.5 * np.sqrt(4.0 * np.pi / n)


def test_sphere_formation_is_a_fibonacci_sphere_about_its_centre_rotated_about_z():
    f = Formation(kind="sphere", radius=12.0, center=(30.0, 30.0, 15.0), rotation=90.0)
    pts = f.positions(27)
    assert np.allclose(np.linalg.norm(pts - (30.0, 30.0, 15.0), axis=1), 12.0)
    turned = 12.0 * fibonacci_sphere(27) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]).T
    assert np.allclose(pts - (30.0, 30.0, 15.0), turned)


# --- instances in 3D ----------------------------------------------------------------------------

def test_3d_instance_moves_spheres_keeps_cylinders_and_blows_3d_wind(rng):
    text = (CONTRACT.replace("radius = 3.0\n", "radius = 3.0\nvelocity = [0.5, 0.0, -0.25]\n")
            + "[[wind.gusts]]\nstep = 10\nvelocity = [0.0, 0.0, -0.5]\n")
    inst = parse_scenario(text).instantiate(rng)
    assert inst.start.shape == (27, 3) and inst.targets.shape == (27, 3)
    assert inst.obstacle_centers.shape == (1, 3) and inst.obstacle_velocities.shape == (1, 3)
    assert np.allclose(inst.obstacles_at(5), [[30.0 + 0.5, 30.0, 22.0 - 0.25]])  # 5 τ = 1 s
    assert np.array_equal(inst.cylinder_centers, [[12.0, 48.0]])
    assert np.array_equal(inst.cylinder_radii, [4.0])
    assert np.array_equal(inst.cylinder_z, [[0.0, 25.0]])
    assert np.array_equal(inst.wind_at(3), [0.25, 0.5, 0.0])
    assert np.array_equal(inst.wind_at(10), [0.0, 0.0, -0.5])


def test_3d_wind_before_its_onset_is_a_zero_3_vector(rng):
    inst = parse_scenario(BASE + "[wind]\nvelocity = [0.1, 0.0, 0.2]\nonset_step = 4\n"
                          ).instantiate(rng)
    assert np.array_equal(inst.wind_at(0), np.zeros(3))


def test_random_obstacles_in_3d_are_spheres_inside_the_box_clear_of_the_swarm():
    s = parse_scenario(BASE + '[random_obstacles]\ncount = 4\nradius = 1.5\n')
    for seed in range(5):
        inst = s.instantiate(np.random.default_rng(seed))
        c = inst.obstacle_centers
        assert c.shape == (4, 3)
        lows, highs = np.array(s.bounds).T
        assert np.all((c >= lows) & (c <= highs))
        points = np.vstack([inst.start, inst.targets])
        gap = np.linalg.norm(points[:, None] - c[None], axis=-1)
        assert gap.min() >= 1.5 + s.limits.d_obs + s.planner.delta


def test_3d_builtins_load_validate_and_keep_their_obstacles_clear():
    for name in BUILTINS_3D:
        s = builtin_scenario(name)
        assert s.dimensions == 3, name
        assert s.start_positions().shape == (s.size, 3)
        inst = s.instantiate(np.random.default_rng(0))
        for k in range(len(inst.cylinder_radii)):
            axis = np.array([*inst.cylinder_centers[k], 0.0])
            for pts in (inst.start, inst.targets):
                gap = cylinder_distance(pts - axis, inst.cylinder_radii[k],
                                        *inst.cylinder_z[k])
                assert gap.min() >= s.limits.d_obs, (name, k)
    assert builtin_scenario("3d-calm").target.kind == "sphere"
    assert len(builtin_scenario("3d-city").obstacles) >= 5
    assert builtin_scenario("3d-city").wind.velocity[2] == 0.0
    assert builtin_scenario("3d-scale-1000").size == 1000
    show = builtin_scenario("show-5000-3d")
    assert show.size == 5000 and show.run.offline and show.target.kind == "sphere"
    sphere = show.leg_positions()[0]
    gaps = cKDTree(sphere).query(sphere, k=2)[0][:, 1]
    assert 3.0 <= gaps.min() < 3.2  # show spacing
    assert np.allclose(np.diff(np.unique(show.start_positions()[:, 0])), 3.0)


# --- mixed swarms -------------------------------------------------------------------------------

def test_classes_split_the_start_formation_in_order():
    s = parse_scenario(TWO_D_GRID + CLASSES)
    assert s.classes == (UAVClass(6, 0.5, (0.0, 1.0, 2.0, 3.0)),
                         UAVClass(6, 1.0, (0.0, 0.5, 1.0)))
    assert np.array_equal(s.class_index(), [0] * 6 + [1] * 6)
    assert np.array_equal(s.uav_radii(), [0.5] * 6 + [1.0] * 6)
    sep = s.separations()
    assert sep[0, 1] == 1.0 and sep[0, 11] == 1.5 and sep[10, 11] == 2.0


def test_two_default_class_uavs_need_exactly_d_uav():
    assert SEPARATION_MARGIN == 0.0
    s = builtin_scenario("calm")
    assert s.classes == ()
    assert np.all(s.uav_radii() == s.limits.d_uav / 2.0)
    assert np.all(s.separations() == s.limits.d_uav)
    assert required_separation(s.limits.uav_radius, s.limits.uav_radius) == s.limits.d_uav


def test_a_class_without_its_own_vertical_speed_takes_the_swarms():
    text = (BASE + "[limits]\nmax_vertical_speed = 0.8\n[[swarm.classes]]\ncount = 20\n"
            "radius = 0.75\nspeed_levels = [0.0, 1.0]\n[[swarm.classes]]\ncount = 7\n"
            "radius = 0.75\nspeed_levels = [0.0, 1.0]\nmax_vertical_speed = 0.3\n")
    s = parse_scenario(text)
    assert [c.max_vertical_speed for c in s.classes] == [0.8, 0.3]


def test_a_2d_scenario_built_in_code_refuses_a_vertical_speed_limit():
    # the file's rule holds for a scenario made in code too (`Scenario.validate`), so a 2D
    # world never has a vertical speed to limit
    s = builtin_scenario("calm")
    s.validate()
    with pytest.raises(ScenarioError, match=r"^limits.max_vertical_speed: only in a 3D"):
        dataclasses.replace(s, limits=dataclasses.replace(s.limits,
                                                          max_vertical_speed=1.0)).validate()
    mixed = builtin_scenario("mixed")
    slow = dataclasses.replace(mixed.classes[1], max_vertical_speed=1.0)
    with pytest.raises(ScenarioError,
                       match=r"^swarm.classes\[1\].max_vertical_speed: only in a 3D"):
        dataclasses.replace(mixed, classes=(mixed.classes[0], slow)).validate()


def test_mixed_builtin_is_2d_with_two_classes_through_a_blocking_obstacle():
    s = builtin_scenario("mixed")
    assert s.dimensions == 2 and len(s.classes) == 2
    assert s.random_obstacles.placement == "blocking"
    small, large = s.classes
    assert small.radius < large.radius and max(small.speed_levels) > max(large.speed_levels)
    inst = s.instantiate(np.random.default_rng(3))
    assert inst.obstacle_centers.shape == (1, 2)


# --- refusing 3D and mixed swarms in one line, for a caller that takes neither --------------

@pytest.mark.parametrize("name", BUILTINS_3D)
def test_require_2d_refuses_3d_scenarios_in_one_line(name):
    with pytest.raises(ScenarioError) as info:
        require_2d(builtin_scenario(name))
    assert str(info.value).startswith("workspace.bounds: ")
    assert "2D only here (eospp run, eospp.run and eospp.env fly 3D" in str(info.value)
    assert "\n" not in str(info.value)


def test_require_single_class_refuses_a_mix_but_not_the_default_class():
    with pytest.raises(ScenarioError, match=r"^swarm\.classes: .*one class only here "
                                            r"\(eospp run, eospp\.run and eospp\.env fly"):
        require_single_class(builtin_scenario("mixed"))
    plain = parse_scenario("[[swarm.classes]]\ncount = 9\nradius = 0.75\n"
                           "speed_levels = [0.0, 0.75, 1.5, 2.0]\n")
    require_single_class(plain)
    require_2d(plain)


@pytest.mark.parametrize("name", [n for n in builtin_names()
                                  if n not in BUILTINS_3D + MIXED])
def test_2d_builtins_are_flyable_and_unchanged_in_shape(name):
    s = builtin_scenario(name)
    require_2d(s)
    require_single_class(s)
    assert s.dimensions == 2 and s.classes == () and s.limits.max_vertical_speed is None
    assert all(o.kind == ObstacleKind.SPHERE and o.z is None and len(o.velocity) == 2
               for o in s.obstacles)
    inst = s.instantiate(np.random.default_rng(0))
    assert inst.start.shape[1] == 2 and inst.obstacle_centers.shape[1] == 2
    assert inst.wind_at(0).shape == (2,) and inst.cylinder_radii.shape == (0,)


def test_an_explicit_sphere_kind_in_2d_is_the_default_disc():
    text = "[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 1.0\n"
    assert (parse_scenario(text.replace("[[obstacles]]\n", '[[obstacles]]\nkind = "sphere"\n'))
            == parse_scenario(text))


def test_a_static_obstacle_built_in_python_gets_a_zero_velocity_of_its_dimension():
    from eospp.scenario import Obstacle

    assert Obstacle(center=(1.0, 2.0), radius=1.0).velocity == (0.0, 0.0)
    assert Obstacle(center=(1.0, 2.0, 3.0), radius=1.0).velocity == (0.0, 0.0, 0.0)
    assert Obstacle(center=(1.0, 2.0), radius=1.0, kind=ObstacleKind.CYLINDER,
                    z=(0.0, 5.0)).velocity == (0.0, 0.0, 0.0)
