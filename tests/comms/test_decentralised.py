"""The decentralised planner: its reachable sets hold the truth, two UAVs that hear
nothing of each other never collide, and `[comms]` changes no centralised run."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.comms.decentralised import (
    DRIFT_STEPS,
    HOLD_STEPS,
    MOVING_ROOM,
    ROOM,
    SPREAD,
    DecentralisedPlanner,
    on_board,
)
from eospp.comms.model import Comms, comms_preset
from eospp.comms.promise import bound, keeps
from eospp.observation import Limits, Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.planners.disturbance import DisturbanceObserver
from eospp.planners.keys import apply, stage
from eospp.planners.presets import eospp_planner
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.guide import Guidance
from eospp.results.metrics import compute_metrics, result_summary
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import run

LIMITS = Limits()
BOUNDS = np.array([[-200.0, 200.0], [-200.0, 200.0]])


def _observation(step: int, positions: np.ndarray) -> Observation:
    return Observation(step=step, positions=positions, targets=positions,
                       obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                       obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                       limits=LIMITS, bounds=BOUNDS)


def _promised(previous: np.ndarray, speed: float, heading: float, reach: float,
              angle: float) -> np.ndarray:
    """A command (D,) m/s that keeps the promise of a word flying `previous` ((D,) m/s):
    a point `reach` (0-1) of the way from the ball's centre to its edge at `angle`, cut to
    s_max along itself (the ball holds the hover, so the cut stays in it); any command of
    at most s_max (`speed`, `heading`) after a hover."""
    if np.linalg.norm(previous) <= 1e-9:
        return speed * np.array([math.cos(heading), math.sin(heading)])
    b = bound(LIMITS.s_max)
    u = b * previous / np.linalg.norm(previous) + b * reach * np.array(
        [math.cos(angle), math.sin(angle)])
    return u * min(1.0, LIMITS.s_max / max(np.linalg.norm(u), 1e-12))


def _allowed(previous: np.ndarray) -> np.ndarray:
    """(P, D) m/s: the edge of the commands a UAV that flew `previous` may fly next, and
    the hover: the circle of the promise's ball and the circle of s_max, each sampled at
    3,600 points, those within both (s_max only, after a hover)."""
    angles = np.linspace(0.0, 2 * math.pi, 3600, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    top = LIMITS.s_max * ring
    if np.linalg.norm(previous) <= 1e-9:
        return np.vstack([top, np.zeros((1, 2))])
    b = bound(LIMITS.s_max)
    centre = b * previous / np.linalg.norm(previous)
    edge = np.vstack([centre + b * ring, top, np.zeros((1, 2))])
    inside = (np.linalg.norm(edge, axis=1) <= LIMITS.s_max + 1e-9) & (
        np.linalg.norm(edge - centre, axis=1) <= b + 1e-9)
    return edge[inside]


@settings(max_examples=60, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(delay=st.floats(0.0, 0.6), jitter=st.floats(0.0, 0.6), loss=st.floats(0.0, 0.95),
       reorder=st.booleans(), rate=st.sampled_from([None, 2.0, 5.0, 10.0, 20.0]),
       steps=st.integers(1, 25), seed=st.integers(0, 2**32 - 1),
       speeds=st.lists(st.floats(0.0, LIMITS.s_max), min_size=26, max_size=26),
       headings=st.lists(st.floats(0.0, 2 * math.pi), min_size=26, max_size=26),
       reaches=st.lists(st.floats(0.0, 1.0), min_size=26, max_size=26),
       hovers=st.lists(st.booleans(), min_size=26, max_size=26))
def test_the_reachable_set_holds_every_position_the_messages_allow(
        delay: float, jitter: float, loss: float, reorder: bool, rate: float | None,
        steps: int, seed: int, speeds: list[float], headings: list[float],
        reaches: list[float], hovers: list[bool]) -> None:
    """UAV 1 flies any commands of at most s_max that keep the promises of its words
    (`eospp.comms.promise`: after a moving step, within the ball; hovering at times), UAV
    0 hears what the network delivers; at step K UAV 0's moving disc of UAV 1 contains
    UAV 1 at every instant of step K, for every command UAV 1 may fly then (the edge of
    what its last word allows, sampled, and the hover)."""
    comms = Comms(rate=rate, delay=delay, jitter=jitter, loss=loss, reorder=reorder)
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(seed), comms)
    positions = np.array([[0.0, 0.0], [3.0, 4.0]])
    planner.start(_observation(0, positions))
    flown = np.zeros(2)
    for k in range(steps):
        obs = _observation(k, positions.copy())
        planner.hear(k * LIMITS.tau)
        command = np.zeros(2) if hovers[k] else _promised(flown, speeds[k], headings[k],
                                                           reaches[k], headings[k + 1])
        velocity = np.array([[0.0, 0.0], command])
        planner.broadcast(obs, k * LIMITS.tau, velocity)
        positions[1] += LIMITS.tau * velocity[1]
        flown = command
    now = steps * LIMITS.tau
    planner.hear(now)
    centers, velocities, radii = planner.reachable(0, np.array([1]), now, LIMITS.tau,
                                                   LIMITS.s_max)
    assert np.linalg.norm(positions[1] - centers[0]) <= radii[0] + 1e-9  # at now
    end = centers[0] + LIMITS.tau * velocities[0]
    ends = positions[1] + LIMITS.tau * _allowed(flown)
    farthest = np.linalg.norm(ends - end, axis=1).max()
    assert farthest <= radii[0] + 1e-9  # at now + τ (the distance is convex in t: so between)


def test_a_promising_words_reach_is_the_ball_not_s_max() -> None:
    """Heard at once, the word of a UAV flying at s_max makes its disc over the next step
    the promise's ball, b τ, not s_max τ, ending b τ ahead of `next`; the ball's far edge
    along the velocity (2 b τ ahead) and its sides are where the disc's edge is, and its
    near edge is the hover point: a follower keeps clear of where the UAV can stop."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(0), Comms())
    positions = np.array([[0.0, 0.0], [3.0, 4.0]])
    planner.start(_observation(0, positions))
    velocity = np.array([[0.0, 0.0], [0.0, LIMITS.s_max]])
    planner.broadcast(_observation(0, positions), 0.0, velocity)
    planner.hear(LIMITS.tau)
    centers, velocities, radii = planner.reachable(0, np.array([1]), LIMITS.tau, LIMITS.tau,
                                                   LIMITS.s_max)
    b, nxt = bound(LIMITS.s_max), positions[1] + LIMITS.tau * velocity[1]
    assert radii[0] == pytest.approx(b * LIMITS.tau)
    assert radii[0] < LIMITS.s_max * LIMITS.tau
    end = centers[0] + LIMITS.tau * velocities[0]
    assert np.allclose(end, nxt + np.array([0.0, b * LIMITS.tau]))
    assert np.linalg.norm(nxt - end) == pytest.approx(radii[0])  # the hover: on the edge
    _, _, still = planner.staying(0, np.array([1]), LIMITS.tau, LIMITS.tau, LIMITS.s_max)
    assert still[0] == 0.0  # its place now is known
    planner.hear(2 * LIMITS.tau)  # a step later, nothing new: the ball, then s_max
    _, _, radii = planner.reachable(0, np.array([1]), 2 * LIMITS.tau, LIMITS.tau,
                                    LIMITS.s_max)
    assert radii[0] == pytest.approx((b + LIMITS.s_max) * LIMITS.tau)
    _, _, still = planner.staying(0, np.array([1]), 2 * LIMITS.tau, LIMITS.tau, LIMITS.s_max)
    assert still[0] == pytest.approx(b * LIMITS.tau)


def test_a_uav_keeps_the_promise_its_last_word_made(monkeypatch: pytest.MonkeyPatch
                                                    ) -> None:
    """In a lossy circle-16 run every command that follows a moving one of the same UAV
    lies in the promise's ball (hovers, slows down, or turns at most `TURN` at s_max), and
    the promise binds: the planner's step is replaced (by `comply`) where it would break
    it, but where no step in the ball keeps the neighbours' discs and its own keeps d_uav
    clear of every neighbour's reach (`_clear_of_every_reach`: the break cannot matter),
    which is counted and must stay rare."""
    harmless: set[tuple[int, int]] = set()
    real = DecentralisedPlanner._clear_of_every_reach

    def counted(self: DecentralisedPlanner, observation: Observation, k: int, now: float,
                others: np.ndarray | None, plan: Any) -> bool:
        clear = real(self, observation, k, now, others, plan)
        if clear:
            harmless.add((observation.step, int(observation.ids()[k])))
        return clear

    monkeypatch.setattr(DecentralisedPlanner, "_clear_of_every_reach", counted)
    scenario = dataclasses.replace(builtin_scenario("circle-16"), comms=comms_preset("lossy"),
                                   run=dataclasses.replace(builtin_scenario("circle-16").run,
                                                           max_steps=60))
    result = run(scenario, "eospp-dec", seed=0, budget=Budget(generations=4))
    levels = np.asarray(scenario.limits.speed_levels)
    flying = result.levels >= 0  # (T, N)
    speed = np.where(flying, levels[np.maximum(result.levels, 0)], 0.0)
    velocity = speed[..., None] * np.stack([np.cos(np.nan_to_num(result.headings)),
                                            np.sin(np.nan_to_num(result.headings))], axis=-1)
    b = bound(scenario.limits.s_max)
    kept = 0
    for t in range(1, len(velocity)):
        for uav in np.flatnonzero(flying[t] & (speed[t - 1] > 0.0)):
            direction = velocity[t - 1, uav] / speed[t - 1, uav]
            if (t, int(uav)) not in harmless:
                assert keeps(velocity[t, uav][None], direction, b)[0], (t, uav)
                kept += 1
    assert kept > 500 and len(harmless) <= 3
    turns = np.angle(np.exp(1j * np.diff(np.nan_to_num(result.headings), axis=0)))
    moving = (speed[1:] > 0.0) & (speed[:-1] > 0.0)
    assert np.abs(turns[moving]).max() > 0.1  # it turns: the promise allows that
    assert result.outcome != "collision" and compute_metrics(result).safety_violations == 0


def test_in_calm_air_no_agent_s_observer_sees_a_drift(monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    """What flies in place of an agent's answer (the promise kept, a sidestep, an evasion)
    is what its disturbance observer is told was commanded: in calm air it estimates no
    drift, which the guided step's constraints would judge (a spurious one let the lossy
    crossing's UAVs in to 0.46 m of d_obs = 1 m)."""
    estimates: list[np.ndarray] = []
    real = DisturbanceObserver.estimate

    def seen(self: DisturbanceObserver, observation: Observation) -> np.ndarray | None:
        drift = real(self, observation)
        if drift is not None:
            estimates.append(drift)
        return drift

    monkeypatch.setattr(DisturbanceObserver, "estimate", seen)
    base = builtin_scenario("crossing")
    scenario = dataclasses.replace(base, comms=comms_preset("lossy"),
                                   run=dataclasses.replace(base.run, max_steps=60))
    result = run(scenario, "eospp-dec", seed=8226343694796210948,
                 budget=Budget(generations=10))
    assert estimates == []
    assert result.min_clearance.min() >= scenario.limits.d_obs - 1e-9


def test_the_first_steps_word_replaces_the_agreed_start() -> None:
    """The words of step 0 are stamped 0, as the agreed start formation is: heard at step
    1, they say where the first step ends, so the neighbour's disc there is a step's reach
    (the promise's ball, b τ), not two steps' (2 s_max τ)."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(0), Comms())
    positions = np.array([[0.0, 0.0], [3.0, 4.0]])
    planner.start(_observation(0, positions))
    planner.hear(0.0)
    velocity = np.array([[0.0, 0.0], [LIMITS.s_max, 0.0]])
    planner.broadcast(_observation(0, positions), 0.0, velocity)
    planner.hear(LIMITS.tau)
    assert planner.until[0, 1] == pytest.approx(LIMITS.tau)
    assert np.allclose(planner.known[0, 1], positions[1] + LIMITS.tau * velocity[1])
    _, _, radii = planner.reachable(0, np.array([1]), LIMITS.tau, LIMITS.tau, LIMITS.s_max)
    assert radii[0] == pytest.approx(bound(LIMITS.s_max) * LIMITS.tau)


def test_a_uav_closing_head_on_on_a_heard_neighbour_yields_to_its_right() -> None:
    """The default planner's roundabout rule on board: two UAVs 8 m apart fly at each
    other's start; each counts the other (where its word puts it, to the target it said)
    and turns right off its straight way, so they pass left side to left side."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=5),
                                   np.random.default_rng(0), Comms(),
                                   opening_steps=0)  # the protocol after the opening
    obs = dataclasses.replace(_observation(0, np.array([[0.0, 0.0], [8.0, 0.0]])),
                              targets=np.array([[20.0, 0.0], [-12.0, 0.0]]))
    plan = planner.plan(obs)
    assert plan.feasible and (plan.speeds > 0.0).all()
    turn = np.angle(np.exp(1j * (plan.headings - np.array([0.0, np.pi]))))  # rad, ccw
    assert (turn < -0.3).all()  # both clockwise, by about the rule's pi/4


def _duel(start: list[list[float]], target: list[list[float]], comms: str,
          max_steps: int = 120) -> str:
    return f"""
name = "duel"
[swarm]
start = {{ kind = "points", points = {start} }}
target = {{ kind = "points", points = {target} }}
assignment = "fixed"
[run]
max_steps = {max_steps}
[comms]
{comms}
"""


DEAF = "loss = 0.999999"  # every copy lost (the test checks that none arrived)
DUELS = {
    "head-on": ([[10.0, 30.0], [50.0, 30.0]], [[50.0, 30.0], [10.0, 30.0]]),
    "head-on, lanes 1 m apart": ([[10.0, 30.0], [50.0, 31.0]], [[50.0, 30.0], [10.0, 31.0]]),
    "crossing": ([[10.0, 30.0], [30.0, 10.0]], [[50.0, 30.0], [30.0, 50.0]]),
    "overtaking into a hover": ([[10.0, 30.0], [20.0, 30.0]], [[50.0, 30.0], [22.0, 30.0]]),
}


@pytest.mark.parametrize("case", sorted(DUELS))
def test_two_uavs_that_lose_every_message_never_collide(case: str) -> None:
    start, target = DUELS[case]
    scenario = parse_scenario(_duel(start, target, DEAF))
    result = run(scenario, "eospp-dec", seed=1, budget=Budget(generations=4))
    stats = json.loads(result.comms)
    assert stats["copies"] > 0 and stats["delivered"] == 0
    assert result.outcome != "collision"
    assert compute_metrics(result).safety_violations == 0
    assert result.min_separation.min() >= scenario.limits.d_uav - 1e-9


@pytest.mark.parametrize("case", ["head-on", "crossing"])
def test_two_uavs_that_hear_each_other_pass(case: str) -> None:
    start, target = DUELS[case]
    scenario = parse_scenario(_duel(start, target, 'preset = "wifi"', max_steps=200))
    result = run(scenario, "eospp-dec", seed=1, budget=Budget(generations=4))
    assert result.success
    assert compute_metrics(result).safety_violations == 0


def test_the_same_seed_flies_the_same_decentralised_run() -> None:
    scenario = dataclasses.replace(builtin_scenario("swap"), comms=comms_preset("lossy"),
                                   run=dataclasses.replace(builtin_scenario("swap").run,
                                                           max_steps=25))
    a = run(scenario, "eospp-dec", seed=4, budget=Budget(generations=3))
    b = run(scenario, "eospp-dec", seed=4, budget=Budget(generations=3))
    assert np.array_equal(a.positions, b.positions)
    stats_a, stats_b = json.loads(a.comms), json.loads(b.comms)
    for key in ("sent", "copies", "delivered", "dropped", "out_of_order", "age_ms_p50"):
        assert stats_a[key] == stats_b[key]
    summary = result_summary(a)
    assert summary["comms"]["sent"] == 25 * 10  # one broadcast a UAV a step
    assert summary["comms"]["config"] == comms_preset("lossy").table()


def test_a_comms_table_changes_no_centralised_run() -> None:
    """[comms] configures eospp-dec only: the centralised planner flies bit for bit as
    without it, and its record has no comms object."""
    base = builtin_scenario("calm").with_planner(preset="paper")
    base = dataclasses.replace(base, run=dataclasses.replace(base.run, max_steps=12))
    with_comms = dataclasses.replace(base, comms=comms_preset("lossy"))
    a = run(base, "eospp", seed=2, budget=Budget(generations=5))
    b = run(with_comms, "eospp", seed=2, budget=Budget(generations=5))
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.headings, b.headings)
    assert a.comms is None and b.comms is None
    assert "comms" not in result_summary(a)


def test_the_comms_table_reads_presets_and_overrides() -> None:
    s = parse_scenario('[comms]\npreset = "lossy"\nloss = 0.1\nrate = 10.0\n')
    assert s.comms == dataclasses.replace(comms_preset("lossy"), loss=0.1, rate=10.0)
    assert parse_scenario("").comms is None
    assert parse_scenario("[comms]\n").comms == Comms()
    for text, field in (("loss = 1.0", "comms.loss"), ("range = 0", "comms.range"),
                        ("preset = 'lte'", "comms.preset"), ("ttl = 3", "comms.ttl"),
                        ("reorder = 1", "comms.reorder")):
        with pytest.raises(ValueError, match=field):
            parse_scenario(f"[comms]\n{text}\n")


def test_eospp_dec_does_not_fly_acceleration_limits() -> None:
    from eospp.world.registry import applicable

    assert applicable("eospp-dec", builtin_scenario("calm"))
    assert not applicable("eospp-dec", builtin_scenario("accel-wind"))


def _jam() -> tuple[DecentralisedPlanner, Observation, Plan]:
    """UAV 2 1.6 m from UAV 0 and from UAV 1, on the line between them, all three bound
    20 m north, planned once (no opening: the protocol after it): the planner, the
    observation and the plan."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=3),
                                   np.random.default_rng(0), Comms(), opening_steps=0)
    obs = _observation(0, np.array([[0.0, 0.0], [3.2, 0.0], [1.6, 0.0]]))
    obs = dataclasses.replace(obs, targets=np.array([[3.2, 20.0], [0.0, 20.0], [1.6, 20.0]]))
    return planner, obs, planner.plan(obs)


def test_a_uav_that_cannot_prove_its_step_free_hovers() -> None:
    """UAV 2 stands 1.6 m from UAV 0 and from UAV 1, on the line between them: every step
    it can fly ends less than d_uav + s_max τ from one of their start points, so no step is
    provably free; it hovers and, jammed by lower ids, commits to hold. UAVs 0 and 1 have
    the right of way and keep clear of where UAV 2 stays, so they may move, but never
    nearer than d_uav."""
    planner, obs, plan = _jam()
    assert not plan.feasible
    assert plan.speeds[2] == 0.0 and plan.levels[2] == 0
    assert planner.hold_end[2] > 0.0
    after = obs.positions + LIMITS.tau * plan.velocities
    for k in (0, 1):
        assert np.linalg.norm(after[2] - after[k]) >= LIMITS.d_uav - 1e-9
    far = dataclasses.replace(obs, positions=np.array([[0.0, 0.0], [6.0, 0.0], [3.0, 0.0]]))
    again = DecentralisedPlanner(PlannerSettings(), Budget(generations=3),
                                 np.random.default_rng(0), Comms(), opening_steps=0)
    assert again.plan(far).speeds.min() > 0


@pytest.mark.parametrize("preset", ["paper", "fast"])
def test_every_preset_flies_decentrally(preset: str) -> None:
    start, target = DUELS["crossing"]
    text = _duel(start, target, 'preset = "wifi"', max_steps=10)
    scenario = parse_scenario(text.replace('"fixed"', '"auto"')).with_planner(preset=preset)
    result = run(scenario, "eospp-dec", seed=0, budget=Budget(generations=2))
    assert result.steps == 10 and compute_metrics(result).safety_violations == 0
    assert result.positions[-1, 0, 0] > start[0][0]  # it flew


def _between_two(uavs: np.ndarray | None) -> Observation:
    """One UAV 4 m below the 3.9 m gap between two UAV discs standing still (radius 0,
    clearance d_uav: a lane of 0.9 m), its target 4 m beyond; a world obstacle far off."""
    return Observation(
        step=0, positions=np.array([[46.0, 22.0]]), targets=np.array([[46.0, 30.0]]),
        obstacle_centers=np.array([[20.0, 5.0], [44.05, 26.0], [47.95, 26.0]]),
        obstacle_radii=np.array([1.0, 0.0, 0.0]), obstacle_velocities=np.zeros((3, 2)),
        obstacle_clearance=np.array([1.0, 1.5, 1.5]), limits=LIMITS,
        bounds=np.array([[0.0, 60.0], [0.0, 60.0]]), obstacle_uavs=uavs)


def test_the_field_leaves_the_lane_between_two_still_neighbours_open() -> None:
    """As discs of the world the two close the gap in the guidance field (inflated by δ/2)
    and the way round is 11.6 m; as UAVs standing still they are posed as settled UAVs
    are, and the way is the straight 8 m through the lane."""
    ways = []
    for uavs in (None, np.array([False, True, True])):
        planner = eospp_planner(PlannerSettings(), Budget(generations=2),
                                np.random.default_rng(0))
        observation = _between_two(uavs)
        field = planner.stages.field(planner.problem(observation))  # type: ignore[attr-defined]
        ways.append(float(field.cost_to_go(observation.positions)[0]))
    assert ways[0] > 11.0
    assert ways[1] == pytest.approx(8.0)


def test_a_uavs_own_observation_marks_its_neighbours_discs() -> None:
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=2),
                                   np.random.default_rng(0), Comms())
    world = dataclasses.replace(_observation(0, np.array([[0.0, 0.0], [2.0, 0.0]])),
                                obstacle_centers=np.array([[9.0, 9.0]]),
                                obstacle_radii=np.array([1.0]),
                                obstacle_velocities=np.zeros((1, 2)),
                                obstacle_clearance=np.array([1.0]))
    planner.start(world)
    own = planner.own_observation(world, 0, 0.0)
    assert own.obstacle_uavs is not None
    assert own.obstacle_uavs.tolist() == [False, True]


def test_a_uav_keeps_a_step_more_from_a_moving_obstacle_than_the_world_asks() -> None:
    """Its own observation widens a moving obstacle's clearance by `MOVING_ROOM` steps at
    s_max, a static one's not at all; the neighbours' discs keep d_uav."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=2),
                                   np.random.default_rng(0), Comms())
    world = dataclasses.replace(_observation(0, np.array([[0.0, 0.0], [2.0, 0.0]])),
                                obstacle_centers=np.array([[9.0, 9.0], [-9.0, 9.0]]),
                                obstacle_radii=np.array([1.0, 1.0]),
                                obstacle_velocities=np.array([[0.0, 0.0], [0.0, 1.5]]),
                                obstacle_clearance=np.array([1.0, 1.0]))
    planner.start(world)
    own = planner.own_observation(world, 0, 0.0)
    room = MOVING_ROOM * LIMITS.s_max * LIMITS.tau
    assert room > 0.0
    assert own.obstacle_clearance.tolist() == pytest.approx([1.0, 1.0 + room, LIMITS.d_uav])


def test_obstacle_uavs_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ValueError, match="obstacle_uavs"):
        _between_two(np.array([True, True]))


def test_a_neighbour_silent_for_forget_is_neither_posed_nor_a_jam() -> None:
    """Three UAVs 1.6 m from UAV 0, at rest: the two whose words reach it are posed and
    jam it (it stands inside their discs); the one out of range, last heard at the start,
    is neither once `forget` s have passed, and is both before."""
    comms = Comms(range=3.0, forget=1.0)
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(0), comms)
    positions = np.array([[0.0, 0.0], [1.6, 0.0], [0.0, 1.6], [-1.6, 0.0]])
    planner.start(_observation(0, positions))
    moved = positions.copy()
    moved[3] = [-30.0, 0.0]  # where UAV 3 broadcasts from: out of UAV 0's range
    for k in range(9):
        now = k * LIMITS.tau
        planner.hear(now)
        if k in (4, 8):  # 0.8 s and 1.6 s
            heard = [1, 2, 3] if k == 4 else [1, 2]
            obs = _observation(k, positions)
            assert planner.neighbour_discs(obs, 0, now)[0].tolist() == heard
            # a disc of reach R jams UAV 0 when 1.6 m < d_uav + R: the last step's word has
            # R = s_max τ = 0.4 m, the agreed start more
            assert planner._jammed_by(obs, 0, now, None).tolist() == heard
        planner.broadcast(_observation(k, moved), now, np.zeros((4, 2)))


def test_with_a_range_and_no_forget_a_silent_neighbour_is_dropped_after_the_derived_time(
        ) -> None:
    """A range without `forget` used to keep a neighbour out of range for ever, its disc
    growing at s_max from where it was last heard: scale-100 with `range = 15` alone timed
    out at 500 steps, its last UAV inside the discs of UAVs 18 m of reach wide. With no loss
    the derived time is two broadcast intervals (0.4 s)."""
    comms = Comms(range=3.0)
    assert comms.silence(LIMITS.tau) == pytest.approx(2 * LIMITS.tau)
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(0), comms)
    positions = np.array([[0.0, 0.0], [1.6, 0.0], [0.0, 1.6], [-1.6, 0.0]])
    planner.start(_observation(0, positions))
    moved = positions.copy()
    moved[3] = [-30.0, 0.0]  # out of UAV 0's range from the first broadcast on
    for k in range(4):
        now = k * LIMITS.tau
        planner.hear(now)
        if k in (2, 3):  # 0.4 s: last heard at the start, 0.4 s ago; 0.6 s: dropped
            heard = [1, 2, 3] if k == 2 else [1, 2]
            assert planner.neighbour_discs(_observation(k, positions), 0, now)[0].tolist() \
                == heard
        planner.broadcast(_observation(k, moved), now, np.zeros((4, 2)))


def _jammed_planner() -> tuple[DecentralisedPlanner, Observation, np.ndarray]:
    """`test_a_uav_that_cannot_prove_its_step_free_hovers`' jam after its first step: UAV
    2 holds between UAVs 0 and 1. Returns the planner, the first observation and where
    the UAVs are after it."""
    planner, obs, plan = _jam()
    assert planner.hold_end[2] > LIMITS.tau  # it holds through the next step
    return planner, obs, obs.positions + LIMITS.tau * plan.velocities


def test_a_holding_uav_a_moving_obstacle_would_run_into_breaks_the_hold() -> None:
    """A disc (2.5 m, 1.5 m/s north) comes up under the holding UAV 2: its hover would end
    the step 0.2 m inside d_obs, so it evades and its hold ends; with the disc still, it
    holds."""
    planner, obs, after = _jammed_planner()
    below = after[2] + np.array([0.0, -3.6])
    coming = dataclasses.replace(
        obs, step=1, positions=after, obstacle_centers=below[None],
        obstacle_radii=np.array([2.5]), obstacle_velocities=np.array([[0.0, 1.5]]),
        obstacle_clearance=np.array([LIMITS.d_obs]))
    plan = planner.plan(coming)
    assert plan.speeds[2] > 0.0 and plan.velocities[2, 1] > 0.0  # away, northwards
    assert planner.hold_end[2] <= LIMITS.tau + 1e-9
    planner, obs, after = _jammed_planner()
    still = dataclasses.replace(coming, positions=after,
                                obstacle_velocities=np.zeros((1, 2)))
    assert planner.plan(still).speeds[2] == 0.0


def test_in_a_world_whose_obstacles_move_no_uav_promises_its_turn() -> None:
    """Two UAVs fly north, 30 m apart, a disc 36 m off: moving (1.5 m/s), no UAV promises
    (bound 0: the disc, which never yields, can force any turn); standing still, both do.
    Promising beside the lossy crossing's obstacle, 4 runs of 30 broke d_obs (25 steps,
    down to 0.444 m); without, 1 run (2 steps, 0.964 m), as before the promise."""
    positions = np.array([[0.0, 0.0], [30.0, 0.0]])
    for velocity, promised in ((1.5, False), (0.0, True)):
        planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=3),
                                       np.random.default_rng(0), Comms())
        obs = dataclasses.replace(
            _observation(0, positions), targets=positions + np.array([0.0, 40.0]),
            obstacle_centers=np.array([[-36.0, 0.0]]), obstacle_radii=np.array([2.5]),
            obstacle_velocities=np.array([[0.0, velocity]]),
            obstacle_clearance=np.array([1.0]))
        plan = planner.plan(obs)
        assert (plan.speeds > 0.0).all()
        words = planner.messages(obs, 0.0, plan.velocities, 0.0)
        assert (words["bound"] > 0.0).tolist() == [promised] * 2
        assert planner.promise.any(axis=1).tolist() == [promised] * 2


@pytest.mark.parametrize("wind", [0.0, 0.5])
def test_a_uav_on_its_target_promises_to_stay_only_where_a_hover_stays(wind: float) -> None:
    """Two UAVs hover on their targets (which the test moves with them) and commit to
    hold (`HOLD_STEPS`). In calm air each renews the hold every step; in a 0.5 m/s drift,
    which carries a 3-step hover 0.3 m off (more than the smallest step, 0.15 m), it stops
    renewing it once the drift its planner measured, averaged over `DRIFT_STEPS` steps,
    says so, and plans every step; the estimate is kept through the holds (circle-16 in
    the wind, lossy: run 5 hovered in and out of its arrival tolerance for 300 steps and
    timed out)."""
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=2),
                                   np.random.default_rng(0), Comms())
    positions, drift, held, seen = np.array([[0.0, 0.0], [10.0, 0.0]]), np.array(
        [wind, 0.0]), [], []
    tau = LIMITS.tau
    for step in range(DRIFT_STEPS + 2):
        obs = dataclasses.replace(_observation(step, positions), velocities=np.zeros((2, 2)))
        seen.append(None if step == 0 else  # (the agents start at the first step)
                    planner._agents[0].drift(planner.own_observation(obs, 0, step * tau)))
        plan = planner.plan(obs)
        held.append(planner.hold_end[0])
        positions = positions + tau * (plan.velocities + drift)
    renewed = [h == pytest.approx((t + HOLD_STEPS) * tau) for t, h in enumerate(held)]
    if wind == 0.0:
        assert all(renewed) and seen == [None] * len(seen)
    else:
        # the mean of DRIFT_STEPS estimates (none at step 0) first says so at step 9
        assert all(renewed[:DRIFT_STEPS - 1]) and not any(renewed[DRIFT_STEPS - 1:])
        assert all(w == pytest.approx(drift) for w in seen[2:])  # through the holds


def test_each_uav_plans_with_a_wider_roundabout() -> None:
    """On board the arc each UAV takes on a crossing's rim is `ROOM` d_uav wider, a user's
    `yield_spacing` as the default, and the far turn needs the ways to spread `SPREAD`: a
    ring of 8 (5 closing on each head-on), whose crossing the centralised rule leaves to
    the near roundabout, is turned into from afar."""
    default = stage(Guidance, PlannerSettings()).yield_spacing
    assert stage(Guidance, on_board(PlannerSettings())).yield_spacing == default + ROOM
    assert stage(Guidance, on_board(PlannerSettings())).yield_spread == SPREAD
    user = apply(PlannerSettings(), {"yield_spacing": 3.0, "yield_spread": 1.0})
    assert stage(Guidance, on_board(user)).yield_spacing == 3.0 + ROOM
    assert stage(Guidance, on_board(user)).yield_spread == 1.0  # a user's spread is kept
    planner = DecentralisedPlanner(PlannerSettings(), Budget(generations=1),
                                   np.random.default_rng(0), Comms())
    planner.start(_observation(0, np.array([[0.0, 0.0], [8.0, 0.0]])))
    assert all(agent.stages.guidance.yield_spacing == default + ROOM  # type: ignore[attr-defined]
               for agent in planner._agents)
    a = 2 * np.pi * np.arange(8) / 8
    unit = np.column_stack([np.cos(a), np.sin(a)])
    ring, across = 30.0 + 20.0 * unit, 30.0 - 22.0 * unit
    assert not stage(Guidance, PlannerSettings()).yield_angles(ring, across, 1.5).any()
    assert (stage(Guidance, on_board(PlannerSettings())).yield_angles(ring, across, 1.5)
            > 0.0).all()
