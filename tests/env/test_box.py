"""`eospp.env.BoxActions`: the normalised Box action, flat (and normalised) observations,
Stable-Baselines3's checker, and the PPO example."""

from __future__ import annotations

import importlib.util
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason='eospp.env needs gymnasium: pip install "eospp[env]"')

import eospp.env
from eospp.optimizers.budget import Budget

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None
NO_SB3 = "stable_baselines3 is not installed (pip install stable-baselines3: it brings torch)"


@pytest.mark.parametrize("scenario", ["obstacle-blocking", "3d-mixed"])
@pytest.mark.parametrize("control", ["speed-heading", "velocity"])
def test_box_action_is_normalised_and_the_observation_flat(scenario, control) -> None:
    env = eospp.env.BoxActions(eospp.env.SwarmEnv(scenario), control)
    n, f = env.unwrapped.observation_space.shape
    assert env.action_space.shape == (n * env.dimension,)
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    obs, _ = env.reset(seed=0)
    assert obs.shape == (n * f,) and obs.dtype == np.float32
    assert np.array_equal(obs, env.unwrapped.core.features().reshape(-1))
    full = np.ones(env.action_space.shape, dtype=np.float32)
    action = env.action(full)
    top = env.unwrapped.scenario.speed_table().max(axis=1)
    speeds = env.unwrapped.scenario.speed_table()[np.arange(n), action["level"]]
    assert np.array_equal(speeds, top)  # +1 everywhere: every UAV at its top speed
    assert np.array_equal(env.action(-full)["level"], np.zeros(n)) or control == "velocity"


def test_speed_heading_maps_to_the_nearest_level_and_pi_times_h() -> None:
    env = eospp.env.BoxActions(eospp.env.SwarmEnv("calm"))  # levels 0, 0.75, 1.5, 2 m/s
    box = np.zeros((9, 2), dtype=np.float32)
    box[:, 0] = [-1.0, -0.3, 0.0, 0.4, 1.0, -0.9, 0.6, 0.9, 0.5]  # speed 2 (u + 1) / 2
    box[:, 1] = [0.0, 0.5, -0.5, 1.0, -1.0, 0.25, 0.0, 0.0, 0.0]
    action = env.action(box.reshape(-1))
    # speeds 0, 0.7, 1, 1.4, 2, 0.1, 1.6, 1.9, 1.5 m/s: the nearest levels
    assert action["level"].tolist() == [0, 1, 1, 2, 3, 0, 2, 3, 2]
    assert np.allclose(action["heading"][:6], [0.0, np.pi / 2, 3 * np.pi / 2, np.pi, np.pi,
                                               np.pi / 4])


def test_velocity_control_caps_the_norm_and_points_the_heading() -> None:
    env = eospp.env.BoxActions(eospp.env.SwarmEnv("3d-calm"), "velocity")
    box = np.zeros((27, 3), dtype=np.float32)
    box[0] = [1.0, 1.0, 0.0]  # norm √2 of the top speed: capped at it, heading 45°
    box[1] = [0.0, 0.0, 0.5]  # straight up at 1 m/s: 0.75 m/s is the nearest level
    action = env.action(box.reshape(-1))
    assert action["level"][0] == 3 and action["heading"][0] == pytest.approx(np.pi / 4)
    assert action["elevation"][0] == 0.0
    assert action["elevation"][1] == pytest.approx(np.pi / 2) and action["level"][1] == 1
    assert action["level"][2:].tolist() == [0] * 25


def test_a_planners_action_maps_to_a_box_action_flown_level_for_level() -> None:
    for control in ("speed-heading", "velocity"):
        env = eospp.env.BoxActions(eospp.env.SwarmEnv("wind"), control)
        env.reset(seed=1)
        policy = eospp.env.planner_policy("eospp", Budget(generations=3))
        for _ in range(5):
            expert = policy(env)
            back = env.action(env.box_from_action(expert))
            assert np.array_equal(back["level"], expert["level"])
            moving = expert["level"] > 0
            turn = np.angle(np.exp(1j * (back["heading"] - expert["heading"])))
            assert np.abs(turn[moving]).max() < 1e-5
            env.step(env.box_from_action(expert))


def test_the_expert_labels_the_wrapped_envs_rows_in_the_box_space() -> None:
    box = eospp.env.BoxActions(eospp.env.SwarmEnv("obstacle-blocking", max_steps=8),
                               normalize=True)
    expert = eospp.env.Expert.of(box, budget=Budget(generations=3))
    obs, _ = box.reset(seed=2)
    for _ in range(8):
        assert np.array_equal(box.rows, box.unwrapped.core.features())  # not normalised
        assert not np.allclose(obs, box.rows.reshape(-1))  # what the learner sees is
        wanted = expert(box.rows)
        label = box.box_from_action(wanted)
        assert box.action_space.contains(label)
        flown = box.action(label)
        assert np.array_equal(flown["level"], wanted["level"])
        turn = np.angle(np.exp(1j * (flown["heading"] - wanted["heading"])))
        assert np.abs(turn[wanted["level"] > 0]).max() < 1e-6  # float32: about 1e-7 rad
        obs, *_ = box.step(label)
    start = box.unwrapped.core.world.instance.start
    assert np.linalg.norm(box.unwrapped.core.world.positions - start, axis=1).min() > 1.0


def test_running_normalisation_standardises_and_clips() -> None:
    env = eospp.env.BoxActions(eospp.env.SwarmEnv("obstacle-blocking"), normalize=True,
                               clip=3.0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = []
    for _ in range(40):
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        seen.append(obs)
        if terminated or truncated:
            env.reset(seed=1)
    seen = np.array(seen)
    assert np.abs(seen).max() <= 3.0 and env.observation_space.high.max() == 3.0
    varying = env.statistics.var > 1e-3
    assert varying.sum() > 20 and np.abs(seen[:, varying].mean(axis=0)).mean() < 1.0
    env.update = False
    before = env.statistics.count
    env.reset(seed=2)
    assert env.statistics.count == before


def test_bad_wrapper_arguments_and_actions_are_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="control"):
        eospp.env.BoxActions(eospp.env.SwarmEnv("calm"), "thrust")
    with pytest.raises(ValueError, match="clip"):
        eospp.env.BoxActions(eospp.env.SwarmEnv("calm"), clip=0)
    env = eospp.env.BoxActions(eospp.env.SwarmEnv("calm"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action: must have shape"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="action: must be finite"):
        env.step(np.full(18, np.nan))


@pytest.mark.skipif(not HAVE_SB3, reason=NO_SB3)
@pytest.mark.parametrize("scenario", ["obstacle-blocking", "3d-city"])
def test_wrapped_env_passes_stable_baselines3_check_env(scenario: str) -> None:
    from stable_baselines3.common.env_checker import check_env

    for control, normalize in (("speed-heading", False), ("velocity", True)):
        env = eospp.env.BoxActions(eospp.env.SwarmEnv(scenario), control, normalize=normalize)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # SB3's advice (unnormalised Box, ...) is a failure
            check_env(env, warn=True)


@pytest.mark.skipif(not HAVE_SB3, reason=NO_SB3)
def test_the_ppo_example_learns_a_rollout_and_flies_an_episode(capsys) -> None:
    path = Path(__file__).parents[2] / "examples" / "train_ppo.py"
    spec = importlib.util.spec_from_file_location("train_ppo", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    logs_before = set(Path(tempfile.gettempdir()).glob("SB3-*"))
    out = module.main(["--steps", "64", "--n-steps", "64", "--max-steps", "30"])
    assert set(Path(tempfile.gettempdir()).glob("SB3-*")) == logs_before  # no log directory left
    assert out["timesteps"] == 64
    assert out["outcome"] in ("success", "collision", "timeout")
    assert "PPO after 64 steps" in capsys.readouterr().out
