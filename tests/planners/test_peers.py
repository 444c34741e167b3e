"""The peers (ORCA, CBF, CAPT) behind the planner protocol, in the same simulator."""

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
from eospp.world.registry import make_planner

pytest.importorskip("pyrvo")
pytest.importorskip("qpsolvers")

PEERS = ("orca", "orca-levels", "cbf", "capt")

# Two UAVs whose straight lines pass through an obstacle, and a head-on pair beside them.
SMALL_OBSTACLE = """
name = "small-obstacle"
[swarm]
start = { kind = "points", points = [[10.0, 30.0], [10.0, 33.0], [10.0, 20.0], [30.0, 20.0]] }
target = { kind = "points", points = [[30.0, 30.0], [30.0, 33.0], [30.0, 20.0], [10.0, 20.0]] }
assignment = "fixed"
[run]
max_steps = 150
[[obstacles]]
center = [20.0, 31.2]
radius = 1.5
"""


def _short(name: str, steps: int):
    sc = builtin_scenario(name)
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))


@pytest.mark.parametrize("peer", PEERS)
def test_peer_returns_valid_controls_behind_the_protocol(peer):
    sc = builtin_scenario("obstacle-blocking")
    obs_planner = make_planner(peer, sc, np.random.default_rng(1))
    lim = sc.limits
    start = sc.start_positions()
    targets = sc.target_positions()
    obs = Observation(step=0, positions=start, targets=targets[:len(start)],
                      obstacle_centers=[[30.0, 34.0]], obstacle_radii=[1.0],
                      obstacle_velocities=[[0.0, -0.5]], obstacle_clearance=[lim.d_obs],
                      limits=lim, bounds=np.asarray(sc.bounds))
    plan = obs_planner.plan(obs)
    assert plan.speeds.shape == plan.headings.shape == plan.levels.shape == (len(start),)
    assert np.all(np.isfinite(plan.velocities))
    assert np.all(plan.speeds <= lim.s_max + 1e-6) and np.all(plan.speeds >= 0.0)
    assert np.all((plan.headings >= 0.0) & (plan.headings < 2.0 * math.pi))
    assert np.all((plan.levels >= 0) & (plan.levels < len(lim.speed_levels)))
    if peer == "orca-levels":
        assert np.all(np.isin(plan.speeds.round(9), np.asarray(lim.speed_levels)))
    result = run(_short("wind", 25), peer, seed=3)
    assert result.planner == peer and result.steps == 25 and result.outcome == "timeout"


def test_capt_flies_synchronised_straight_lines_and_arrives_together():
    result = run(builtin_scenario("calm"), "capt", seed=0)
    start = result.positions[0]
    goal = result.target_points[result.assignment[0]]
    total = np.linalg.norm(goal - start, axis=1)
    left = np.linalg.norm(goal[None] - result.positions, axis=2)  # (T+1, N)
    fraction = left / total  # the same for every UAV at every step: CAPT's common β(t)
    assert np.allclose(fraction, fraction[:, :1], atol=1e-9)
    assert result.success
    assert result.steps == math.ceil(total.max() / (result.s_max * result.tau) - 1e-9)
    assert np.all(left[-1] < 1e-9)  # all land on their targets in the same step


def test_capt_assigns_on_squared_distances():
    from eospp.problem.assignment import assign_targets

    result = run(_short("calm", 2), "capt", seed=0)
    start, points = result.positions[0], result.target_points
    assert np.array_equal(result.assignment[0], assign_targets(start, points, squared=True))


@pytest.mark.parametrize("peer", ("orca", "orca-levels", "cbf"))
def test_orca_and_cbf_avoid_collisions_on_a_small_obstacle_case(peer):
    sc = parse_scenario(SMALL_OBSTACLE)
    result = run(sc, peer, seed=0)
    assert result.outcome != "collision", result.collision
    # (a symmetric head-on pair may stall a CBF filter: a known deadlock, not a collision)
    assert result.min_clearance.min() > 0.0
    assert result.min_separation.min() > sc.run.collision_distance


def test_cbf_infeasible_qp_degrades_to_the_relaxed_qp_without_crashing():
    sc = builtin_scenario("calm")
    lim = sc.limits
    # two UAVs 0.2 m apart, far inside the 1.5 m barrier: no admissible speed restores h >= 0
    obs = Observation(step=0, positions=[[30.0, 30.0], [30.2, 30.0]],
                      targets=[[40.0, 30.0], [20.0, 30.0]], obstacle_centers=[],
                      obstacle_radii=[], obstacle_velocities=[], obstacle_clearance=[],
                      limits=lim, bounds=np.asarray(sc.bounds))
    plan = make_planner("cbf", sc, np.random.default_rng(0)).plan(obs)
    assert not plan.feasible and "relaxed" in plan.message
    v = plan.velocities
    assert np.all(np.isfinite(v)) and np.all(plan.speeds <= lim.s_max + 1e-6)
    assert v[0, 0] < 0.0 < v[1, 0]  # the relaxed filter still pushes them apart


def test_cbf_hovers_when_even_the_relaxed_qp_fails(monkeypatch):
    sc = builtin_scenario("calm")
    planner = make_planner("cbf", sc, np.random.default_rng(0))
    monkeypatch.setattr(planner._qp, "solve_qp", lambda *a, **k: None)
    obs = Observation(step=0, positions=[[30.0, 30.0], [35.0, 30.0]],
                      targets=[[40.0, 30.0], [20.0, 30.0]], obstacle_centers=[],
                      obstacle_radii=[], obstacle_velocities=[], obstacle_clearance=[],
                      limits=sc.limits, bounds=np.asarray(sc.bounds))
    plan = planner.plan(obs)
    assert not plan.feasible and "hovering" in plan.message
    assert np.all(plan.speeds == 0.0)


def test_fixed_assignment_sends_uav_i_to_target_i():
    result = run(_short("swap", 3), "cbf", seed=0)
    assert np.array_equal(result.assignment[0], np.arange(10))


def test_missing_extra_is_one_line_and_exit_status_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyrvo", None)  # import pyrvo now raises ImportError
    code = cli.main(["run", "--scenario", "calm", "--planner", "orca", "--json"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and 'pip install "eospp[peers]"' in err


def test_capt_steps_into_the_obstacle_are_marked_infeasible():
    # CAPT ignores obstacles; the feasibility of its plans is measured on the step's hard
    # constraints, so the steps that enter the clearance disc say so.
    result = run(builtin_scenario("obstacle-blocking"), "capt", 1)
    assert result.outcome == "collision"
    assert result.feasible[0] and not result.feasible[-1]

