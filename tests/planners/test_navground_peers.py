"""navground's behaviours (HL, HRVO, social force, ORCA) as peers behind the planner
protocol, in the same simulator."""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

from eospp import cli
from eospp.observation import Observation
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import run
from eospp.world.registry import PLANNER_NAMES, make_planner

pytest.importorskip("navground.core",
                    reason='navground is not installed (pip install "eospp[peers]")')

NAV = ("nav-hl", "nav-hrvo", "nav-sf", "nav-orca")

# Two UAVs head-on along y = 30, one 0.3 m off the other's line.
HEAD_ON = """
name = "head-on"
[swarm]
start = { kind = "points", points = [[10.0, 30.0], [50.0, 30.3]] }
target = { kind = "points", points = [[50.0, 30.0], [10.0, 30.3]] }
assignment = "fixed"
[run]
max_steps = 200
"""


def _short(name: str, steps: int):
    sc = builtin_scenario(name)
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))


def test_the_navground_peers_are_registered():
    assert set(NAV) <= set(PLANNER_NAMES)


@pytest.mark.parametrize("peer", NAV)
def test_each_behaviour_gives_finite_in_range_commands(peer):
    sc = builtin_scenario("obstacle-blocking")
    planner = make_planner(peer, sc, np.random.default_rng(1))
    lim = sc.limits
    start = sc.start_positions()
    obs = Observation(step=0, positions=start, targets=sc.target_positions()[:len(start)],
                      obstacle_centers=[[30.0, 34.0], [20.0, 20.0]], obstacle_radii=[1.0, 2.0],
                      obstacle_velocities=[[0.0, -0.5], [0.0, 0.0]],
                      obstacle_clearance=[lim.d_obs, lim.d_obs], limits=lim,
                      bounds=np.asarray(sc.bounds))
    plan = planner.plan(obs)
    assert plan.speeds.shape == plan.headings.shape == plan.levels.shape == (len(start),)
    assert np.all(np.isfinite(plan.velocities))
    assert np.all(plan.speeds <= lim.s_max + 1e-9) and np.all(plan.speeds >= 0.0)
    assert np.all((plan.headings >= 0.0) & (plan.headings < 2.0 * math.pi))
    assert np.any(plan.speeds > 0.5)  # the grid sets off


@pytest.mark.parametrize("peer", NAV)
def test_each_behaviour_flies_calm_towards_the_targets(peer):
    result = run(_short("calm", 20), peer, seed=0)
    assert result.planner == peer and result.steps == 20 and result.outcome == "timeout"
    assert result.sum_distance[-1] < result.sum_distance[0] - 20 * 0.3 * 9 * 0.2 * 2


@pytest.mark.parametrize("peer", ["nav-hl", "nav-orca"])
def test_calm_arrives_without_overshooting(peer):
    result = run(builtin_scenario("calm"), peer, seed=0)
    assert result.success and result.steps <= 70


def test_navground_orca_passes_a_head_on_pair_on_the_same_side_as_rvo2():
    pytest.importorskip("pyrvo")
    sc = parse_scenario(HEAD_ON)
    sides = {}
    for peer in ("orca", "nav-orca"):
        result = run(sc, peer, seed=0)
        assert result.success, peer
        gap = result.positions[:, 1] - result.positions[:, 0]  # (T+1, 2): UAV 1 − UAV 0
        meet = int(np.argmin(np.abs(gap[:, 0])))  # when they are level in x
        sides[peer] = np.sign(gap[meet, 1])
        assert np.linalg.norm(gap[meet]) >= sc.limits.d_uav - 0.05, peer
    assert sides["orca"] == sides["nav-orca"] != 0


def test_no_command_overshoots_the_target():
    from eospp.planners.navground import _no_overshoot

    pos = np.array([[0.0, 0.0], [0.0, 0.0]])
    targets = np.array([[0.1, 0.0], [0.0, 5.0]])
    v = _no_overshoot(np.array([[2.0, 1.0], [2.0, 0.0]]), pos, targets, 0.2)
    assert np.allclose(v, [[0.5, 1.0], [2.0, 0.0]])  # capped along, untouched across


def test_missing_navground_is_one_line_and_exit_status_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "navground", None)  # import navground now fails
    code = cli.main(["run", "--scenario", "calm", "--planner", "nav-hl", "--json"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and 'pip install "eospp[peers]"' in err
