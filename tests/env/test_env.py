"""The environments of `eospp.env`: the official API checkers, seeding, the shared world
with `eospp run`, rewards, endings, observation rows and frames."""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason='eospp.env needs gymnasium: pip install "eospp[env]"')
pytest.importorskip("pettingzoo", reason='eospp.env needs pettingzoo: pip install "eospp[env]"')

import gymnasium
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import eospp.env
from eospp.env.swarm import ENV_ID
from eospp.optimizers.budget import Budget
from eospp.scenario import (
    Dropout,
    Faults,
    Obstacle,
    Scenario,
    ScenarioError,
    builtin_scenario,
    builtin_text,
    parse_scenario,
)
from eospp.world.loop import run

GENERATIONS = 5


def _short(scenario: Scenario, max_steps: int) -> Scenario:
    return dataclasses.replace(scenario, run=dataclasses.replace(scenario.run,
                                                                 max_steps=max_steps))


def _faulty() -> Scenario:
    """Every part of the world at once: a moving obstacle, wind from the start, noisy
    positions, limited sensing and a dropout at step 2. The assignment imposed: an
    environment assigns by the scenario's rule, never the planner's (its hook, its online
    swaps), so only then is its run that of `eospp run`."""
    sc = builtin_scenario("wind")
    return dataclasses.replace(
        sc, name="faulty", assignment="hungarian",
        obstacles=(Obstacle((40.0, 20.0), 1.5, velocity=(-0.5, 0.5)),),
        wind=dataclasses.replace(sc.wind, onset_range=None, onset_step=0),
        faults=Faults(position_noise=0.05, sensing_range=10.0,
                      dropouts=(Dropout(uav=4, step=2),)))


def _quiet(fn, *args, expected: tuple[str, ...] = (), **kwargs):
    # The checkers warn that a [0, 2π] heading Box is not normalised (a choice, documented
    # in eospp.env.spaces); every other warning but the `expected` ones is a failure.
    with warnings.catch_warnings():
        warnings.filterwarnings("error")
        for message in (".*symmetric and normalized", *expected):
            warnings.filterwarnings("ignore", message=message)
        return fn(*args, **kwargs)


def _straight(env) -> dict:
    """Towards the assigned target at the fastest level that does not overshoot it."""
    obs = env.core.live_world().observe()
    d = obs.targets - obs.positions
    steps = env.core.speed_table[0] * env.scenario.limits.tau
    levels = (steps[None, :] <= np.linalg.norm(d, axis=1)[:, None]).sum(axis=1) - 1
    level = np.zeros(env.core.size, dtype=np.int64)
    heading = np.zeros(env.core.size)
    level[obs.ids()] = levels
    heading[obs.ids()] = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    return {"level": level, "heading": heading}


# --- the official checkers -------------------------------------------------------------

SCENARIOS_2D_3D = ["obstacle-blocking", "faulty", "mixed", "3d-city", "3d-mixed"]


def _scenario(name: str) -> Scenario | str:
    return _faulty() if name == "faulty" else name


@pytest.mark.parametrize("scenario", SCENARIOS_2D_3D)
def test_swarm_env_passes_gymnasium_check_env(scenario: str) -> None:
    env = eospp.env.SwarmEnv(_scenario(scenario))
    _quiet(check_env, env, expected=(".*not having a spec",))  # made directly, not by make


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_registered_swarm_env_passes_check_env_with_its_render_modes(mode: str) -> None:
    env = gymnasium.make(ENV_ID, scenario="wind", render_mode=mode)
    _quiet(check_env, env.unwrapped)


@pytest.mark.parametrize("scenario", SCENARIOS_2D_3D)
def test_parallel_env_passes_the_pettingzoo_api_test(scenario: str) -> None:
    _quiet(parallel_api_test, eospp.env.parallel_env(_scenario(scenario)), num_cycles=300)


@pytest.mark.parametrize("scenario", ["faulty", "3d-mixed"])
def test_parallel_env_passes_the_pettingzoo_seed_test(scenario: str) -> None:
    _quiet(parallel_seed_test, lambda: eospp.env.parallel_env(_scenario(scenario)),
           num_cycles=100)


# --- seeding and the shared world ------------------------------------------------------

def test_same_seed_same_trajectory_and_another_seed_another_world() -> None:
    def trajectory(seed: int) -> tuple[np.ndarray, list[float]]:
        env = eospp.env.SwarmEnv(_faulty(), max_steps=20)
        env.action_space.seed(7)
        rows, rewards = [env.reset(seed=seed)[0]], []
        for _ in range(10):
            obs, reward, *_ = env.step(env.action_space.sample())
            rows.append(obs)
            rewards.append(reward)
        return np.array(rows), rewards

    a, b, c = trajectory(5), trajectory(5), trajectory(6)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0], c[0])  # another seed: other noise, another onset


def test_reset_seed_gives_the_world_of_eospp_run_seed() -> None:
    sc = builtin_scenario("obstacle-blocking")
    env = eospp.env.SwarmEnv(sc)
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        reference = run(_short(sc, 1), "baseline", seed=seed)  # frame 0: the start
        assert np.array_equal(env.core.world.instance.obstacle_centers,
                              reference.obstacle_centers[0])


@pytest.mark.parametrize("scenario", ["obstacle-blocking", "faulty"])
def test_eospp_policy_flies_exactly_the_run_of_eospp_run(scenario: str) -> None:
    sc = _short(_faulty() if scenario == "faulty" else builtin_scenario(scenario), 40)
    budget = Budget(generations=GENERATIONS)
    reference = run(sc, "eospp", seed=3, budget=budget)
    env = eospp.env.SwarmEnv(sc)
    _, info = eospp.env.run_episode(env, eospp.env.planner_policy("eospp", budget), seed=3)
    result = env.core.result()
    assert info["outcome"] == reference.outcome
    assert result.steps == reference.steps
    assert np.array_equal(result.positions, reference.positions)
    assert np.array_equal(result.levels, reference.levels)
    assert np.array_equal(result.headings, reference.headings, equal_nan=True)


def test_eospp_policy_in_the_parallel_env_flies_the_same_run() -> None:
    sc = _short(_faulty(), 30)
    budget = Budget(generations=GENERATIONS)
    reference = run(sc, "eospp", seed=2, budget=budget)
    env = eospp.env.parallel_env(sc)
    policy = eospp.env.planner_policy("eospp", budget)
    env.reset(seed=2)
    while env.agents:
        env.step(policy(env))
    assert np.array_equal(env.core.result().positions, reference.positions)
    assert env.outcome == reference.outcome


def test_scenario_by_name_path_or_object_is_the_same_environment(tmp_path: Path) -> None:
    path = tmp_path / "wind.toml"
    path.write_text(builtin_text("wind"))
    rows = [eospp.env.SwarmEnv(s).reset(seed=1)[0]
            for s in ("wind", str(path), path, builtin_scenario("wind"))]
    for r in rows[1:]:
        assert np.array_equal(r, rows[0])
    with pytest.raises(ScenarioError, match="unknown scenario"):
        eospp.env.SwarmEnv("no-such-scenario")
    with pytest.raises(ValueError, match="max_steps"):
        eospp.env.SwarmEnv("wind", max_steps=0)


# --- rewards and endings ---------------------------------------------------------------

def test_progress_is_rewarded_hovering_costs_time_and_flying_away_is_punished() -> None:
    env = eospp.env.parallel_env("calm")
    weights = env.core.reward
    env.reset(seed=0)
    swarm = eospp.env.SwarmEnv("calm")
    swarm.reset(seed=0)
    toward = _straight(swarm)
    _, reward_toward, *_ = swarm.step(toward)
    swarm.reset(seed=0)
    _, reward_hover, *_ = swarm.step({"level": np.zeros(9, dtype=np.int64),
                                      "heading": np.zeros(9)})
    swarm.reset(seed=0)
    away = {"level": np.full(9, 3), "heading": np.mod(toward["heading"] + math.pi, 2 * math.pi)}
    _, reward_away, *_ = swarm.step(away)
    # Each UAV gains its full step length 0.4 m at top speed (the 2 m grid keeps every pair
    # beyond d_uav), pays the time penalty, and loses as much flying away (more: flying
    # away crosses the neighbours' paths, a margin violation).
    assert reward_toward == pytest.approx(9 * (0.4 * weights.progress - weights.time))
    assert reward_hover == pytest.approx(-9 * weights.time)
    assert reward_away < 9 * (-0.4 * weights.progress - weights.time)
    # The parallel env gives each agent its share of the same step.
    _, rewards, *_ = env.step({a: {"level": int(toward["level"][i]),
                                   "heading": toward["heading"][i:i + 1]}
                               for i, a in enumerate(env.agents)})
    assert sum(rewards.values()) == pytest.approx(reward_toward)


def test_flying_straight_arrives_and_terminates_with_success() -> None:
    env = eospp.env.SwarmEnv("calm")
    total, info = eospp.env.run_episode(env, _straight, seed=0)
    assert info["outcome"] == "success" and info["step"] == 62  # SPEC §5's lower bound
    assert total > 0.0


def test_episode_is_truncated_at_max_steps_not_terminated() -> None:
    env = eospp.env.SwarmEnv("calm", max_steps=3)
    env.reset(seed=0)
    hover = {"level": np.zeros(9, dtype=np.int64), "heading": np.zeros(9)}
    ends = [env.step(hover)[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(hover)
    par = eospp.env.parallel_env("calm", max_steps=3)
    par.reset(seed=0)
    for _ in range(3):
        _, _, terminations, truncations, _ = par.step(
            {a: {"level": 0, "heading": np.zeros(1)} for a in par.agents})
    assert all(truncations.values()) and not any(terminations.values())
    assert par.agents == [] and par.outcome == "timeout"


def _collision_course() -> Scenario:
    """One UAV whose straight line to its target runs through an obstacle."""
    return parse_scenario(
        '[swarm]\nstart = { kind = "points", points = [[10.0, 30.0], [10.0, 34.0]] }\n'
        'target = { kind = "points", points = [[50.0, 30.0], [50.0, 34.0]] }\n'
        "[[obstacles]]\ncenter = [30.0, 30.0]\nradius = 2.5\n", default_name="collide")


def test_the_held_baseline_flies_into_an_obstacle_and_the_episode_terminates() -> None:
    env = eospp.env.SwarmEnv(_collision_course())
    weights = env.core.reward
    policy = eospp.env.planner_policy("baseline", Budget(generations=GENERATIONS))
    env.reset(seed=0)
    rewards, done = [], False
    while not done:
        _, reward, terminated, truncated, info = env.step(policy(env))
        rewards.append(reward)
        done = terminated or truncated
    assert terminated and not truncated and info["outcome"] == "collision"
    assert rewards[-1] < -weights.collision + 1.0  # the collision penalty, once
    assert min(rewards[:-1]) > -weights.collision
    par = eospp.env.parallel_env(_collision_course())
    par.reset(seed=0)
    while par.agents:
        _, _, terminations, _, _ = par.step(policy(par))
    assert all(terminations.values()) and par.outcome == "collision"


def test_a_dropped_out_uav_is_terminated_as_its_dropout_takes_effect() -> None:
    env = eospp.env.parallel_env(_faulty())
    env.reset(seed=0)
    hover = {a: {"level": 0, "heading": np.zeros(1)} for a in env.possible_agents}
    _, _, first, _, _ = env.step(hover)
    assert not any(first.values())
    _, _, second, _, _ = env.step(hover)  # the dropout of step 2 begins
    assert [a for a, t in second.items() if t] == ["uav_4"]
    assert "uav_4" not in env.agents and len(env.agents) == 8


def test_an_action_out_of_range_is_refused_with_the_field_named() -> None:
    env = eospp.env.SwarmEnv("calm")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action level"):
        env.step({"level": np.full(9, 4), "heading": np.zeros(9)})
    with pytest.raises(ValueError, match="action heading"):
        env.step({"level": np.zeros(9, dtype=np.int64), "heading": np.full(9, np.nan)})


# --- observation rows and frames -------------------------------------------------------

def test_observation_rows_hold_self_nearest_uavs_and_obstacles_padded_and_masked() -> None:
    sc = dataclasses.replace(builtin_scenario("calm"),
                             obstacles=(Obstacle((36.0, 30.0), 1.0),))
    env = eospp.env.SwarmEnv(sc, neighbors=10, obstacles=2)
    rows, _ = env.reset(seed=0)
    layout = env.core.layout
    assert rows.shape == (9, 9 + 10 * 6 + 2 * 7)  # self, UAV and obstacle blocks in 2D
    world = env.core.world
    centre = int(np.argmin(np.linalg.norm(world.positions - [30.0, 30.0], axis=1)))
    own = rows[centre]
    assert own[0] == 1.0 and np.allclose(own[1:3], [30.0, 30.0]) and np.allclose(own[3:5], 0)
    assert np.allclose(own[5:7], world.assigned_targets()[centre] - [30.0, 30.0], atol=1e-5)
    assert own[7:9].tolist() == [0.75, 2.0]  # radius d_uav / 2, top speed
    uavs = layout.neighbor_block(own)
    assert uavs[:, 5].tolist() == [1.0] * 8 + [0.0] * 2  # 8 others, then padding
    assert uavs[:8, 4].tolist() == [0.75] * 8  # their radii
    assert np.allclose(np.linalg.norm(uavs[:4, :2], axis=1), 2.0)  # the grid's 4 nearest
    assert np.all(np.diff(np.linalg.norm(uavs[:8, :2], axis=1)) >= -1e-6)  # nearest first
    assert not uavs[8:].any()
    obstacles = layout.obstacle_block(own)
    assert obstacles[0].tolist() == pytest.approx([6.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    assert layout.obstacle_features == ("dx", "dy", "dvx", "dvy", "radius", "clearance",
                                        "mask")
    assert not obstacles[1].any()


def test_nearest_uavs_from_the_tree_are_the_brute_force_nearest() -> None:
    env = eospp.env.SwarmEnv("scale-100", neighbors=5, obstacles=0)
    rows, _ = env.reset(seed=0)
    pos = env.core.world.positions
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    np.fill_diagonal(d, np.inf)
    expected = np.sort(d, axis=1)[:, :5]
    got = np.linalg.norm(env.core.layout.neighbor_block(rows)[:, :, :2], axis=2)
    assert np.allclose(got, expected, atol=1e-5)


def test_render_returns_the_current_frame_only() -> None:
    env = eospp.env.SwarmEnv("obstacle-blocking", render_mode="rgb_array")
    env.reset(seed=0)
    start = env.render()
    assert start.dtype == np.uint8 and start.shape == (350, 350, 3)
    assert len(np.unique(start.reshape(-1, 3), axis=0)) > 10  # a drawing, not a blank
    hover = {"level": np.zeros(9, dtype=np.int64), "heading": np.zeros(9)}
    env.step(hover)
    env.step(hover)
    held = env.render()
    changed = np.argwhere((held != start).any(axis=2))
    # Nobody moved: only the step counter (top left) changed, no path was drawn.
    assert len(changed) and changed[:, 0].max() < 60 and changed[:, 1].max() < 120
    for _ in range(3):
        env.step(_straight(env))
    moved = env.render()
    assert np.array_equal(moved, env.render())  # the same step drawn twice: the same frame
    changed = np.argwhere((moved != held).any(axis=2))
    assert changed[:, 0].max() > 100  # the UAVs moved in the middle of the frame
    again = eospp.env.SwarmEnv("obstacle-blocking", render_mode="rgb_array")
    again.reset(seed=0)
    again.step(hover)
    again.step(hover)
    assert np.array_equal(again.render(), held)  # a frame depends on the step, not history


def test_render_mode_is_none_by_default_and_human_is_headless_safe() -> None:
    env = eospp.env.SwarmEnv("calm")
    assert env.render_mode is None and env.render() is None
    assert eospp.env.parallel_env("calm").render_mode is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "cannot be shown" under MPLBACKEND=Agg
        human = eospp.env.SwarmEnv("calm", render_mode="human")
        human.reset(seed=0)
        human.step(_straight(human))
        assert human.render() is None  # it drew as it stepped
        assert human.core.renderer._figure is not None
        human.close()
        assert human.core.renderer._figure is None
    with pytest.raises(ValueError, match="render_mode: must be None, 'rgb_array' or 'human'"):
        eospp.env.SwarmEnv("calm", render_mode="ansi")


def test_the_default_guidance_is_the_geodesic_cost_to_go_around_static_obstacles() -> None:
    from eospp.env.reward import GeodesicGuidance, euclidean_guidance
    from eospp.scenario import parse_scenario

    blocked = parse_scenario("""
[swarm]
start = { kind = "points", points = [[10.0, 30.0], [10.0, 50.0]] }
target = { kind = "points", points = [[50.0, 30.0], [50.0, 50.0]] }
[[obstacles]]
center = [30.0, 30.0]
radius = 4.0
""")
    instance = blocked.instantiate(np.random.default_rng(0))
    points, index = instance.start, np.arange(2)
    geodesic = GeodesicGuidance()(instance, points, index)
    straight = euclidean_guidance(instance, points, index)
    assert geodesic[0] > straight[0] + 0.5  # the disc (inflated by d_obs) is in the way
    assert geodesic[1] == pytest.approx(straight[1])  # nothing in the way


# --- 3D and mixed swarms ---------------------------------------------------------------

@pytest.mark.parametrize("scenario", ["mixed", "3d-mixed", "3d-city"])
def test_eospp_policy_flies_the_run_of_eospp_run_in_3d_and_mixed_swarms(scenario) -> None:
    sc = _short(builtin_scenario(scenario), 15)
    budget = Budget(generations=2)
    reference = run(sc, "eospp", seed=1, budget=budget)
    env = eospp.env.SwarmEnv(sc)
    _, info = eospp.env.run_episode(env, eospp.env.planner_policy("eospp", budget), seed=1)
    result = env.core.result()
    assert result.steps == reference.steps and info["outcome"] == reference.outcome
    assert np.array_equal(result.positions, reference.positions)
    if sc.dimensions == 3:
        assert np.array_equal(result.elevations, reference.elevations, equal_nan=True)
    par = eospp.env.parallel_env(sc)
    policy = eospp.env.planner_policy("eospp", budget)
    par.reset(seed=1)
    while par.agents:
        par.step(policy(par))
    assert np.array_equal(par.core.result().positions, reference.positions)


def test_a_3d_action_climbs_and_a_too_steep_one_is_flattened_to_the_vertical_limit() -> None:
    env = eospp.env.SwarmEnv("3d-mixed")  # classes climb at up to 1.5 and 0.75 m/s
    env.reset(seed=0)
    start = env.core.world.positions.copy()
    up = {"level": np.full(27, 1), "heading": np.zeros(27),
          "elevation": np.full(27, np.pi / 2)}  # straight up at level 1: 1 or 0.5 m/s
    env.step(up)
    climbed = (env.core.world.positions - start)[:, 2] / env.scenario.limits.tau
    assert np.allclose(climbed[:13], 1.0) and np.allclose(climbed[13:], 0.5)
    env.reset(seed=0)
    env.step({**up, "level": np.full(27, 3)})  # 3 and 1.5 m/s: steeper than the limits
    moved = env.core.world.positions - start
    vertical = moved[:, 2] / env.scenario.limits.tau
    assert np.allclose(vertical[:13], 1.5) and np.allclose(vertical[13:], 0.75)
    speed = np.linalg.norm(moved, axis=1) / env.scenario.limits.tau
    assert np.allclose(speed[:13], 3.0) and np.allclose(speed[13:], 1.5)  # still at its level
    with pytest.raises(ValueError, match="action elevation"):
        env.step({"level": np.zeros(27, dtype=np.int64), "heading": np.zeros(27),
                  "elevation": np.full(27, 2.0)})
    with pytest.raises(ValueError, match="'elevation'"):
        env.step({"level": np.zeros(27, dtype=np.int64), "heading": np.zeros(27)})


def test_a_3d_row_holds_xyz_blocks_and_the_nearest_cylinders() -> None:
    env = eospp.env.SwarmEnv("3d-city", obstacles=2, cylinders=3)
    rows, _ = env.reset(seed=0)
    layout = env.core.layout
    assert layout.self_features[:4] == ("active", "x", "y", "z")
    assert rows.shape == (27, 12 + 6 * 8 + 2 * 9 + 3 * 7)
    world = env.core.world
    own = layout.self_block(rows)
    assert np.allclose(own[:, 1:4], world.positions, atol=1e-4)
    cyl = layout.cylinder_block(rows)[0]
    inst = world.instance
    gaps = np.hypot(*(inst.cylinder_centers - world.positions[0, :2]).T) - inst.cylinder_radii
    nearest = np.argsort(gaps)[:3]  # the UAVs fly below the buildings' tops
    assert np.allclose(cyl[:, :2], inst.cylinder_centers[nearest] - world.positions[0, :2],
                       atol=1e-4)
    assert np.allclose(cyl[:, 3], inst.cylinder_z[nearest, 1] - world.positions[0, 2],
                       atol=1e-4)
    assert cyl[:, 6].tolist() == [1.0] * 3
