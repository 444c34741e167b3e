"""Every built-in scenario loads, instantiates and flies a few steps; the benchmark built-ins
of issue 11 are shaped as their descriptions say."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import eospp
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_names, builtin_scenario

BENCHMARKS = ("circle-16", "circle-64", "corridor", "doorway", "u-trap", "forest",
              "scale-1000-obstacles")


def _short(name: str):
    sc = builtin_scenario(name)
    steps = 1 if sc.size >= 1000 else 5
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))


def test_the_benchmark_builtins_are_shipped():
    assert set(BENCHMARKS) <= set(builtin_names())


def _flyable(name: str) -> bool:
    """Can the 2D, one-airframe world fly it (3D and mixed swarms only load so far)?"""
    sc = builtin_scenario(name)
    return sc.dimensions == 2 and not sc.classes


@pytest.mark.parametrize("name", [n for n in builtin_names() if _flyable(n)])
def test_every_builtin_instantiates_and_flies_a_few_steps_without_collision(name):
    sc = _short(name)
    assert sc.description
    instance = sc.instantiate(np.random.default_rng(0))
    assert instance.start.shape == (sc.size, 2)
    result = eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=2))
    assert result.outcome != "collision", result.collision
    assert result.steps == sc.run.max_steps or result.success


@pytest.mark.parametrize("name", ["circle-16", "circle-64"])
def test_antipodal_circles_send_each_uav_to_the_opposite_point(name):
    sc = builtin_scenario(name)
    start, target = sc.start_positions(), sc.target_positions()
    center = np.asarray(sc.start.center)
    assert sc.assignment == "fixed"
    assert np.allclose(target, 2.0 * center - start)


def _blocked(sc) -> np.ndarray:
    """(N,) bool: whether UAV i's straight line to target i crosses a clearance disc."""
    start, target = sc.start_positions(), sc.target_positions()
    from eospp.problem.assignment import assign

    rule = "hungarian" if sc.assignment == "auto" else sc.assignment  # SPEC §1's default
    target = target[assign(rule, start, target)]
    hit = np.zeros(len(start), dtype=bool)
    for o in sc.obstacles:
        d = target - start
        t = np.clip(np.einsum("ij,ij->i", np.asarray(o.center) - start, d)
                    / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        gap = np.linalg.norm(start + t[:, None] * d - np.asarray(o.center), axis=1)
        hit |= gap < o.radius + sc.limits.d_obs
    return hit


@pytest.mark.parametrize(("name", "least"), [("u-trap", 9), ("doorway", 20), ("forest", 5)])
def test_obstacles_stand_across_the_straight_lines(name, least):
    assert _blocked(builtin_scenario(name)).sum() >= least


@pytest.mark.parametrize("name", ["u-trap", "doorway"])
def test_the_makespan_bound_goes_round_the_obstacles(name):
    sc = builtin_scenario(name)
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1))
    m = compute_metrics(eospp.run(sc, "capt", seed=0))
    assert m.makespan_lower_bound > m.lower_bound_steps


def test_the_corridor_leaves_one_band_both_groups_must_share():
    sc = builtin_scenario("corridor")
    walls = np.array([o.center for o in sc.obstacles])
    keep = sc.obstacles[0].radius + sc.limits.d_obs
    low, high = walls[walls[:, 1] < 30.0, 1].max() + keep, walls[walls[:, 1] > 30.0, 1].min() - keep
    assert high - low == pytest.approx(6.0)
    start, target = sc.start_positions(), sc.target_positions()
    assert np.all((start[:, 1] > low) & (start[:, 1] < high))
    assert np.all(np.sign(start[:, 0] - 30.0) == -np.sign(target[:, 0] - 30.0))
