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
