"""The PyFlyt plant (issue 13): simulated quadrotors fly the planner's commands.

The flight test needs the `pyflyt` extra (PyFlyt and pybullet) and is skipped, with the
reason, where it cannot be imported; the error for a missing extra is tested everywhere.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys

import numpy as np
import pytest

from eospp import cli
from eospp.optimizers.budget import Budget
from eospp.scenario import PlantKind, builtin_scenario
from eospp.world.loop import run
from eospp.world.plants import PlantUnavailable, make_plant

HAVE_PYFLYT = importlib.util.find_spec("PyFlyt") is not None


def _on_pyflyt(name: str, steps: int):
    sc = builtin_scenario(name)
    return dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, kind=PlantKind.PYFLYT),
                               run=dataclasses.replace(sc.run, max_steps=steps))


@pytest.mark.skipif(not HAVE_PYFLYT, reason="PyFlyt is not installed: "
                    "pip install 'eospp[pyflyt]'")
def test_nine_quadrotors_fly_calm_and_the_world_measures_the_physics() -> None:
    r = run(_on_pyflyt("calm", 10), "eospp", seed=0, budget=Budget(generations=5))
    assert r.plant == "pyflyt" and r.steps == 10 and r.outcome == "timeout"
    assert r.max_acceleration == 1.0  # the plant's default limit (calm has no [dynamics])
    moved = np.linalg.norm(r.positions[-1] - r.positions[0], axis=1)
    assert moved.min() > 0.5  # 2 s of flight towards the circle
    # Measured, not computed: the flown displacement is not the set-point's straight line.
    assert (r.tracking_error > 1e-3).all()
    assert (r.separation_shortfall >= 0.0).all() and (r.clearance_shortfall == 0.0).all()
    assert r.min_separation.min() >= r.d_uav  # the planner keeps d_uav + its margin


PYFLYT_3D = """
name = "pyflyt-3d"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[swarm]
start = { kind = "grid", rows = 2, cols = 2, spacing = 3.0, center = [10.0, 10.0, 2.0] }
target = { kind = "grid", rows = 2, cols = 2, spacing = 3.0, center = [14.0, 12.0, 6.0] }
[plant]
kind = "pyflyt"
[limits]
tau = 0.2
speed_levels = [0.0, 0.5, 1.0, 2.0]
d_uav = 2.0
max_vertical_speed = 1.0
[run]
max_steps = 10
arrival_tolerance = 0.3
"""


@pytest.mark.skipif(not HAVE_PYFLYT, reason="PyFlyt is not installed: "
                    "pip install 'eospp[pyflyt]'")
def test_four_quadrotors_climb_in_3d_and_the_world_measures_the_physics() -> None:
    """A 3D scenario on PyFlyt: the quadrotors spawn at the 3D start, climb towards
    targets 4 m higher under the plant's 1 m/s² (in 3D) and the world checks the
    measured 3D path."""
    from eospp.scenario import parse_scenario

    r = run(parse_scenario(PYFLYT_3D), "eospp", seed=0, budget=Budget(generations=5))
    assert r.plant == "pyflyt" and r.dimension == 3 and r.max_acceleration == 1.0
    np.testing.assert_allclose(r.positions[0, :, 2], 2.0, atol=1e-6)
    climbed = r.positions[-1, :, 2] - r.positions[0, :, 2]
    assert climbed.min() > 0.5  # 2 s of flight, up towards z = 6
    assert (r.tracking_error > 1e-3).all()  # measured, not the straight line
    assert r.min_separation.min() >= r.d_uav


def test_a_missing_pyflyt_is_one_line_naming_the_extra(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "PyFlyt", None)
    monkeypatch.setitem(sys.modules, "PyFlyt.core", None)
    sc = _on_pyflyt("calm", 1)
    with pytest.raises(PlantUnavailable, match=r"eospp\[pyflyt\]"):
        make_plant(sc.instantiate(np.random.default_rng(0)))
    assert cli.main(["run", "--scenario", "calm", "--plant", "pyflyt", "--generations",
                     "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "plant.kind" in err and "eospp[pyflyt]" in err
