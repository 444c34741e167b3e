"""A UAV the planner's discs jam steps away when the places its neighbours can really be
leave it room, and the end-of-step test of a spent word's reach it uses is conservative
at every instant."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.model import Comms
from eospp.comms.sidestep import clear_at_end
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.settings import PlannerSettings

LIMITS = Limits()
BOUNDS = np.array([[-200.0, 200.0], [-200.0, 200.0]])


def _observation(step: int, positions: np.ndarray, targets: np.ndarray | None = None
                 ) -> Observation:
    return Observation(step=step, positions=positions,
                       targets=positions if targets is None else targets,
                       obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                       obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                       limits=LIMITS, bounds=BOUNDS)


@settings(max_examples=80, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(delay=st.floats(0.0, 0.6), jitter=st.floats(0.0, 0.6), loss=st.floats(0.0, 0.9),
       reorder=st.booleans(), steps=st.integers(1, 20), seed=st.integers(0, 2**32 - 1),
       speeds=st.lists(st.floats(0.0, LIMITS.s_max), min_size=21, max_size=21),
       headings=st.lists(st.floats(0.0, 2 * math.pi), min_size=21, max_size=21),
       own=st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0)),
       own_speed=st.floats(0.0, LIMITS.s_max), own_heading=st.floats(0.0, 2 * math.pi))
def test_a_step_clear_at_the_end_of_a_spent_words_reach_is_clear_throughout(
        delay: float, jitter: float, loss: float, reorder: bool, steps: int, seed: int,
        speeds: list[float], headings: list[float], own: tuple[float, float],
        own_speed: float, own_heading: float) -> None:
    """UAV 1 flies any commands of at most s_max and UAV 0 hears what the network
    delivers; at step K a step of UAV 0 that `clear_at_end` passes against UAV 1's spent
    word keeps d_uav from every place UAV 1 can be at every instant of step K (its reach
    s_max · (t − until) about `next`, which holds where it really is, whatever command it
    flies then)."""
    comms = Comms(delay=delay, jitter=jitter, loss=loss, reorder=reorder)
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(seed), comms)
    positions = np.array([[0.0, 0.0], [3.0, 4.0]])
    planner.start(_observation(0, positions))
    for k in range(steps):
        planner.hear(k * LIMITS.tau)
        velocity = np.array([[0.0, 0.0], [speeds[k] * math.cos(headings[k]),
                                          speeds[k] * math.sin(headings[k])]])
        planner.broadcast(_observation(k, positions.copy()), k * LIMITS.tau, velocity)
        positions[1] += LIMITS.tau * velocity[1]
    now = steps * LIMITS.tau
    planner.hear(now)
    until, nxt = planner.until[0, 1], planner.known[0, 1]
    assert until <= now + 1e-9  # one word a step, heard a step later at the soonest
    reach = LIMITS.s_max * (now + LIMITS.tau - until)
    me = positions[1] + np.asarray(own)
    step = LIMITS.tau * own_speed * np.array([[math.cos(own_heading), math.sin(own_heading)]])
    if not clear_at_end(me, step, nxt[None, :], np.array([reach]), LIMITS.d_uav)[0]:
        return
    last = LIMITS.tau * speeds[steps] * np.array([math.cos(headings[steps]),
                                                  math.sin(headings[steps])])
    for s in np.linspace(0.0, 1.0, 101):
        t = now + s * LIMITS.tau
        truth = positions[1] + s * last  # where UAV 1 is, flying its last command
        assert np.linalg.norm(truth - nxt) <= LIMITS.s_max * (t - until) + 1e-9
        mine = me + s * step[0]
        nearest = np.linalg.norm(mine - nxt) - LIMITS.s_max * (t - until)
        assert nearest >= LIMITS.d_uav - 1e-9  # the nearest place UAV 1 can be


def test_a_uav_the_discs_jam_steps_away_from_its_neighbour() -> None:
    """Two UAVs 1.6 m apart at the start, each wanting to fly through the other: UAV 1
    stands inside UAV 0's disc (s_max τ, kept d_uav clear), so the planner finds no step;
    UAV 0 can be only where it starts at the step's start, so UAV 1 steps away: safe
    against every step of UAV 0's, and without the committed hold."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=3),
                                   np.random.default_rng(0), Comms())
    start = np.array([[0.0, 0.0], [1.6, 0.0]])
    plan = planner.plan(_observation(0, start, np.array([[20.0, 0.0], [-20.0, 0.0]])))
    assert plan.speeds[1] > 0.0 and plan.feasible
    assert planner.hold_end[1] == 0.0
    mine = start[1] + LIMITS.tau * plan.velocities[1]
    for heading in np.linspace(0.0, 2 * np.pi, 64, endpoint=False):
        theirs = start[0] + LIMITS.tau * LIMITS.s_max * np.array([math.cos(heading),
                                                                  math.sin(heading)])
        for s in np.linspace(0.0, 1.0, 21):
            gap = (start[1] + s * (mine - start[1])) - (start[0] + s * (theirs - start[0]))
            assert np.linalg.norm(gap) >= LIMITS.d_uav - 1e-9

