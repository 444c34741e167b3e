"""Scenario files: validation (SPEC §7), built-ins and formations (SPEC §4), randomness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from eospp.scenario import (
    ScenarioError,
    builtin_names,
    builtin_scenario,
    builtin_text,
    load_scenario,
    parse_scenario,
)

PAPER_BUILTINS = ("calm", "obstacle", "obstacle-blocking", "wind")

SPEC_EXAMPLE = """
name = "obstacle"
[workspace]
bounds = [[0.0, 60.0], [0.0, 60.0]]
[swarm]
start  = { kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [30.0, 30.0] }
target = { kind = "circle", radius = 25.0, center = [30.0, 30.0] }
[limits]
tau = 0.2
speed_levels = [0.0, 0.75, 1.5, 2.0]
d_uav = 1.5
d_obs = 1.0
[[obstacles]]
center = [20.0, 30.0]
radius = 2.5
velocity = [0.0, 0.0]
[random_obstacles]
count = 1
radius = 2.5
placement = "uniform"
[wind]
velocity = [0.25, 0.5]
onset_step = 12
[run]
max_steps = 500
arrival_tolerance = 0.25
collision_distance = 0.5
[planner]
[[wind.gusts]]
step = 40
velocity = [0.0, -0.8]
[faults]
position_noise = 0.05
sensing_range = 8.0
[[faults.dropouts]]
uav = 3
step = 20
"""

OBSTACLE = '[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 1.0\n'
WIND = '[wind]\nvelocity = [0.1, 0.0]\n'
TWO_POINTS = ('[swarm]\nstart = { kind = "points", points = [[10.0, 10.0], [20.0, 10.0]] }\n'
              'target = { kind = "points", points = [[10.0, 40.0], [20.0, 40.0]] }\n')

# (TOML text, the field the message must name, a word saying what is wrong)
REJECTED = {
    # not valid TOML
    "unclosed-table": ("[limits\ntau = 0.2", "<string>", "not valid TOML"),
    "two-values": ("[limits]\ntau = 0.2 0.3", "<string>", "not valid TOML"),
    # unknown keys, top level and nested
    "unknown-top": ('colour = "red"', "colour", "unknown"),
    "unknown-limits": ("[limits]\ntua = 0.2", "limits.tua", "unknown"),
    "unknown-swarm": ("[swarm]\nstart_formation = 1", "swarm.start_formation", "unknown"),
    "unknown-formation": ('[swarm]\nstart = { kind = "grid", rows = 3, cols = 3, radius = 2.0 }',
                          "swarm.start.radius", "unknown"),
    "unknown-obstacle": (OBSTACLE + "speed = [1.0, 0.0]", "obstacles[0].speed", "unknown"),
    "unknown-wind": (WIND + "onset = 3", "wind.onset", "unknown"),
    "unknown-gust": (WIND + "[[wind.gusts]]\nstep = 4\nvelocity = [0.0, 1.0]\nduration = 2",
                     "wind.gusts[0].duration", "unknown"),
    "unknown-run": ("[run]\nmax_step = 100", "run.max_step", "unknown"),
    "unknown-planner": ("[planner]\nlamda = 60", "planner.lamda", "unknown"),
    "unknown-workspace": ("[workspace]\nbound = [[0.0, 1.0], [0.0, 1.0]]", "workspace.bound",
                          "unknown"),
    "unknown-random": ("[random_obstacles]\nplacment = \"blocking\"",
                       "random_obstacles.placment", "unknown"),
    "unknown-faults": ("[faults]\nnoise = 0.1", "faults.noise", "unknown"),
    "unknown-dropout": ("[[faults.dropouts]]\nuav = 1\nstep = 3\nwhen = 2",
                        "faults.dropouts[0].when", "unknown"),
    # missing fields
    "obstacle-no-radius": ("[[obstacles]]\ncenter = [5.0, 5.0]", "obstacles[0].radius",
                           "missing"),
    "obstacle-no-center": ("[[obstacles]]\nradius = 1.0", "obstacles[0].center", "missing"),
    "points-no-points": ('[swarm]\ntarget = { kind = "points" }', "swarm.target.points",
                         "missing"),
    "wind-no-velocity": ("[wind]\nonset_step = 4", "wind.velocity", "missing"),
    "formation-no-kind": ("[swarm]\nstart = { rows = 3 }", "swarm.start.kind", "missing"),
    "line-start-no-count": ('[swarm]\nstart = { kind = "line", spacing = 2.0 }',
                            "swarm.start.count", "missing"),
    "gust-no-step": (WIND + "[[wind.gusts]]\nvelocity = [0.0, 1.0]", "wind.gusts[0].step",
                     "missing"),
    "gust-no-velocity": (WIND + "[[wind.gusts]]\nstep = 4", "wind.gusts[0].velocity",
                         "missing"),
    "dropout-no-uav": ("[[faults.dropouts]]\nstep = 3", "faults.dropouts[0].uav", "missing"),
    # mistyped fields
    "string-for-number": ('[limits]\ntau = "0.2"', "limits.tau", "number"),
    "bool-for-number": ("[limits]\nd_uav = true", "limits.d_uav", "number"),
    "string-in-vector": ('[[obstacles]]\ncenter = [5.0, "north"]\nradius = 1.0',
                         "obstacles[0].center[1]", "number"),
    "string-radius": ('[[obstacles]]\ncenter = [5.0, 5.0]\nradius = "big"',
                      "obstacles[0].radius", "number"),
    "three-vector": ("[[obstacles]]\ncenter = [5.0, 5.0, 1.0]\nradius = 1.0",
                     "obstacles[0].center", "two numbers"),
    "float-for-int": ("[run]\nmax_steps = 100.0", "run.max_steps", "integer"),
    "float-rows": ('[swarm]\nstart = { kind = "grid", rows = 2.5, cols = 3 }',
                   "swarm.start.rows", "integer"),
    "string-bounds": ('[workspace]\nbounds = "60x60"', "workspace.bounds", "[[xmin"),
    "string-speed": ('[limits]\nspeed_levels = [0.0, "fast"]', "limits.speed_levels[1]",
                     "number"),
    "int-placement": ("[random_obstacles]\nplacement = 3", "random_obstacles.placement",
                      "string"),
    "bad-placement": ('[random_obstacles]\nplacement = "random"', "random_obstacles.placement",
                      "one of"),
    "bad-kind": ('[swarm]\nstart = { kind = "hexagon" }', "swarm.start.kind", "one of"),
    "int-name": ("name = 7", "name", "string"),
    "number-for-table": ("swarm = 3", "swarm", "table"),
    "table-for-array": ("[obstacles]\ncenter = [5.0, 5.0]\nradius = 1.0", "obstacles",
                        "array of tables"),
    "bad-check": ('[planner]\ncollision_check = "exact"', "planner.collision_check", "one of"),
    "float-onset-range": (WIND + "onset_range = [5.0, 30.0]", "wind.onset_range", "integers"),
    # negative or zero sizes
    "zero-tau": ("[limits]\ntau = 0.0", "limits.tau", "> 0"),
    "negative-tau": ("[limits]\ntau = -0.2", "limits.tau", "> 0"),
    "zero-d-uav": ("[limits]\nd_uav = 0.0", "limits.d_uav", "> 0"),
    "negative-d-uav": ("[limits]\nd_uav = -1.5", "limits.d_uav", "> 0"),
    "zero-d-obs": ("[limits]\nd_obs = 0", "limits.d_obs", "> 0"),
    "zero-spacing": ('[swarm]\nstart = { kind = "grid", rows = 3, cols = 3, spacing = 0.0 }',
                     "swarm.start.spacing", "> 0"),
    "zero-obstacle-radius": ("[[obstacles]]\ncenter = [5.0, 5.0]\nradius = 0.0",
                             "obstacles[0].radius", "> 0"),
    "negative-random-radius": ("[random_obstacles]\nradius = -2.5", "random_obstacles.radius",
                               "> 0"),
    "zero-circle-radius": ('[swarm]\ntarget = { kind = "circle", radius = 0.0 }',
                           "swarm.target.radius", "> 0"),
    "zero-max-steps": ("[run]\nmax_steps = 0", "run.max_steps", ">= 1"),
    "negative-max-steps": ("[run]\nmax_steps = -5", "run.max_steps", ">= 1"),
    "zero-tolerance": ("[run]\narrival_tolerance = 0.0", "run.arrival_tolerance", "> 0"),
    "negative-collision": ("[run]\ncollision_distance = -0.5", "run.collision_distance",
                           "> 0"),
    "zero-rows": ('[swarm]\nstart = { kind = "grid", rows = 0, cols = 3 }',
                  "swarm.start.rows", ">= 1"),
    "zero-count": ('[swarm]\ntarget = { kind = "circle", count = 0 }', "swarm.target.count",
                   ">= 1"),
    "zero-sensing": ("[faults]\nsensing_range = 0.0", "faults.sensing_range", "> 0"),
    "negative-noise": ("[faults]\nposition_noise = -0.05", "faults.position_noise", ">= 0"),
    "negative-speed": ("[limits]\nspeed_levels = [-1.0, 0.0, 1.0]", "limits.speed_levels[0]",
                       ">= 0"),
    "no-hover-level": ("[limits]\nspeed_levels = [0.5, 1.0, 2.0]", "limits.speed_levels",
                       "first level must be 0"),
    "empty-workspace": ("[workspace]\nbounds = [[0.0, 0.0], [0.0, 60.0]]",
                        "workspace.bounds[0]", "max must be > min"),
    "zero-budget": ("[planner]\nbudget_ms = 0", "planner.budget_ms", "number in (0, ∞)"),
    # nan and inf
    "nan-tau": ("[limits]\ntau = nan", "limits.tau", "finite"),
    "inf-tau": ("[limits]\ntau = inf", "limits.tau", "finite"),
    "inf-radius": ("[[obstacles]]\ncenter = [5.0, 5.0]\nradius = inf", "obstacles[0].radius",
                   "finite"),
    "nan-center": ("[[obstacles]]\ncenter = [nan, 5.0]\nradius = 1.0",
                   "obstacles[0].center[0]", "finite"),
    "inf-wind": ("[wind]\nvelocity = [inf, 0.0]", "wind.velocity[0]", "finite"),
    "inf-bounds": ("[workspace]\nbounds = [[0.0, inf], [0.0, 60.0]]",
                   "workspace.bounds[0][1]", "finite"),
    "minus-inf-spacing": ('[swarm]\nstart = { kind = "grid", rows = 3, cols = 3, '
                          'spacing = -inf }', "swarm.start.spacing", "finite"),
    "nan-d-obs": ("[limits]\nd_obs = nan", "limits.d_obs", "finite"),
    "nan-speed": ("[limits]\nspeed_levels = [0.0, nan]", "limits.speed_levels[1]", "finite"),
    "inf-tolerance": ("[run]\narrival_tolerance = inf", "run.arrival_tolerance", "finite"),
    "nan-random-radius": ("[random_obstacles]\nradius = nan", "random_obstacles.radius",
                          "finite"),
    "nan-rotation": ('[swarm]\nstart = { kind = "grid", rotation = nan }',
                     "swarm.start.rotation", "finite"),
    "nan-point": ('[swarm]\ntarget = { kind = "points", points = [[1.0, nan]] }',
                  "swarm.target.points[0][1]", "finite"),
    # start formation violating separation
    "grid-too-tight": ('[swarm]\nstart = { kind = "grid", rows = 3, cols = 3, spacing = 1.0 }',
                       "swarm.start", "d_uav"),
    "points-too-close": ('[swarm]\nstart = { kind = "points", points = [[10.0, 10.0], '
                         '[11.0, 10.0]] }\ntarget = { kind = "points", points = [[10.0, 40.0],'
                         ' [20.0, 40.0]] }', "swarm.start", "d_uav"),
    "d-uav-above-spacing": ("[limits]\nd_uav = 2.5", "swarm.start", "d_uav"),
    # start or target point inside an obstacle's clearance disk
    "start-in-obstacle": ("[[obstacles]]\ncenter = [30.0, 30.0]\nradius = 0.5", "swarm.start",
                          "obstacles[0]"),
    "start-in-clearance": ("[[obstacles]]\ncenter = [30.0, 33.2]\nradius = 0.5", "swarm.start",
                           "obstacles[0]"),
    "target-in-clearance": ("[[obstacles]]\ncenter = [56.5, 30.0]\nradius = 1.0",
                            "swarm.target", "obstacles[0]"),
    "second-obstacle": (OBSTACLE + "[[obstacles]]\ncenter = [55.0, 30.0]\nradius = 1.0",
                        "swarm.target", "obstacles[1]"),
    # points outside the workspace
    "target-circle-outside": ('[swarm]\ntarget = { kind = "circle", radius = 35.0 }',
                              "swarm.target", "outside"),
    "small-workspace": ("[workspace]\nbounds = [[0.0, 40.0], [0.0, 60.0]]", "swarm.target",
                        "outside"),
    "start-point-outside": ('[swarm]\nstart = { kind = "points", points = [[-1.0, 5.0], '
                            '[5.0, 5.0]] }\ntarget = { kind = "points", points = [[10.0, 10.0],'
                            ' [20.0, 10.0]] }', "swarm.start", "outside"),
    # start and target of different sizes
    "two-targets-for-nine": ('[swarm]\ntarget = { kind = "points", points = [[5.0, 5.0], '
                             '[10.0, 10.0]] }', "swarm.target", "9"),
    "circle-count-mismatch": ('[swarm]\ntarget = { kind = "circle", count = 8 }',
                              "swarm.target", "9"),
    "grid-size-mismatch": ('[swarm]\nstart = { kind = "grid", rows = 2, cols = 2 }\n'
                           'target = { kind = "grid", rows = 3, cols = 3, center = [10.0, 10.0]}',
                           "swarm.target", "4"),
    # other cross-field checks
    "dropout-out-of-range": ("[[faults.dropouts]]\nuav = 9\nstep = 3",
                             "faults.dropouts[0].uav", "9"),
    "onset-both-forms": (WIND + "onset_step = 3\nonset_range = [5, 30]", "wind.onset_range",
                         "not both"),
    "onset-range-reversed": (WIND + "onset_range = [30, 5]", "wind.onset_range", "first"),
    "lambda-below-mu": ("[planner]\nmu = 30\nlambda = 20", "planner.lambda", "mu"),
    "rate-above-one": ("[planner]\ncrossover_rate = 1.5", "planner.crossover_rate",
                       "number in [0, 1], got 1.5"),
}


@pytest.mark.parametrize(("text", "field", "problem"), REJECTED.values(), ids=REJECTED.keys())
def test_invalid_scenarios_are_rejected_with_one_line_naming_the_field(text, field, problem):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    message = str(info.value)
    assert "\n" not in message
    assert field in message
    assert problem in message


def test_start_circle_without_count_names_the_field():
    with pytest.raises(ScenarioError, match=r"swarm\.start(\.count)?:"):
        parse_scenario('[swarm]\nstart = { kind = "circle", radius = 5.0 }')


def test_load_scenario_rejects_bad_files_naming_them(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[limits\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"bad\.toml") as info:
        load_scenario(bad)
    assert "not valid TOML" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ScenarioError, match=r"missing\.toml"):
        load_scenario(tmp_path / "missing.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ScenarioError, match=r"binary\.toml"):
        load_scenario(binary)


def test_load_scenario_reads_a_valid_file_named_by_its_stem(tmp_path):
    path = tmp_path / "my-scenario.toml"
    path.write_text(TWO_POINTS, encoding="utf-8")
    scenario = load_scenario(path)
    assert scenario.name == "my-scenario"
    assert scenario.size == 2


# ---------------------------------------------------------------- accepted files


def test_spec_example_parses_with_every_value():
    s = parse_scenario(SPEC_EXAMPLE)
    assert s.name == "obstacle"
    assert s.bounds == ((0.0, 60.0), (0.0, 60.0))
    assert (s.start.kind, s.start.rows, s.start.cols, s.start.spacing) == ("grid", 3, 3, 2.0)
    assert (s.target.kind, s.target.radius) == ("circle", 25.0)
    assert s.limits.tau == 0.2 and s.limits.speed_levels == (0.0, 0.75, 1.5, 2.0)
    assert (s.limits.d_uav, s.limits.d_obs) == (1.5, 1.0)
    assert len(s.obstacles) == 1 and s.obstacles[0].center == (20.0, 30.0)
    assert s.obstacles[0].radius == 2.5 and s.obstacles[0].velocity == (0.0, 0.0)
    ro = s.random_obstacles
    assert (ro.count, ro.radius, ro.placement) == (1, 2.5, "uniform")
    assert s.wind.velocity == (0.25, 0.5) and s.wind.onset_step == 12
    assert [(g.step, g.velocity) for g in s.wind.gusts] == [(40, (0.0, -0.8))]
    assert (s.run.max_steps, s.run.arrival_tolerance, s.run.collision_distance) == (
        500, 0.25, 0.5)
    assert s.faults.position_noise == 0.05 and s.faults.sensing_range == 8.0
    assert [(d.uav, d.step) for d in s.faults.dropouts] == [(3, 20)]


def test_an_empty_file_gives_the_papers_defaults():
    s = parse_scenario("")
    assert s.size == 9 and s.bounds == ((0.0, 60.0), (0.0, 60.0))
    assert s.limits.tau == 0.2 and s.limits.speed_levels == (0.0, 0.75, 1.5, 2.0)
    assert (s.limits.d_uav, s.limits.d_obs) == (1.5, 1.0)
    assert (s.run.max_steps, s.run.arrival_tolerance, s.run.collision_distance) == (
        500, 0.25, 0.5)
    assert s.obstacles == () and s.random_obstacles is None and s.wind is None
    assert s.planner.collision_check == "swept" and s.planner.penalty_weight == 1.0
    assert s.planner.delta == 1.0 and s.planner.es.mu == 30 and s.planner.es.lam == 60


def test_builtin_names_lists_the_papers_scenarios():
    names = builtin_names()
    assert set(PAPER_BUILTINS) <= set(names)
    assert names == sorted(names)


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_loads_and_round_trips_through_its_text(name):
    s = builtin_scenario(name)
    assert s.name == name
    again = parse_scenario(builtin_text(name), default_name=name)
    assert again == s


def test_unknown_builtin_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="nope"):
        builtin_scenario("nope")


@pytest.mark.parametrize("name", PAPER_BUILTINS)
def test_paper_builtins_share_the_papers_setup(name):
    s = builtin_scenario(name)
    assert s.size == 9 and s.bounds == ((0.0, 60.0), (0.0, 60.0))
    assert s.limits.tau == 0.2 and s.limits.speed_levels == (0.0, 0.75, 1.5, 2.0)
    assert np.allclose(s.start_positions(), paper_grid())
    assert np.allclose(s.target_positions(), paper_circle())
    assert s.obstacles == ()


def test_paper_builtins_differ_as_the_paper_says():
    calm, obstacle = builtin_scenario("calm"), builtin_scenario("obstacle")
    blocking, wind = builtin_scenario("obstacle-blocking"), builtin_scenario("wind")
    assert calm.random_obstacles is None and calm.wind is None
    assert (obstacle.random_obstacles.count, obstacle.random_obstacles.radius,
            obstacle.random_obstacles.placement) == (1, 2.5, "uniform")
    assert obstacle.wind is None
    assert (blocking.random_obstacles.count, blocking.random_obstacles.radius,
            blocking.random_obstacles.placement) == (1, 2.5, "blocking")
    assert wind.random_obstacles is None
    assert wind.wind.velocity == (0.25, 0.5) and wind.wind.onset_range == (5, 30)


# ---------------------------------------------------------------- formations


def paper_grid() -> np.ndarray:
    return np.array([[x, y] for y in (28.0, 30.0, 32.0) for x in (28.0, 30.0, 32.0)])


def paper_circle(n: int = 9, radius: float = 25.0, center=(30.0, 30.0)) -> np.ndarray:
    k = np.arange(n)
    return np.asarray(center) + radius * np.column_stack(
        [np.cos(2 * np.pi * k / n), np.sin(2 * np.pi * k / n)])


def formation(text: str, which: str = "start") -> np.ndarray:
    s = parse_scenario(f"[swarm]\n{which} = {text}\n")
    return s.start_positions() if which == "start" else s.target_positions()


def test_grid_formation_is_centred_with_the_given_spacing():
    pts = formation('{ kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [30.0, 30.0] }')
    assert sorted(map(tuple, pts)) == sorted(map(tuple, paper_grid()))
    pts = formation('{ kind = "grid", rows = 2, cols = 4, spacing = 3.0, center = [10.0, 20.0] }')
    assert pts.shape == (8, 2)
    assert sorted(set(pts[:, 0])) == [5.5, 8.5, 11.5, 14.5]
    assert sorted(set(pts[:, 1])) == [18.5, 21.5]


def test_circle_formation_puts_point_k_at_angle_2_pi_k_over_n():
    pts = formation('{ kind = "circle", radius = 25.0, center = [30.0, 30.0] }', "target")
    assert np.allclose(pts, paper_circle(), atol=1e-12)
    angles = np.mod(np.arctan2(pts[:, 1] - 30.0, pts[:, 0] - 30.0), 2 * np.pi)
    assert np.allclose(angles, 2 * np.pi * np.arange(9) / 9, atol=1e-12)
    seven = parse_scenario('[swarm]\nstart = { kind = "circle", radius = 10.0, count = 7 }\n'
                           'target = { kind = "circle", radius = 20.0 }\n')
    assert np.allclose(seven.start_positions(), paper_circle(7, 10.0), atol=1e-12)
    assert np.allclose(seven.target_positions(), paper_circle(7, 20.0), atol=1e-12)


def test_line_formation_is_evenly_spaced_and_rotates():
    pts = formation('{ kind = "line", count = 5, spacing = 2.0, center = [10.0, 10.0] }')
    assert np.allclose(pts, [[6, 10], [8, 10], [10, 10], [12, 10], [14, 10]])
    up = formation('{ kind = "line", count = 3, spacing = 2.0, center = [10.0, 10.0], '
                   'rotation = 90.0 }')
    assert np.allclose(up, [[10, 8], [10, 10], [10, 12]], atol=1e-12)


def test_rotated_grid_keeps_its_spacing_and_centre():
    pts = formation('{ kind = "grid", rows = 3, cols = 3, spacing = 2.0, center = [30.0, 30.0],'
                    ' rotation = 30.0 }')
    assert np.allclose(pts.mean(axis=0), [30.0, 30.0])
    d = cdist(pts, pts) + np.diag(np.full(9, np.inf))
    assert np.allclose(d.min(axis=1), 2.0)
    assert not np.allclose(sorted(map(tuple, pts)), sorted(map(tuple, paper_grid())))


def test_points_formation_is_taken_verbatim():
    s = parse_scenario(TWO_POINTS)
    assert np.array_equal(s.start_positions(), [[10.0, 10.0], [20.0, 10.0]])
    assert np.array_equal(s.target_positions(), [[10.0, 40.0], [20.0, 40.0]])


# ---------------------------------------------------------------- randomness


def seeds(n: int):
    return (np.random.default_rng(seed) for seed in range(n))


def test_uniform_random_obstacle_keeps_out_of_every_start_and_target_point():
    s = builtin_scenario("obstacle")
    keep_out = 2.5 + s.limits.d_obs + s.planner.delta  # r_o + d_obs + delta = 4.5 m
    points = np.vstack([s.start_positions(), s.target_positions()])
    centers = []
    for rng in seeds(300):
        inst = s.instantiate(rng)
        assert inst.obstacle_centers.shape == (1, 2)
        assert np.array_equal(inst.obstacle_radii, [2.5])
        assert np.array_equal(inst.obstacle_velocities, [[0.0, 0.0]])
        centers.append(inst.obstacle_centers[0])
    centers = np.array(centers)
    assert cdist(centers, points).min() >= keep_out
    assert np.all((centers >= 0.0) & (centers <= 60.0))
    # Uniform over the workspace, not stuck in one place.
    assert centers[:, 0].min() < 10 and centers[:, 0].max() > 50
    assert centers[:, 1].min() < 10 and centers[:, 1].max() > 50


def test_random_obstacle_keep_out_uses_the_planners_delta():
    text = builtin_text("obstacle") + "\n[planner]\ndelta = 3.0\n"
    s = parse_scenario(text)
    points = np.vstack([s.start_positions(), s.target_positions()])
    centers = np.array([s.instantiate(rng).obstacle_centers[0] for rng in seeds(200)])
    assert cdist(centers, points).min() >= 2.5 + 1.0 + 3.0


def test_blocking_obstacle_lies_on_a_uavs_straight_path_at_30_to_70_percent():
    s = builtin_scenario("obstacle-blocking")
    start, points = s.start_positions(), s.target_positions()
    rows, cols = linear_sum_assignment(cdist(start, points))
    assigned = points[cols[np.argsort(rows)]]
    seg = assigned - start  # (9, 2)
    keep_out = 2.5 + 1.0 + 1.0
    fractions, uavs = [], set()
    for rng in seeds(300):
        c = s.instantiate(rng).obstacle_centers[0]
        rel = c - start
        frac = np.einsum("ij,ij->i", rel, seg) / np.einsum("ij,ij->i", seg, seg)
        off_line = np.abs(rel[:, 0] * seg[:, 1] - rel[:, 1] * seg[:, 0]) / np.linalg.norm(
            seg, axis=1)
        on = (off_line < 1e-9) & (frac >= 0.3 - 1e-12) & (frac <= 0.7 + 1e-12)
        assert on.any(), f"obstacle {c} is on no UAV's start-target segment at 30-70 %"
        i = int(np.flatnonzero(on)[0])
        fractions.append(frac[i])
        uavs.add(i)
        assert cdist(c[None], np.vstack([start, points])).min() >= keep_out
    assert min(fractions) < 0.33 and max(fractions) > 0.67
    assert len(uavs) >= 5  # the UAV is drawn at random


def test_wind_onset_is_drawn_from_the_whole_onset_range():
    s = builtin_scenario("wind")
    onsets = [s.instantiate(rng).wind_onset for rng in seeds(500)]
    assert min(onsets) == 5 and max(onsets) == 30  # both ends included
    assert len(set(onsets)) == 26


def test_wind_blows_from_its_onset_and_switches_at_each_gust():
    s = parse_scenario("[wind]\nvelocity = [0.25, 0.5]\nonset_step = 10\n"
                       "[[wind.gusts]]\nstep = 30\nvelocity = [1.0, 1.0]\n"
                       "[[wind.gusts]]\nstep = 20\nvelocity = [0.0, -0.8]\n")
    inst = s.instantiate(np.random.default_rng(0))
    assert inst.wind_onset == 10
    expected = {0: (0, 0), 9: (0, 0), 10: (0.25, 0.5), 19: (0.25, 0.5), 20: (0.0, -0.8),
                29: (0.0, -0.8), 30: (1.0, 1.0), 499: (1.0, 1.0)}
    for step, velocity in expected.items():
        assert np.array_equal(inst.wind_at(step), velocity), step


def test_no_wind_section_means_calm_air():
    inst = builtin_scenario("calm").instantiate(np.random.default_rng(0))
    assert inst.wind_onset is None
    assert all(np.array_equal(inst.wind_at(t), [0.0, 0.0]) for t in (0, 10, 1000))


def test_obstacles_move_linearly_with_their_velocity():
    s = parse_scenario("[[obstacles]]\ncenter = [5.0, 50.0]\nradius = 1.0\n"
                       "velocity = [0.5, -0.25]\n")
    inst = s.instantiate(np.random.default_rng(0))
    assert np.allclose(inst.obstacles_at(0), [[5.0, 50.0]])
    assert np.allclose(inst.obstacles_at(10), [[5.0 + 0.5 * 0.2 * 10, 50.0 - 0.25 * 0.2 * 10]])


@pytest.mark.parametrize("name", ["obstacle", "obstacle-blocking", "wind"])
def test_instantiate_is_deterministic_for_a_seeded_generator(name):
    s = builtin_scenario(name)
    a = s.instantiate(np.random.default_rng(42))
    b = s.instantiate(np.random.default_rng(42))
    assert np.array_equal(a.obstacle_centers, b.obstacle_centers)
    assert a.wind_onset == b.wind_onset and a.wind_changes == b.wind_changes
    assert np.array_equal(a.start, b.start) and np.array_equal(a.targets, b.targets)
    others = [s.instantiate(np.random.default_rng(k)) for k in range(43, 53)]
    if name == "wind":
        assert any(o.wind_onset != a.wind_onset for o in others)
    else:
        assert any(not np.array_equal(o.obstacle_centers, a.obstacle_centers) for o in others)


def test_with_planner_changes_only_the_planner():
    s = builtin_scenario("obstacle")
    endpoint = s.with_planner(collision_check="endpoint")
    assert endpoint.planner.collision_check == "endpoint"
    assert s.planner.collision_check == "swept"
    assert endpoint.limits == s.limits and endpoint.random_obstacles == s.random_obstacles
    assert math.isclose(endpoint.planner.delta, s.planner.delta)
