"""Issue 11's metrics: the makespan lower bound and the smoothness of the executed motion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from eospp.results.metrics import (
    along_wind_bound,
    compute_metrics,
    makespan_lower_bound,
    makespan_way,
    result_summary,
    smoothness,
    steps_to_cover,
)
from eospp.scenario import builtin_scenario, parse_scenario
from eospp.world.loop import run

# One UAV flies 40 m east past a static disc of radius 2 m sitting on its straight line.
ONE_DISC = """
name = "one-disc"
[swarm]
start = {{ kind = "points", points = [[10.0, 30.0]] }}
target = {{ kind = "points", points = [[50.0, 30.0]] }}
[run]
max_steps = {steps}
[[obstacles]]
center = [30.0, 30.0]
radius = 2.0
velocity = [0.0, {vy}]
"""


def _short(name: str, steps: int):
    sc = builtin_scenario(name)
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))


def test_makespan_bound_is_the_geodesic_round_the_clearance_disc():
    result = run(parse_scenario(ONE_DISC.format(steps=1, vy=0.0)), "capt", seed=0)
    keep, far = 2.0 + result.d_obs, 20.0  # keep-out radius, distance of both ends to centre
    tangent = math.sqrt(far**2 - keep**2)
    arc = keep * (math.pi - 2.0 * math.acos(keep / far))
    assert makespan_way(result) == pytest.approx(2.0 * tangent + arc, abs=1e-4)
    m = compute_metrics(result)
    assert m.lower_bound_steps == 100  # straight line: ⌈(40 − 0.25) / 0.4⌉
    assert m.makespan_lower_bound == 101  # ⌈(40.452 − 0.25 − 0.01) / 0.4⌉


def test_a_moving_obstacle_is_ignored_by_the_bound():
    result = run(parse_scenario(ONE_DISC.format(steps=1, vy=0.5)), "capt", seed=0)
    assert makespan_way(result) == pytest.approx(40.0)


def test_the_bound_is_over_every_assignment_under_the_default_rule():
    # Hungarian sends the centre UAV of the 3x3 grid 25 m; so does every other assignment
    result = run(_short("calm", 1), "capt", seed=0)
    assert makespan_way(result) == pytest.approx(25.0)
    # 1,000 UAVs: the min-sum assignment's longest way (217 steps) is not the least possible
    big = run(_short("scale-1000", 1), "capt", seed=0)
    m = compute_metrics(big)
    assert m.makespan_lower_bound < m.lower_bound_steps


def test_an_imposed_fixed_assignment_is_the_bound_for_every_planner():
    # the antipodal circle's targets are its own start points: the free bottleneck would be 0
    result = run(_short("circle-16", 1), "capt", seed=0)
    assert makespan_way(result) == pytest.approx(40.0)
    assert makespan_lower_bound(result) == 100


def test_no_successful_run_beats_the_bound():
    result = run(builtin_scenario("calm"), "capt", seed=0)
    m = compute_metrics(result)
    assert m.success and m.makespan_lower_bound <= m.steps


def test_a_tailwind_shortens_the_bound():
    calm = run(_short("calm", 1), "capt", seed=0)
    windy = dataclasses.replace(calm, wind=np.array([[2.0, 0.0]]))
    assert steps_to_cover(25.0, calm) == 62  # ⌈24.75 / 0.4⌉
    assert steps_to_cover(25.0, windy) == 31  # ⌈24.75 / 0.8⌉, the wind held on
    assert steps_to_cover(0.2, calm) == 0


def test_straight_lines_at_constant_speed_are_perfectly_smooth():
    result = run(builtin_scenario("calm"), "capt", seed=0)
    turn, speed_change = smoothness(result)
    assert turn < 1e-9
    # CAPT holds each UAV's speed and only slows on the last step
    assert speed_change < 0.1


def test_smoothness_measures_turns_and_speed_changes_per_uav_step():
    base = run(_short("calm", 4), "capt", seed=0)
    n = base.positions.shape[1]
    # every UAV: east at 1 m/s, north at 1 m/s, east at 2 m/s, hover
    moves = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 0.0], [0.0, 0.0]]) * base.tau
    path = base.positions[0][None] + np.concatenate([[[0.0, 0.0]], np.cumsum(moves, 0)])[:, None]
    result = dataclasses.replace(base, positions=np.broadcast_to(path, (5, n, 2)).copy())
    turn, speed_change = smoothness(result)
    assert turn == pytest.approx((math.pi / 2 + math.pi / 2) / 2)  # the hover has no heading
    assert speed_change == pytest.approx((0.0 + 1.0 + 2.0) / 3)


def test_the_new_metrics_are_in_the_json_summary():
    result = run(_short("calm", 1), "capt", seed=0)
    summary = result_summary(result)
    assert summary["makespan_lower_bound"] == 62
    assert summary["mean_heading_change"] is None  # one step: nothing to compare
    assert summary["mean_speed_change"] is None


@pytest.fixture(scope="module")
def capt_3d():
    return run(builtin_scenario("3d-calm"), "capt", seed=0)


def test_3d_lower_bounds_cover_the_climb_at_the_vertical_speed_limit(capt_3d):
    m = compute_metrics(capt_3d)
    assert capt_3d.max_vertical_speed == 1.0
    # CAPT's synchronised straight lines arrive at the bound: the top layer's climb to the
    # sphere's top at 1 m/s sets it, not the 12 m radius at 2 m/s (30 steps)
    assert m.success and m.lower_bound_steps == m.steps == 53
    no_limit = dataclasses.replace(capt_3d, max_vertical_speed=None)
    assert compute_metrics(no_limit).lower_bound_steps == 30
    assert m.makespan_lower_bound <= m.steps
    assert m.lower_bound_path_length <= m.path_length


def test_the_3d_makespan_bound_covers_the_climb_whatever_the_assignment(capt_3d):
    from eospp.problem.assignment import AssignmentRule, assign, travel_times

    m = compute_metrics(capt_3d)
    no_limit = compute_metrics(dataclasses.replace(capt_3d, max_vertical_speed=None))
    assert no_limit.makespan_lower_bound == 30  # the way alone: 12 m at 2 m/s
    assert 30 < m.makespan_lower_bound == 47 <= m.steps == 53
    # Why 47 and not the step bound's 53: that is the t = 0 assignment's (on distances,
    # CAPT's squared), which sends one UAV 10.7 m up; least total time with the climb at
    # 1 m/s has every UAV within 47 steps, so no bound valid for any assignment can say 53.
    start, points = capt_3d.positions[0], capt_3d.target_points
    pick = assign(AssignmentRule.HUNGARIAN, start, points,
                  cost=travel_times(start, points, np.full(27, 2.0), np.full(27, 1.0)))
    gap = points[pick] - start
    need = np.maximum((np.linalg.norm(gap, axis=1) - 0.25) / 2.0, (np.abs(gap[:, 2]) - 0.25))
    assert math.ceil(need.max() / 0.2 - 1e-9) == 47


# Three UAVs in a 3D wind (up and along x), three targets at different heights.
CLIMB = """
name = "climb-3d"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 30.0]]
[swarm]
start = { kind = "points", points = [[5.0, 5.0, 5.0], [5.0, 10.0, 5.0], [5.0, 15.0, 5.0]] }
target = { kind = "points", points = [[8.0, 5.0, 20.0], [30.0, 10.0, 7.0], [15.0, 15.0, 12.0]] }
[limits]
speed_levels = [0.0, 1.0, 2.0]
max_vertical_speed = 0.5
[run]
max_steps = 20
[wind]
velocity = [0.3, 0.0, 0.2]
"""


def test_the_3d_makespan_bound_is_the_least_longest_count_over_assignments():
    import itertools

    result = run(parse_scenario(CLIMB), "capt", seed=0)
    assert result.steps == 20  # the record ends before arrival: the last wind is held
    start, points, tau, tol = result.positions[0], result.target_points, 0.2, 0.25

    def steps(p, q) -> int:  # the oracle: step by step, both reaches, the wind as recorded
        way, rise = np.linalg.norm(q - p) - tol, abs(q[2] - p[2]) - tol
        covered = climbed = 0.0
        for t in itertools.count():
            if covered >= way and climbed >= rise:
                return t
            w = result.wind[min(t, len(result.wind) - 1)]
            covered += tau * (2.0 + np.linalg.norm(w))
            climbed += tau * (0.5 + abs(w[2]))

    want = min(max(steps(start[i], points[k]) for i, k in enumerate(order))
               for order in itertools.permutations(range(3)))
    assert makespan_lower_bound(result) == want
    old = steps_to_cover(makespan_way(result), result)  # the way alone
    assert want > old


def test_3d_smoothness_is_the_angle_between_velocities_and_z_counts_as_outside(capt_3d):
    turn, _ = smoothness(capt_3d)
    assert turn < 1e-6  # straight lines in space
    bent = capt_3d.positions.copy()
    t = capt_3d.steps // 2
    bent[t + 1:, 0, 2] += 0.1 * np.arange(1, capt_3d.steps - t + 1)  # UAV 0 climbs on
    turn, _ = smoothness(dataclasses.replace(capt_3d, positions=bent))
    assert turn > 0.0
    out = capt_3d.positions.copy()
    out[5, 3, 2] = 31.0  # above the 30 m ceiling, x and y inside
    assert compute_metrics(dataclasses.replace(capt_3d, positions=out)).workspace_violations == 1


# One UAV flies 10 m north, straight into a 0.5 m/s wind from the north from step 0 on.
UPWIND = """
name = "upwind"
[swarm]
start = { kind = "points", points = [[30.0, 20.0]] }
target = { kind = "points", points = [[30.0, 30.0]] }
[run]
max_steps = 60
[wind]
velocity = [0.0, -0.5]
onset_step = 0
"""


def test_the_wind_bound_is_the_progress_upwind():
    result = run(parse_scenario(UPWIND), "capt", seed=0)
    # every step gains at most τ (s_max − 0.5) = 0.3 m towards the target: ⌈9.75 / 0.3⌉
    assert along_wind_bound(result) == 33
    m = compute_metrics(result)
    assert m.makespan_lower_bound == 33 <= m.steps
    # the way's bound lets the UAV gain the wind's speed: ⌈9.75 / 0.5⌉
    assert steps_to_cover(makespan_way(result), result) == 20


def test_the_wind_bound_holds_the_last_wind_beyond_the_record():
    short = run(parse_scenario(UPWIND.replace("max_steps = 60", "max_steps = 5")), "capt",
                seed=0)
    assert short.steps == 5 and along_wind_bound(short) == 33


def test_no_wind_run_beats_the_wind_bound():
    for seed in (0, 1):
        result = run(_short("wind", 500), "capt", seed=seed)
        m = compute_metrics(result)
        assert m.success and along_wind_bound(result) <= m.steps
        # tighter than the way's bound: a target lies upwind
        assert m.makespan_lower_bound > steps_to_cover(makespan_way(result), result)


def test_the_large_swarm_makespan_way_counts_the_targets_farthest_from_any_uav(monkeypatch):
    """Above DENSE_UP_TO² pairs the bound is the larger of each UAV's nearest target and
    each target's nearest UAV (every target of an expanding grid must be reached): never
    more than the exact bottleneck way, and here well above the UAV side alone."""
    import dataclasses

    from scipy.spatial.distance import cdist

    from eospp.optimizers.budget import Budget
    from eospp.problem import assignment
    from eospp.results.metrics import makespan_way
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import run

    sc = builtin_scenario("scale-100")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1))
    result = run(sc, "eospp", seed=0, budget=Budget(generations=1))
    exact = makespan_way(result)
    monkeypatch.setattr(assignment, "DENSE_UP_TO", 5)
    weak = makespan_way(result)
    d = cdist(result.positions[0], result.target_points)
    assert weak == max(d.min(axis=1).max(), d.min(axis=0).max())
    assert d.min(axis=1).max() < 0.5 * weak <= 0.5 * exact


@pytest.mark.parametrize("climb", [None, 0.5])
def test_the_fewest_steps_from_the_nearest_targets_are_those_of_every_target(climb):
    """A large 3D swarm's bound: each UAV's fewest steps found from its nearest targets
    equal the least over every target (the whole N x K table)."""
    from types import SimpleNamespace

    from eospp.results.metrics import _fewest_steps_3d, _steps_3d

    rng = np.random.default_rng(3)
    for n, k in ((300, 300), (200, 500), (50, 40)):
        start = rng.uniform(0.0, 60.0, (n, 3))
        targets = rng.uniform(0.0, 60.0, (k, 3)) * np.array([1.0, 1.0, 2.5])
        record = SimpleNamespace(arrival_tolerance=0.25, tau=0.2,
                                 wind=rng.uniform(-0.5, 0.5, (4, 3)))
        top = rng.choice([1.0, 2.0], n)
        vz = None if climb is None else np.full(n, climb)
        every = _steps_3d(start, targets, top, vz, record).min(axis=1).max()
        assert _fewest_steps_3d(start, targets, top, vz, record) == every


def test_a_large_3d_swarm_bound_counts_the_targets_farthest_from_any_uav(monkeypatch):
    """Above DENSE_UP_TO² pairs (forced here) the 3D bound of a block expanding into a
    sphere is the larger of the two sides, never above the exact bottleneck bound."""
    import dataclasses

    from eospp.optimizers.budget import Budget
    from eospp.problem import assignment
    from eospp.results.metrics import _makespan_lower_bound_3d, _steps_3d
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import run

    sc = builtin_scenario("3d-calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=1))
    result = run(sc, "eospp", seed=0, budget=Budget(generations=1))
    exact = _makespan_lower_bound_3d(result)
    monkeypatch.setattr(assignment, "DENSE_UP_TO", 2)
    n = result.positions.shape[1]
    steps = _steps_3d(result.positions[0], result.target_points, np.full(n, result.s_max),
                      np.full(n, result.max_vertical_speed), result)
    sides = (steps.min(axis=1).max(), steps.min(axis=0).max())
    assert _makespan_lower_bound_3d(result) == max(sides) <= exact


def _wall_3d(gap: bool) -> str:
    """One UAV 24 m across a wall of buildings 8 m high (radius 2 m, 3.5 m apart) at
    y = 15, 2 m above the floor both ends; with `gap`, the wall stops short of x = 20."""
    xs = np.arange(0.0, 14.1 if gap else 21.1, 3.5)
    walls = "".join(f'[[obstacles]]\nkind = "cylinder"\ncenter = [{x}, 15.0]\nradius = 2.0\n'
                    f"z = [0.0, 8.0]\n" for x in xs)
    return f"""
name = "wall-3d"
[workspace]
bounds = [[0.0, 20.0], [0.0, 30.0], [0.0, 20.0]]
[swarm]
start = {{ kind = "points", points = [[10.0, 3.0, 2.0]] }}
target = {{ kind = "points", points = [[10.0, 27.0, 2.0]] }}
[limits]
speed_levels = [0.0, 1.0, 2.0]
max_vertical_speed = 1.0
[run]
max_steps = 200
{walls}"""


def test_the_3d_makespan_bound_counts_the_climb_over_a_wall_with_no_way_round():
    from eospp.optimizers.budget import Budget

    result = run(parse_scenario(_wall_3d(gap=False)), "eospp", seed=0,
                 budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.success and m.safety_violations == 0
    # up to the roof plus d_obs (9 m) and down again: 14 m less the tolerance at 1 m/s
    assert m.makespan_lower_bound == math.ceil((14.0 - 0.25) / 1.0 / 0.2 - 1e-9) == 69
    assert m.lower_bound_steps == 60  # the straight line: (24 − 0.25) m at 2 m/s
    assert m.makespan_lower_bound <= m.steps


def test_the_3d_makespan_bound_takes_the_sooner_of_over_and_round_where_a_way_round_exists():
    from eospp.optimizers.budget import Budget

    result = run(parse_scenario(_wall_3d(gap=True)), "eospp", seed=0,
                 budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.success and m.safety_violations == 0
    assert 60 < m.makespan_lower_bound < 69  # round the wall's end is sooner than over it
    assert m.makespan_lower_bound <= m.steps
