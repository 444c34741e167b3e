"""The agreed opening: straight lines every UAV can compute, that keep d_uav of each other
and their margins plus MARGIN of the obstacles and walls, flown blind and known to all."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.model import Comms, comms_preset
from eospp.comms.opening import CUT, MARGIN, STEPS, opening
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.settings import PlannerSettings
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.scenario.model import Dropout, Faults, Obstacle
from eospp.world.loop import run

LIMITS = Limits()
BOUNDS = np.array([[0.0, 60.0], [0.0, 60.0]])


def _observation(positions: np.ndarray, targets: np.ndarray, centers: np.ndarray,
                 radii: np.ndarray, velocities: np.ndarray | None = None) -> Observation:
    return Observation(step=0, positions=positions, targets=targets,
                       obstacle_centers=centers, obstacle_radii=radii,
                       obstacle_velocities=np.zeros_like(centers) if velocities is None
                       else velocities,
                       obstacle_clearance=np.full(len(radii), LIMITS.d_obs), limits=LIMITS,
                       bounds=BOUNDS)


def _places(o: object, t: np.ndarray) -> np.ndarray:
    """(T, N, 2) m: where the opening puts every UAV at the instants t (T,) s."""
    flown = np.minimum(t[:, None], o.steps[None] * o.tau)  # type: ignore[attr-defined]
    return o.start[None] + flown[..., None] * o.velocity[None]  # type: ignore[attr-defined]


@settings(max_examples=80, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 14), spread=st.floats(3.0, 20.0),
       disc=st.booleans())
def test_the_opening_keeps_every_margin_at_every_instant(seed: int, n: int, spread: float,
                                                         disc: bool) -> None:
    # starts at least d_uav apart, targets anywhere: the lines cross often
    rng = np.random.default_rng(seed)
    positions = np.zeros((0, 2))
    while len(positions) < n:
        p = 30.0 + rng.uniform(-spread, spread, 2)
        if np.all(np.linalg.norm(positions - p, axis=1) >= LIMITS.d_uav + 0.01):
            positions = np.vstack([positions, p])
    targets = rng.uniform(5.0, 55.0, (n, 2))
    centers = rng.uniform(10.0, 50.0, (1, 2)) if disc else np.zeros((0, 2))
    radii = np.full(len(centers), 2.0)
    o = opening(_observation(positions, targets, centers, radii), cut=1.0)  # every cut
    if o is None:
        return
    assert o.end <= STEPS * LIMITS.tau + 1e-12 and (o.steps <= STEPS).all()
    t = np.linspace(0.0, o.end, 401)
    places = _places(o, t)
    gaps = np.linalg.norm(places[:, :, None] - places[:, None], axis=-1)
    moved = o.steps > 0
    pair = moved[:, None] | moved[None]  # pairs of which one flies (the rest: the start's)
    np.fill_diagonal(pair, False)
    assert (gaps[:, pair] >= LIMITS.d_uav - 1e-9).all()
    for c, r in zip(centers, radii, strict=True):
        away = np.linalg.norm(places[:, moved] - c, axis=-1)
        assert (away >= r + LIMITS.d_obs + MARGIN - 1e-9).all()
    ends = places[-1, moved]
    assert ((ends >= BOUNDS[:, 0] + MARGIN - 1e-9) & (ends <= BOUNDS[:, 1] - MARGIN + 1e-9)).all()
    # no UAV passes its target: its line is no longer than its way
    flown = np.linalg.norm(places[-1] - positions, axis=1)
    assert (flown <= np.linalg.norm(targets - positions, axis=1) + 1e-9).all()
    again = opening(_observation(positions, targets, centers, radii), cut=1.0)
    assert again is not None and np.array_equal(again.steps, o.steps)  # one for all


def test_no_opening_among_moving_obstacles() -> None:
    positions = np.array([[10.0, 10.0], [12.0, 10.0]])
    centers, radii = np.array([[40.0, 40.0]]), np.array([2.0])
    assert opening(_observation(positions, positions + 20.0, centers, radii)) is not None
    assert opening(_observation(positions, positions + 20.0, centers, radii,
                                np.array([[0.0, 1.0]]))) is None


def test_in_the_opening_every_neighbour_is_known_exactly_whatever_is_lost() -> None:
    """95 % of the words lost: during the opening each UAV still poses its neighbours'
    discs of radius 0 at their true places (the agreed lines), and after it plans."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=2),
                                   np.random.default_rng(0), Comms(loss=0.95, delay=0.1))
    positions = np.array([[20.0, 20.0], [22.0, 20.0], [24.0, 20.0]])
    targets = positions + np.array([0.0, 30.0])
    obs = _observation(positions, targets, np.zeros((0, 2)), np.zeros(0))
    for step in range(STEPS + 1):
        now = step * LIMITS.tau
        obs = dataclasses.replace(obs, step=step, positions=positions)
        if step < STEPS:
            centers, _, radii = planner.reachable(0, np.array([1, 2]), now, LIMITS.tau,
                                                  LIMITS.s_max) if step else (None, None, None)
            if step:
                assert np.allclose(radii, 0.0) and np.allclose(centers, positions[1:])
        plan = planner.plan(obs)
        if step < STEPS:
            assert "agreed opening" in plan.message or plan.message == ""
            assert np.allclose(plan.speeds, LIMITS.s_max)
        positions = positions + LIMITS.tau * plan.velocities
    assert planner.opening is not None and planner.opening.end == STEPS * LIMITS.tau


def test_the_lossy_obstacle_run_flies_as_the_centralised_one() -> None:
    """Run 0 of `eospp compare --comms lossy --scenarios obstacle --generations 10`: the
    swarm 2 m apart crept for its first 14 steps, hovering and slowing while it waited for
    its neighbours' words (70 steps); with the opening it arrives in 62 steps, the
    centralised default's, at its lower bound."""
    scenario = dataclasses.replace(builtin_scenario("obstacle"), comms=comms_preset("lossy"))
    result = run(scenario, "eospp-dec", seed=4334430513956379144,
                 budget=Budget(generations=10))
    assert result.outcome == "success" and result.steps == 62
    assert compute_metrics(result).safety_violations == 0


def test_two_lines_head_on_are_cut_the_higher_id_first() -> None:
    """A flies east from 20 m, B west from 23 m: B (the higher id) is cut to no step,
    then A to the 3 steps (1.2 m) that leave it 1.8 m from B's start (d_uav 1.5 m)."""
    positions = np.array([[20.0, 30.0], [23.0, 30.0]])
    targets = np.array([[40.0, 30.0], [0.0, 30.0]])
    obs = _observation(positions, targets, np.zeros((0, 2)), np.zeros(0))
    o = opening(obs, cut=1.0)
    assert o is not None and o.steps.tolist() == [3, 0] and o.end == 3 * LIMITS.tau
    assert CUT < 17 / 20 and opening(obs) is None  # most of it cut: no opening


def test_a_swarm_whose_uavs_start_far_apart_has_no_opening() -> None:
    """circle-16's ring, 7.8 m apart: nobody is held back at the start, and opened, the
    ring came into its centre all at once (`CROWDED_STEPS`)."""
    ring = builtin_scenario("circle-16").instantiate(np.random.default_rng(0))
    positions = np.asarray(ring.start, dtype=float)
    targets = positions[::-1].copy()
    assert opening(_observation(positions, targets, np.zeros((0, 2)), np.zeros(0))) is None
    assert opening(_observation(positions * 0.3, targets * 0.3, np.zeros((0, 2)),
                                np.zeros(0)), cut=1.0) is not None  # 2.3 m apart


def _pair(starts: tuple, targets: tuple, obstacles: tuple = (), **faults: object) -> Any:
    """Two UAVs from `starts` to `targets` ((x, y) m each) in the obstacle scenario's
    workspace, with these static obstacles and faults."""
    base = builtin_scenario("obstacle")
    start = dataclasses.replace(base.start, kind="points", count=None, points=starts)
    target = dataclasses.replace(base.target, kind="points", count=None, points=targets)
    return dataclasses.replace(
        base, start=start, target=target, obstacles=obstacles,
        random_obstacles=dataclasses.replace(base.random_obstacles, count=0),
        faults=Faults(**faults))  # type: ignore[arg-type]


def test_a_uav_that_drops_out_in_the_opening_ends_it() -> None:
    """UAV 1 drops out at step 3 and stops where it is; UAV 0, 2.5 m behind on the same
    line, flew into it (0.10 m) while the opening still said it flew on. The opening ends
    for all once the flying set is not the one agreed."""
    scenario = _pair(((20.0, 30.0), (22.5, 30.0)), ((50.0, 30.0), (54.0, 30.0)),
                     dropouts=(Dropout(uav=1, step=3),))
    result = run(scenario, "eospp-dec", seed=1, budget=Budget(generations=2))
    assert result.outcome == "success"
    assert compute_metrics(result).safety_violations == 0


def test_an_obstacle_that_comes_into_sensing_range_ends_the_opening() -> None:
    """Sensing 4 m: a disc 6 m ahead on UAV 0's line is not in the start's observation,
    and the blind line broke its clearance in 6 steps; it ends the opening once seen."""
    scenario = _pair(((20.0, 30.0), (20.0, 32.5)), ((50.0, 30.0), (50.0, 32.5)),
                     obstacles=(Obstacle(center=(26.0, 30.5), radius=2.0),),
                     sensing_range=4.0)
    result = run(scenario, "eospp-dec", seed=1, budget=Budget(generations=2))
    assert result.outcome == "success"
    assert compute_metrics(result).safety_violations == 0
