"""`eospp.env.Expert`: a planner labelling observation rows alone, the same in and out of an
episode, from an Observation rebuilt from the rows."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason='eospp.env needs gymnasium: pip install "eospp[env]"')
pytest.importorskip("pettingzoo", reason='eospp.env needs pettingzoo: pip install "eospp[env]"')

import eospp.env
from eospp.optimizers.budget import Budget
from eospp.scenario import Dropout, Faults, Obstacle, builtin_scenario

BUDGET = Budget(generations=3)


def _faulty():
    """A moving obstacle, noisy positions, limited sensing and a dropout at step 2."""
    sc = builtin_scenario("wind")
    return dataclasses.replace(
        sc, name="faulty", obstacles=(Obstacle((40.0, 20.0), 1.5, velocity=(-0.5, 0.5)),
                                      Obstacle((20.0, 40.0), 2.0)),
        faults=Faults(position_noise=0.05, sensing_range=15.0,
                      dropouts=(Dropout(uav=4, step=2),)))


def _actions_equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("scenario", ["obstacle-blocking", "3d-city"])
def test_expert_labels_a_recorded_observation_as_it_acted_on_it(scenario: str) -> None:
    env = eospp.env.SwarmEnv(scenario, max_steps=12)
    expert = eospp.env.Expert.of(env, budget=BUDGET)
    rows, _ = env.reset(seed=4)
    recorded, done = [], False
    while not done:
        action = expert(rows)
        recorded.append((rows, action))
        rows, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    assert len(recorded) == 12
    fresh = eospp.env.Expert(scenario, env.core.layout, budget=BUDGET)  # no environment
    for rows, action in reversed(recorded):  # out of order, out of the episode
        assert _actions_equal(fresh(rows), action)
        assert _actions_equal(fresh(rows.reshape(-1)), action)  # a flattened row vector
    moved = [a["level"].any() for _, a in recorded]
    assert all(moved[1:])  # it flies: a real label, not hover


def test_an_expert_with_memory_labels_a_recorded_episode_the_same_in_order() -> None:
    env = eospp.env.SwarmEnv("obstacle-blocking", max_steps=10)
    expert = eospp.env.Expert.of(env, budget=BUDGET, memory=True)
    without = eospp.env.Expert.of(env, budget=BUDGET)
    rows, _ = env.reset(seed=0)
    expert.reset()
    recorded, differs = [], 0
    for _ in range(10):
        action = expert(rows)
        recorded.append((rows, action))
        differs += not _actions_equal(action, without(rows))
        rows, *_ = env.step(action)
    assert differs  # the memory of earlier steps changes some label (from step 3 here)
    replay = eospp.env.Expert(env.scenario, env.core.layout, budget=BUDGET, memory=True)
    for _ in range(2):  # twice: reset() begins the same episode afresh
        replay.reset()
        for rows, action in recorded:
            assert _actions_equal(replay(rows), action)


def test_expert_labels_the_parallel_envs_agent_rows_as_the_swarms() -> None:
    sc = _faulty()
    par = eospp.env.parallel_env(sc)
    swarm = eospp.env.SwarmEnv(sc)
    expert = eospp.env.Expert.of(par, budget=BUDGET)
    observations, _ = par.reset(seed=1)
    rows, _ = swarm.reset(seed=1)
    for _ in range(4):  # across the dropout of step 2
        actions = expert(observations)
        swarm_action = expert(rows)
        assert sorted(actions) == par.agents
        for agent, action in actions.items():
            i = int(agent.split("_")[1])
            assert action["level"] == swarm_action["level"][i]
            assert np.array_equal(action["heading"], swarm_action["heading"][i:i + 1])
        observations, *_ = par.step(actions)
        rows, *_ = swarm.step(swarm_action)
    assert "uav_4" not in par.agents


@pytest.mark.parametrize("scenario", ["faulty", "3d-city", "3d-mixed"])
def test_the_rebuilt_observation_is_the_worlds_when_every_obstacle_is_among_the_k(scenario):
    sc = _faulty() if scenario == "faulty" else scenario
    env = eospp.env.SwarmEnv(sc, obstacles=8, cylinders=12)
    expert = eospp.env.Expert.of(env, budget=BUDGET)
    rows, _ = env.reset(seed=2)
    for _ in range(3):
        rows, *_ = env.step(expert(rows))
    got, world = expert.observation(rows), env.core.world.observe()
    assert np.array_equal(got.ids(), world.ids())
    for name in ("positions", "targets", "velocities"):
        assert np.allclose(getattr(got, name), getattr(world, name), atol=1e-4), name
    assert got.limits == world.limits and np.array_equal(got.bounds, world.bounds)

    def disc_set(o):  # centres, radii, velocities, clearance, in a fixed order
        table = np.column_stack([o.obstacle_centers, o.obstacle_radii, o.obstacle_velocities,
                                 o.obstacle_clearance])
        return table[np.lexsort(table.T[::-1])]

    assert len(world.obstacle_radii) == len(got.obstacle_radii)
    assert np.allclose(disc_set(got), disc_set(world), atol=1e-4)
    if env.core.dimension == 3:
        order = np.lexsort(got.cylinder_centers.T[::-1])
        ref = np.lexsort(world.cylinder_centers.T[::-1])
        assert len(got.cylinder_radii) == len(world.cylinder_radii)
        assert len(world.cylinder_radii) > 0 or scenario != "3d-city"  # 3d-city has buildings
        assert np.allclose(got.cylinder_centers[order], world.cylinder_centers[ref], atol=1e-4)
        assert np.allclose(got.cylinder_z[order], world.cylinder_z[ref], atol=1e-4)
        assert np.allclose(got.cylinder_radii[order], world.cylinder_radii[ref], atol=1e-5)
    if world.uav_radii is not None:
        assert np.array_equal(got.uav_radii, world.uav_radii)
        assert np.array_equal(got.uav_speed_levels, world.uav_speed_levels)


def test_with_few_obstacle_blocks_the_rebuilt_observation_keeps_the_ones_seen() -> None:
    env = eospp.env.SwarmEnv("dense-field", obstacles=1)
    expert = eospp.env.Expert.of(env, budget=BUDGET)
    rows, _ = env.reset(seed=0)
    got, world = expert.observation(rows), env.core.world.observe()
    assert 0 < len(got.obstacle_radii) < len(world.obstacle_radii)
    for c in got.obstacle_centers:  # each one a real obstacle of O(t)
        assert np.linalg.norm(world.obstacle_centers - c, axis=1).min() < 1e-4


def test_bad_expert_arguments_and_observations_are_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="budget: must be counted"):
        eospp.env.Expert("calm", budget=Budget(seconds=0.1))
    with pytest.raises(ValueError, match="planner"):
        eospp.env.Expert("calm", planner="no-such-planner")
    expert = eospp.env.Expert("calm")
    with pytest.raises(ValueError, match="observation: must have shape"):
        expert(np.zeros((9, 3)))
    with pytest.raises(ValueError, match="observation: no UAV is flying"):
        expert(np.zeros((9, expert.layout.size)))
    with pytest.raises(ValueError, match="'uav_9' is no agent"):
        expert({"uav_9": np.zeros(expert.layout.size)})
