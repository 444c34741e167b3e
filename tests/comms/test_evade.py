"""A decentralised UAV that cannot prove a step free hovers, unless the hover itself would
be run into by a moving obstacle: then it evades, no nearer to any neighbour's disc."""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.comms.evade import evade
from eospp.comms.model import comms_preset
from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Limits, Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import run

LIMITS = Limits()


def _jam() -> Observation:
    """The jam of a lossy crossing run: UAV 5 stands inside a neighbour's disc (radius 2 m,
    kept d_uav clear) while the crossing obstacle (radius 2.5 m, 1.5 m/s north) comes up
    beside it; a hover would leave 0.94 m of clearance against d_obs = 1 m."""
    return Observation(
        step=45, positions=np.array([[26.91562755, 31.82058547]]),
        targets=np.array([[52.0, 30.0]]),
        obstacle_centers=np.array([[30.0, 30.0], [26.78990624, 34.52970574]]),
        obstacle_radii=np.array([2.5, 2.0]), obstacle_velocities=np.array([[0.0, 1.5],
                                                                           [0.0, 0.0]]),
        obstacle_clearance=np.array([LIMITS.d_obs, LIMITS.d_uav]), limits=LIMITS,
        bounds=np.array([[0.0, 60.0], [0.0, 60.0]]))


def _hover() -> Plan:
    return Plan(levels=np.zeros(1, dtype=np.int64), headings=np.array([4.0]),
                speeds=np.zeros(1), feasible=False)


def test_a_uav_a_moving_obstacle_would_run_into_evades_no_nearer_to_its_neighbour() -> None:
    own = _jam()
    plan = evade(own, 1, _hover(), np.zeros(1, dtype=bool))
    assert plan is not None and plan.speeds[0] > 0.0
    step = LIMITS.tau * plan.speeds[0] * np.array([np.cos(plan.headings[0]),
                                                   np.sin(plan.headings[0])])
    rel_obstacle = own.positions[0] - own.obstacle_centers[0]
    clearance = min_distance_over_step(rel_obstacle, step - LIMITS.tau
                                       * own.obstacle_velocities[0]) - own.obstacle_radii[0]
    assert clearance >= LIMITS.d_obs
    hover_clearance = min_distance_over_step(
        rel_obstacle, -LIMITS.tau * own.obstacle_velocities[0]) - own.obstacle_radii[0]
    assert hover_clearance < LIMITS.d_obs  # the case is one: the hover is run into
    rel_disc = own.positions[0] - own.obstacle_centers[1]
    assert min_distance_over_step(rel_disc, step) >= np.linalg.norm(rel_disc) - 1e-9


def test_a_hover_the_world_leaves_alone_is_kept() -> None:
    still = dataclasses.replace(_jam(), obstacle_velocities=np.zeros((2, 2)))
    assert evade(still, 1, _hover(), np.zeros(1, dtype=bool)) is None


def test_the_lossy_crossing_run_keeps_its_clearance() -> None:
    """Run 2 of `eospp compare --comms lossy --scenarios crossing --generations 10` (child 2
    of SeedSequence(0)) passed 0.94 m from the crossing obstacle at step 45, hovering."""
    base = builtin_scenario("crossing")
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"),
                                   run=dataclasses.replace(base.run, max_steps=60))
    result = run(scenario, "eospp-dec", seed=8226343694796210948,
                 budget=Budget(generations=10))
    assert result.outcome != "collision"
    assert result.min_clearance.min() >= scenario.limits.d_obs - 1e-9
    assert compute_metrics(result).safety_violations == 0


def test_the_lossy_crossing_run_squeezed_under_a_neighbour_keeps_its_clearance() -> None:
    """Run 21 of `eospp compare --comms lossy --scenarios crossing --generations 10 --runs
    30` (child 21 of SeedSequence(0)): UAV 5, between the obstacle closing from below and
    the disc of UAV 8 above, hovered, then evaded west 0.964 m from it at step 44; with a
    step's room kept from a moving obstacle (`MOVING_ROOM`) it keeps d_obs."""
    base = builtin_scenario("crossing")
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"),
                                   run=dataclasses.replace(base.run, max_steps=60))
    result = run(scenario, "eospp-dec", seed=1728043986249025357,
                 budget=Budget(generations=10))
    assert result.min_clearance.min() >= scenario.limits.d_obs - 1e-9
    assert compute_metrics(result).safety_violations == 0


def test_a_strict_disc_the_hover_is_already_inside_is_kept_no_nearer() -> None:
    """The jam's neighbour with the right of way (strict): the hover already stands inside
    its disc's clearance, so no step keeps it; the UAV evades no nearer to it than the
    hover, as from any other neighbour, rather than hover into the obstacle's way."""
    own = _jam()
    rel_disc = own.positions[0] - own.obstacle_centers[1]
    assert np.linalg.norm(rel_disc) < own.obstacle_radii[1] + LIMITS.d_uav  # inside
    plan = evade(own, 1, _hover(), np.ones(1, dtype=bool))
    assert plan is not None and plan.speeds[0] > 0.0
    step = LIMITS.tau * plan.speeds[0] * np.array([np.cos(plan.headings[0]),
                                                   np.sin(plan.headings[0])])
    assert min_distance_over_step(rel_disc, step) >= np.linalg.norm(rel_disc) - 1e-9


def test_a_strict_disc_the_hover_keeps_clear_is_kept_clear() -> None:
    """The same jam, the neighbour's disc 0.05 m further off than its clearance: a step
    that keeps the hover's distance would not do, every evasion keeps the clearance."""
    own = _jam()
    rel = own.positions[0] - own.obstacle_centers[1]
    need = own.obstacle_radii[1] + LIMITS.d_uav
    centres = own.obstacle_centers.copy()
    centres[1] = own.positions[0] - rel / np.linalg.norm(rel) * (need + 0.05)
    clear = dataclasses.replace(own, obstacle_centers=centres)
    plan = evade(clear, 1, _hover(), np.ones(1, dtype=bool))
    assert plan is not None
    step = LIMITS.tau * plan.speeds[0] * np.array([np.cos(plan.headings[0]),
                                                   np.sin(plan.headings[0])])
    assert min_distance_over_step(clear.positions[0] - centres[1], step) >= need - 1e-9


def test_the_lossy_crossing_run_held_into_the_obstacle_arrives() -> None:
    """Run 3 of `eospp compare --comms lossy --scenarios crossing --generations 10 --runs
    10` (child 3 of SeedSequence(0)): UAV 7, kept to its promise, hovered in the
    obstacle's way, then held there, inside the right-of-way disc of UAV 5 fleeing the
    same obstacle, and was run into at step 61."""
    scenario = dataclasses.replace(builtin_scenario("crossing"), comms=comms_preset("lossy"))
    result = run(scenario, "eospp-dec", seed=6619194650426729951,
                 budget=Budget(generations=10))
    assert result.outcome == "success"
    assert result.min_clearance.min() > 0.8  # 3 steps under d_obs = 1 m are left
