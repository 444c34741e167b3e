"""Closed-loop safety of the EOSPP planner, property-tested over generated scenarios.

Hypothesis builds scenario files (N from 2 to 30 in jittered grids, the target formation
11-16 m beyond the start one in a random direction; 1 to 3 static obstacles standing on
UAVs' straight paths as `placement = "blocking"` puts them, up to 2 moving obstacles at
0.2-0.5 × s_max aimed across a UAV's path, wind up to half the top speed with random
gusts), and each is flown with a counted budget until it arrives or 2 × its lower bound +
40 steps. Over them:

- no run ever collides;
- with no wind and only static obstacles, no step violates a separation or clearance
  (SPEC §5) under the swept check: the swarm starts feasible and hover keeps it so, and
  the planner's fallback always tries hover;
- the generator keeps meeting obstacles: at least MEET_SHARE of fixed-seed cases come
  within d_obs + δ of one (hypothesis also reports it as an event).

Counterexamples found are kept as regression tests below.
The default run flies a couple of dozen scenarios; `pytest -m slow` flies a thousand.
Deterministic: derandomized hypothesis, counted budgets, fixed seeds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.eospp import EOSPPPlanner
from eospp.planners.settings import PlannerSettings
from eospp.problem.assignment import assign_targets
from eospp.results.metrics import compute_metrics
from eospp.scenario import (
    Scenario,
    parse_scenario,
    scenario_from_dict,
)
from eospp.world.loop import run
from eospp.world.record import RunResult

D_UAV, D_OBS, S_MAX = 1.5, 1.0, 2.0  # m, m, m/s: the defaults every generated case keeps
DELTA, TAU, TOL = 1.0, 0.2, 0.25  # m, s, m: planner.delta, limits.tau, arrival tolerance
NEAR = D_OBS + DELTA  # m: within this of an obstacle the planner's avoidance is engaged
MEET_SHARE = 0.6  # of generated cases must come within NEAR of an obstacle (checked below)
FLIGHTS = {"default": 0, "static": 0, "meeting": 0}  # scenarios flown (for the report)


@dataclass(frozen=True)
class Case:
    """A generated scenario with the budget it is flown with."""

    data: dict
    seed: int
    generations: int

    def scenario(self) -> Scenario:
        return scenario_from_dict(self.data, default_name="generated")

    def fly(self) -> RunResult:
        return run(self.scenario(), "eospp", seed=self.seed,
                   budget=Budget(generations=self.generations))


def _jittered_grid(rng: np.random.Generator, n: int, cell: float, origin: np.ndarray,
                   cols: int) -> np.ndarray:
    """n points in random cells of a grid, each jittered inside its cell, all pairs at
    least D_UAV + 0.01 apart (the jitter is at most (cell − D_UAV − 0.01) / 2 per axis)."""
    rows = math.ceil(2 * n / cols) + 1
    cells = rng.choice(rows * cols, size=n, replace=False)
    base = np.column_stack([cells % cols, cells // cols]) * cell
    jitter = max((cell - D_UAV - 0.01) / 2.0 / math.sqrt(2.0), 0.0)
    return origin + base + rng.uniform(-jitter, jitter, size=(n, 2))


def _on_a_path(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray
               ) -> tuple[int, np.ndarray]:
    """A UAV and a point at a fraction 0.3–0.7 of its straight path to its target."""
    i = int(rng.integers(len(start)))
    return i, start[i] + rng.uniform(0.3, 0.7) * (goal[i] - start[i])


def _build(rng: np.random.Generator, n: int, cell: float, gap: float, n_blocking: int,
           n_moving: int, windy: bool, generations: int, seed: int) -> Case:
    """A scenario whose obstacles stand on, or cross, the swarm's paths.

    The target formation lies `gap` metres beyond the start formation, in a random
    direction. Static obstacles are placed like `[random_obstacles] placement = "blocking"`:
    centred at a fraction 0.3–0.7 of a UAV's straight path to its Hungarian-assigned
    target, resampled while within r + d_obs + δ of any start or target point. Moving
    obstacles are aimed across a UAV's path so that they reach a point of it about when
    the UAV would, at 0.2–0.5 × s_max: a one-step planner can always retreat from an
    obstacle slower than itself, so faster ones would test the planner's horizon, not its
    safety logic (SPEC §5's margins assume the swarm can keep away). max_steps is twice
    the lower bound plus 40: every flight that is not held in a local minimum arrives
    well within it (measured: at most 1.5 × the bound); a UAV held at the margin of an
    obstacle square on its path (a limit of the greedy one-step planner, a matter of
    liveness, not safety) then hovers there to the end, which tests the margin anyway.
    """
    cols = max(2, math.ceil(math.sqrt(2 * n)))
    rows = math.ceil(2 * n / cols) + 1
    width, height = (cols - 1) * cell, (rows - 1) * cell
    start = _jittered_grid(rng, n, cell, np.zeros(2), cols)
    shift = np.array([width + gap, rng.uniform(-0.5, 0.5) * height])
    target = _jittered_grid(rng, n, cell, shift, cols)
    theta = rng.uniform(0.0, 2 * math.pi)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    start, target = start @ rot.T, target @ rot.T
    pts = np.vstack([start, target])
    margin = rng.uniform(3.0, 8.0)
    offset = margin - pts.min(axis=0)
    start, target, pts = start + offset, target + offset, pts + offset
    upper = pts.max(axis=0) + rng.uniform(3.0, 8.0, 2)
    goal = target[assign_targets(start, target)]
    lower_bound = math.ceil((np.linalg.norm(goal - start, axis=1).max() - TOL) / (S_MAX * TAU))

    def clear_of_points(c: np.ndarray, radius: float) -> bool:
        return bool(np.linalg.norm(pts - c, axis=1).min() >= radius + NEAR)

    obstacles = []
    for _ in range(n_blocking):
        radius = float(rng.uniform(0.5, 3.0))
        for _try in range(200):
            c = _on_a_path(rng, start, goal)[1]
            if clear_of_points(c, radius):
                obstacles.append({"center": c.tolist(), "radius": radius})
                break
    for _ in range(n_moving):
        radius = float(rng.uniform(0.5, 2.0))
        for _try in range(200):
            i, p = _on_a_path(rng, start, goal)
            along = goal[i] - start[i]
            length = float(np.linalg.norm(along))
            normal = np.array([-along[1], along[0]]) / max(length, 1e-9)
            angle = rng.uniform(-math.pi / 4, math.pi / 4) + (math.pi if rng.random() < 0.5
                                                               else 0.0)
            rot2 = np.array([[math.cos(angle), -math.sin(angle)],
                             [math.sin(angle), math.cos(angle)]])
            v = rng.uniform(0.2, 0.5) * S_MAX * (rot2 @ normal)
            eta = np.linalg.norm(p - start[i]) / S_MAX * rng.uniform(1.0, 2.0)  # s
            c = p - v * eta
            if clear_of_points(c, radius):
                obstacles.append({"center": c.tolist(), "radius": radius,
                                  "velocity": v.tolist()})
                break

    data: dict = {
        "workspace": {"bounds": [[0.0, float(upper[0])], [0.0, float(upper[1])]]},
        "swarm": {"start": {"kind": "points", "points": start.tolist()},
                  "target": {"kind": "points", "points": target.tolist()}},
        "run": {"max_steps": 2 * lower_bound + 40},
        "obstacles": obstacles,
    }
    if windy:
        def breeze() -> list[float]:
            speed, angle = rng.uniform(0.0, 0.5 * S_MAX), rng.uniform(0.0, 2 * math.pi)
            return [speed * math.cos(angle), speed * math.sin(angle)]

        data["wind"] = {"velocity": breeze(), "onset_step": int(rng.integers(0, 30)),
                        "gusts": [{"step": int(rng.integers(0, 60)), "velocity": breeze()}
                                  for _ in range(int(rng.integers(0, 4)))]}
    return Case(data=data, seed=seed, generations=generations)


@st.composite
def cases(draw: st.DrawFn, wind: bool = True, moving: bool = True) -> Case:
    n = draw(st.integers(2, 30))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    return _build(
        rng, n, cell=draw(st.floats(1.6, 3.0)),
        gap=draw(st.floats(11.0, 16.0)),  # room for a blocking r ≤ 3 obstacle
        n_blocking=draw(st.integers(1, 3)),
        n_moving=draw(st.integers(0, 2)) if moving else 0,
        windy=wind and draw(st.booleans()),
        generations=draw(st.integers(20, 30)),
        seed=int(rng.integers(0, 1000)))


def _meets_an_obstacle(result: RunResult) -> bool:
    return bool(result.steps and result.min_clearance.min() < NEAR)


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    """With `-s`, print how many generated scenarios were flown (for the safety report)."""
    yield
    print(f"\n[test_safety] scenarios flown: {FLIGHTS}")


# The default run does not shrink (a shrink of these flights takes minutes, beyond the
# default run's 60 s); a failure prints the full case, `-m slow` shrinks.
FAST = settings(max_examples=8, derandomize=True, deadline=None, database=None,
                phases=[Phase.explicit, Phase.generate],
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(FAST, max_examples=1000, phases=list(Phase))


def _events(result: RunResult) -> None:
    """Hypothesis statistics (`--hypothesis-show-statistics`): how many cases meet one."""
    if currently_in_test_context():
        event("meets an obstacle" if _meets_an_obstacle(result) else "never within d_obs + δ")
        event(f"outcome: {result.outcome}")


def _assert_collision_free(case: Case) -> RunResult:
    result = case.fly()
    FLIGHTS["default"] += 1
    _events(result)
    assert result.outcome != "collision", f"{result.collision}; {case}"
    return result


def _assert_no_violation(case: Case) -> RunResult:
    result = case.fly()
    FLIGHTS["static"] += 1
    _events(result)
    m = compute_metrics(result)
    assert result.outcome != "collision", f"{result.collision}; {case}"
    assert m.safety_violations == 0, (
        f"min separation {m.min_separation}, min clearance {m.min_clearance}; {case}")
    assert result.feasible.all()
    return result


@given(cases())
@FAST
def test_generated_scenarios_never_collide(case: Case) -> None:
    _assert_collision_free(case)


@given(cases(wind=False, moving=False))
@settings(FAST, max_examples=6)
def test_static_calm_scenarios_never_violate_a_margin(case: Case) -> None:
    _assert_no_violation(case)


def _seeded_case(seed: int, wind: bool, moving: bool) -> Case:
    """The generator of `cases` driven by a plain seed instead of hypothesis."""
    rng = np.random.default_rng(seed)
    return _build(rng, int(rng.integers(2, 31)), cell=float(rng.uniform(1.6, 3.0)),
                  gap=float(rng.uniform(11.0, 16.0)), n_blocking=int(rng.integers(1, 4)),
                  n_moving=int(rng.integers(0, 3)) if moving else 0,
                  windy=wind and bool(rng.random() < 0.5),
                  generations=int(rng.integers(20, 31)), seed=int(rng.integers(1000)))


def test_generated_cases_really_meet_obstacles() -> None:
    """The generator must keep exercising avoidance: most flights come within d_obs + δ
    of an obstacle (and these flights are held to the same properties)."""
    met = 0
    flights = [(seed, True, True) for seed in range(3)] + [(seed, False, False)
                                                           for seed in range(3, 6)]
    for seed, wind, moving in flights:
        case = _seeded_case(seed, wind, moving)
        result = (_assert_collision_free if wind or moving else _assert_no_violation)(case)
        FLIGHTS["meeting"] += 1
        met += _meets_an_obstacle(result)
    assert met >= MEET_SHARE * len(flights), f"only {met} of {len(flights)} met an obstacle"


# Found by test_generated_scenarios_never_collide with the path-aimed generator, shrunk by
# hand (12 → 4 UAVs, 4 → 3 obstacles). Sensitive to the last digits: rounding the TOML to
# millimetres makes the run succeed, so the numbers are kept exact.
PINCH_TOML = """\
[workspace]
bounds = [[0.0, 20.560626193189165], [0.0, 39.2838398033787]]

[swarm.start]
kind = "points"
points = [[8.32024756773202, 7.171027051333656],
          [14.267223950715023, 9.415654820655861],
          [16.144469125346234, 7.372075804111984],
          [14.388280848235468, 5.437750820204717]]

[swarm.target]
kind = "points"
points = [[9.20526921629364, 24.373465969364787],
          [15.160506798002295, 28.22624296516956],
          [9.2272687169115, 32.14015185877166],
          [13.04286063016001, 32.22729096811483]]

[run]
max_steps = 164

[[obstacles]]
center = [11.696928661958623, 19.453188252556195]
radius = 1.924141680367486

[[obstacles]]
center = [20.14034956540992, 20.539114874883904]
radius = 1.517826941083416
velocity = [-0.7502195837304116, -0.6205664248058931]

[[obstacles]]
center = [5.037011683402001, 15.937583999392103]
radius = 0.9010521024531761
velocity = [0.7631277284375944, -0.005023471759631947]
"""


# Found by the generator: UAV 0 waits in a 0.73 m channel between a static obstacle and
# a slow moving one (no plan is feasible from step 30); at step 42 the fallback used to
# return hover, which the moving obstacle sweeps into, although moving 0.3 m north stays
# clear of both. The fallback now ranks plans that predict no collision (margins removed)
# first among the infeasible ones.
def test_regression_pinched_between_a_static_and_a_slow_moving_obstacle() -> None:
    scenario = parse_scenario(PINCH_TOML, default_name="pinch")
    result = run(scenario, "eospp", seed=159, budget=Budget(generations=20))
    assert result.outcome != "collision", result.collision


# Found by test_generated_scenarios_never_collide (not shrunk: out of time). 28 UAVs, two
# static obstacles on their paths, two slow moving ones, an unobserved wind of 0.74 m/s.
WIND_DRIFT_CASE = json.loads("""
    {"workspace": {"bounds": [[0.0, 54.62595164488491], [0.0, 35.782601543841544]]},
    "swarm": {"start": {"kind": "points", "points": [[37.927530537945614, 21.279326258514637],
    [33.57581899650715, 20.767657736207234], [33.21088599064075, 27.0948700534584],
    [36.073975988321166, 18.932193638520133], [47.86860558795073, 28.54262995698164],
    [39.45196348210306, 27.622322991008307], [41.96421291309743, 25.828317841941065],
    [47.69508801079416, 30.370747828505547], [38.288835600327744, 16.691809428096057],
    [46.83880623846488, 15.535103528546546], [46.29095838553482, 23.765357352361388],
    [39.97385193717496, 23.423091539767306], [42.19584959741307, 23.54259524059915],
    [45.66390541213601, 30.37382427471093], [38.677555239915456, 14.680928366663027],
    [35.71236617035539, 20.824210696379346], [33.76885925307326, 18.551856226937335],
    [41.635823868779305, 30.141755184265936], [46.22829791381141, 26.326300069672264],
    [48.82767643092369, 17.730130930797408], [48.87955559174886, 19.706069996732566],
    [43.86797286621288, 26.06660986790297], [40.563513671561665, 17.001853674847858],
    [33.62336429968146, 23.00787626686613], [44.00482149952969, 23.903346220197015],
    [43.966083358484894, 28.099477005836214], [42.924833410124336, 15.105874814641103],
    [33.20620175627921, 29.306063183751533]]}, "target": {"kind": "points",
    "points": [[20.83507669391757, 10.757542758245695], [12.635911572724929,
    8.308233204515915], [5.750192003521654, 11.843773232772989], [20.180802356409,
    21.705070739055436], [14.114589553877252, 14.582164024305113], [8.586668464647516,
    7.856164424206085], [18.435202702201067, 14.845848491103288], [14.476595736113019,
    12.50131075970674], [6.477328130150681, 7.407818039742615], [20.37404290902359,
    17.270150411861906], [10.64913901335521, 8.13383737017623], [18.84741964992208,
    13.103415079730137], [17.136177891437878, 8.523578774630057], [5.473998768903016,
    16.125951050206044], [14.794493174238667, 10.447054570355316], [12.44879089063226,
    10.453995173095443], [16.84525362411387, 10.814724571246842], [16.62082657839521,
    12.615777771607572], [16.052528344944605, 16.965293685660416], [8.068090783546175,
    12.083335789736783], [16.928941585416343, 6.324575732803378], [14.65821972387883,
    8.167581625439912], [17.905870682591644, 21.621385939571766], [10.522204481612121,
    5.804916150535284], [20.656664655970516, 13.087622460995085], [13.99377020467854,
    19.107451995260725], [14.28587835183442, 16.960683626174045], [8.687956113892525,
    5.473998768903016]]}}, "run": {"max_steps": 248},
    "obstacles": [{"center": [27.249833322784447, 20.247767096324186],
    "radius": 2.5525634677095885}, {"center": [24.548407560697143, 24.957637406612708],
    "radius": 1.8559503722865056}, {"center": [22.670430831287558, 30.739348321275834],
    "radius": 1.1274627535616975, "velocity": [0.6967575222489997, -0.47508047215495697]},
    {"center": [30.277945899049136, 11.074730544484426], "radius": 0.5946469276512208,
    "velocity": [-0.039393418533459526, 0.7908356440340178]}],
    "wind": {"velocity": [-0.5979058352846156, -0.4321346505337505], "onset_step": 25,
    "gusts": [{"step": 21, "velocity": [-0.5917900541256733, 0.001705570919678561]}]}}
""")


# Found by the generator: an unobserved wind of 0.74 m/s (0.37 s_max) from step 25 presses
# a crowd of 28 UAVs against a static obstacle; from step 41 no plan is feasible, and the
# fallback, ranking infeasible plans by their swept violation (which cannot shrink below
# its value at the step's start), kept UAV 15 in the margin until the wind pushed it into
# the obstacle at step 49. It now ranks them by the end-point violation after the
# predicted-collision tier, so the UAV leaves the margin.
def test_regression_wind_drifts_a_crowded_uav_into_a_static_obstacle() -> None:
    result = Case(data=WIND_DRIFT_CASE, seed=907, generations=21).fly()
    assert result.outcome != "collision", result.collision


@pytest.mark.slow
@given(cases())
@SLOW
def test_generated_scenarios_never_collide_many(case: Case) -> None:
    _assert_collision_free(case)


@pytest.mark.slow
@given(cases(wind=False, moving=False))
@SLOW
def test_static_calm_scenarios_never_violate_a_margin_many(case: Case) -> None:
    _assert_no_violation(case)


# --------------------------------------------------------------------------- the contract


def _observation(positions, targets, centers=(), radii=(), velocities=None) -> Observation:
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    m = len(centers)
    return Observation(
        step=0, positions=positions, targets=targets, obstacle_centers=centers,
        obstacle_radii=np.asarray(radii, dtype=float).reshape(m),
        obstacle_velocities=np.zeros((m, 2)) if velocities is None else velocities,
        obstacle_clearance=np.full(m, D_OBS), limits=Limits(),
        bounds=np.array([[0.0, 60.0], [0.0, 60.0]]))


def _planner(generations: int = 10, fallback: bool = True) -> EOSPPPlanner:
    return EOSPPPlanner(PlannerSettings(fallback=fallback), Budget(generations=generations),
                        np.random.default_rng(5))


@given(st.integers(1, 12), st.integers(0, 2**32 - 1), st.integers(0, 3))
@settings(max_examples=40, derandomize=True, deadline=None, database=None)
def test_controls_are_always_finite_and_in_range(n: int, seed: int, n_obs: int) -> None:
    """Whatever the state (even infeasible from the start), levels and headings are valid."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 10.0, (n, 2))  # often closer than d_uav: infeasible at the start
    obs = _observation(pos, rng.uniform(0.0, 60.0, (n, 2)), rng.uniform(0.0, 10.0, (n_obs, 2)),
                       rng.uniform(0.1, 3.0, n_obs))
    plan = _planner(generations=int(rng.integers(0, 4))).plan(obs)
    assert plan.levels.dtype.kind == "i"
    assert ((plan.levels >= 0) & (plan.levels < 4)).all()
    assert np.isfinite(plan.headings).all()
    assert ((plan.headings >= 0.0) & (plan.headings < 2 * math.pi)).all()
    assert np.isfinite(plan.velocities).all()


def test_fallback_finds_hover_when_the_es_finds_nothing_feasible() -> None:
    """Nine UAVs packed at exactly d_uav: almost every random candidate collides, hover not."""
    g = np.arange(3) * D_UAV
    pos = np.column_stack([np.repeat(g, 3), np.tile(g, 3)]) + 30.0
    obs = _observation(pos, pos[::-1] + 0.1)
    paper = _planner(generations=0, fallback=False).plan(obs)
    safe = _planner(generations=0).plan(obs)
    assert not paper.feasible  # the initial population alone has no feasible candidate
    assert safe.feasible
    assert "fallback" in safe.message


def test_fallback_moves_a_uav_out_of_a_margin_it_is_already_inside() -> None:
    """Inside an obstacle's clearance nothing is feasible; the UAV must not move closer."""
    pos = np.array([[10.0, 10.0]])
    obs = _observation(pos, [[20.0, 10.0]], centers=[[13.0, 10.0]], radii=[2.5])
    plan = _planner(generations=0).plan(obs)
    assert not plan.feasible
    after = pos + 0.2 * plan.velocities
    assert np.linalg.norm(after - [13.0, 10.0]) >= np.linalg.norm(pos - [13.0, 10.0])


def test_feasible_es_answer_is_returned_unchanged() -> None:
    """The fallback never replaces a feasible ES answer (the paper's behaviour is kept)."""
    obs = _observation([[10.0, 10.0], [20.0, 20.0]], [[15.0, 10.0], [25.0, 20.0]])
    a = _planner(fallback=True).plan(obs)
    b = _planner(fallback=False).plan(obs)
    assert a.feasible and b.feasible
    assert np.array_equal(a.levels, b.levels) and np.array_equal(a.headings, b.headings)


@pytest.mark.parametrize("bad, message", [
    ({"positions": [[np.nan, 1.0], [3.0, 3.0]]}, "positions: must be finite"),
    ({"positions": [[1.0, 1.0, 1.0]], "targets": [[1.0, 1.0, 1.0]]}, "positions: must have"),
    ({"positions": np.zeros((0, 2)), "targets": np.zeros((0, 2))}, "swarm is empty"),
    ({"targets": [[1.0, 1.0]]}, "targets: 1 targets for 2 UAVs"),
    ({"targets": [[1.0, np.inf], [2.0, 2.0]]}, "targets: must be finite"),
    ({"bounds": [[0.0, -1.0], [0.0, 60.0]]}, "bounds"),
    ({"obstacle_radii": [-1.0]}, "must be >= 0"),
])
def test_invalid_observation_raises_a_clear_value_error(bad: dict, message: str) -> None:
    fields = {"step": 0, "positions": [[1.0, 1.0], [5.0, 5.0]], "targets": [[2.0, 2.0],
              [6.0, 6.0]], "obstacle_centers": [[30.0, 30.0]], "obstacle_radii": [1.0],
              "obstacle_velocities": [[0.0, 0.0]], "obstacle_clearance": [1.0],
              "limits": Limits(), "bounds": [[0.0, 60.0], [0.0, 60.0]]}
    fields.update(bad)
    with pytest.raises(ValueError, match=message.replace("[", r"\[")):
        Observation(**fields)


def test_plan_function_validates_and_returns_valid_controls() -> None:
    import eospp
    from eospp.scenario import Obstacle

    plan = eospp.plan([[10.0, 10.0], [12.0, 10.0]], [[20.0, 10.0], [20.0, 14.0]],
                      obstacles=[Obstacle((15.0, 10.0), 1.0)], budget=Budget(generations=5))
    assert plan.feasible and np.isfinite(plan.velocities).all()
    with pytest.raises(ValueError, match="positions: must be finite"):
        eospp.plan([[np.nan, 0.0]], [[1.0, 1.0]])
    with pytest.raises(ValueError, match="obstacles"):
        eospp.plan([[1.0, 1.0]], [[2.0, 2.0]], obstacles=[((3.0, 3.0), 1.0)])


def test_a_ten_kilometre_workspace_gives_finite_fitness() -> None:
    """exp(mean distance) overflows float64 beyond 709 m; the log-domain fitness must not."""
    obs = _observation([[10.0, 10.0], [20.0, 20.0]], [[9000.0, 9000.0], [9500.0, 9990.0]])
    obs = Observation(**{**obs.__dict__, "bounds": np.array([[0.0, 1e4], [0.0, 1e4]])})
    planner = _planner(generations=3)
    problem = planner.problem(obs)
    e = problem.evaluate(np.array([[3, 3]]), np.array([[0.8, 0.8]]))
    assert np.isfinite(e.log_fitness).all()
    assert planner.plan(obs).feasible



def test_fixed_set_heads_away_from_the_nearest_threat_and_towards_targets() -> None:
    from eospp.planners import fallback

    # UAV 0 next to the left wall, UAV 1 just right of an obstacle, UAV 2 with nothing near.
    obs = _observation([[0.3, 30.0], [24.0, 10.0], [40.0, 40.0]],
                       [[10.0, 30.0], [30.0, 10.0], [40.0, 50.0]],
                       centers=[[20.0, 10.0]], radii=[2.0])
    problem = _planner().problem(obs)
    away = fallback.heading_away_from_threat(problem)
    assert away[0] == pytest.approx(0.0)  # the wall's inward normal
    assert away[1] == pytest.approx(0.0)  # straight away from the obstacle's centre
    levels, headings, names = fallback.fixed_set(problem)
    assert names == ["hover", *["towards"] * 3, *["away"] * 3]
    assert (levels[0] == 0).all() and levels[1:].min() >= 1
    assert headings[1:4, 2] == pytest.approx([math.pi / 2] * 3)  # towards its target
    assert headings[4:, 2] == pytest.approx([math.pi / 2] * 3)  # nothing near: towards too
    assert ((headings >= 0) & (headings < 2 * math.pi)).all()


# Found by the seeded generator (seed 276). 20 UAVs, 5 obstacles (2 moving), an unobserved
# wind whose gust from step 21 is 0.90 m/s = 0.45 s_max. UAV 10 was held in a pocket between
# static obstacles 0 (r 0.92 m) and 2 and two UAVs, inside their margins, so the ES found
# nothing feasible from step 22 on. The fallback, predicting with eq. (1), chose controls it
# predicted to keep (or widen) the gap to obstacle 0 on every step, and the wind took
# 0.06-0.15 m of it each step (0.85 m at step 25, 0.03 m at step 43, inside at step 43): the
# sum of the violations it ranks by is nearly flat inside overlapping margins, so nothing
# opposed the drift. Not unavoidable: at 2 m/s against 0.9 m/s of wind, headings 268-308°
# kept the UAV out of every obstacle for 2 s even at step 43. The fallback now predicts with
# the drift its disturbance observer measured over the last step (eospp.planners.disturbance).
# Planner seeds 278 and 279 fly the same world; without the observer they collide, even with
# the ring of headings the repair tries (seed 554 below): 2 of 30 planner seeds did, several
# more came within 0.25 m. With it none of the 30 came within 0.47 m.
@pytest.mark.parametrize("planner_seed", [None, 278, 279])
def test_regression_strong_gust_drifts_a_uav_into_a_small_obstacle(planner_seed) -> None:
    case = _seeded_case(276, wind=True, moving=True)
    if planner_seed is not None:
        case = Case(data=case.data, seed=planner_seed, generations=case.generations)
    _assert_collision_free(case)


# Found by the seeded generator (seed 554), no wind. UAV 19, held in the margin of moving
# obstacle 4 (0.72 m/s) among the crowd, was caught between it and moving obstacle 3
# (r 1.88 m, 0.73 m/s) closing in from the other side. At step 64 every plan of the fixed
# set predicted a collision, and the repair's options (hover, towards, away from the
# nearest threat, at right angles to that) could not remove it: away from obstacle 4 is
# into obstacle 3. Headings 25-75° at 1.5-2 m/s were collision-free for that step (and kept
# it out of both discs for 2 s). A UAV inside a margin now also tries 16 evenly spaced
# headings at each speed level (see the test below for that step alone).
def test_regression_a_moving_obstacle_catches_a_uav_without_wind() -> None:
    _assert_collision_free(_seeded_case(554, wind=True, moving=True))


def test_fallback_escapes_between_two_obstacles_closing_in() -> None:
    """Step 64 of seed 554, the UAV alone: inside the margins of obstacles closing in from
    both sides, away from the nearest (west) is into the other (east); a heading between
    them and the static one to the north is collision-free, and the fallback must find it."""
    from eospp.geometry.distance import min_distance_over_step
    from eospp.planners import fallback
    from eospp.problem.step import StepProblem

    problem = StepProblem.build(
        [[14.0, 21.8]], [[13.2, 35.9]], speed_levels=np.array(Limits().speed_levels),
        tau=TAU, d_uav=D_UAV, bounds=[[0.0, 32.0], [0.0, 50.0]],
        obstacle_centers=[[15.29, 20.3], [12.27, 21.79], [13.66, 27.75]],
        obstacle_radii=[1.88, 1.72, 2.87], obstacle_velocities=[[-0.69, -0.24],
                                                                [0.61, -0.37], [0.0, 0.0]],
        obstacle_clearance=D_OBS)
    assert fallback.heading_away_from_threat(problem)[0] == pytest.approx(0.0, abs=0.05)
    fb = fallback.choose(problem, np.zeros(1, dtype=np.int64), np.zeros(1))
    step = problem.speed_levels[fb.levels[0]] * TAU * np.array([math.cos(fb.headings[0]),
                                                                 math.sin(fb.headings[0])])
    start = problem.positions[0] - problem.obstacle_centers
    moved = step - TAU * problem.obstacle_velocities
    clearance = min_distance_over_step(start, moved) - problem.obstacle_radii
    assert clearance.min() > 0.0, (fb, clearance)


def test_only_the_deepest_uavs_inside_a_margin_try_the_ring() -> None:
    """The ring's cost is bounded in a large swarm: the `limit` deepest inside get it."""
    from eospp.planners import fallback

    obs = _observation(np.array([[10.0, 10.0], [11.0, 10.0], [12.4, 10.0], [20.0, 20.0]]),
                       [[10.0, 20.0], [11.0, 20.0], [12.4, 20.0], [20.0, 30.0]])
    problem = _planner().problem(obs)  # UAVs 0, 1: 0.5 m inside d_uav; 2: 0.1 m; 3: clear
    assert fallback._inside_a_margin(problem, 10).tolist() == [0, 1, 2]
    assert fallback._inside_a_margin(problem, 2).tolist() == [0, 1]


def test_a_repair_round_of_a_large_swarm_stops_at_the_deadline_between_chunks() -> None:
    """A round is N · 13 candidates of N UAVs (seconds at N = 1,000); it checks the
    deadline every CHUNK_UAVS UAV-candidates. A fake clock passes the deadline after the
    first check of the round: exactly one chunk is evaluated after the fixed set."""
    from eospp.optimizers.budget import Deadline
    from eospp.planners import fallback

    g = np.arange(15) * 0.9 * D_UAV  # 225 UAVs, every one inside another's d_uav
    pos = np.column_stack([np.repeat(g, 15), np.tile(g, 15)]) + 10.0
    problem = _planner().problem(_observation(pos, pos + 3.0))
    n = problem.size
    levels, headings = np.zeros(n, dtype=np.int64), np.zeros(n)
    ticks = iter([0.0])  # the round starts in time; at the second chunk's check it is over
    fb = fallback.choose(problem, levels, headings,
                         deadline=Deadline(clock=lambda: next(ticks, 2.0), end=1.0))
    fixed = 1 + len(fallback.fixed_set(problem, fallback.heading_to_targets(problem),
                                       fallback.heading_away_from_threat(problem),
                                       fallback._movable(problem))[0])
    chunk = fallback.CHUNK_UAVS // n
    assert chunk < 13 * n  # the round has more than one chunk
    assert fb.evaluations == fixed + chunk


def test_a_chunked_repair_round_chooses_what_one_evaluation_of_all_rows_chooses(
        monkeypatch) -> None:
    from eospp.planners import fallback

    g = np.arange(5) * 0.9 * D_UAV  # 25 UAVs inside each other's d_uav, one obstacle
    pos = np.column_stack([np.repeat(g, 5), np.tile(g, 5)]) + 10.0
    problem = _planner().problem(_observation(pos, pos[::-1] + 2.0, centers=[[13.0, 13.0]],
                                              radii=[0.5]))
    start = np.zeros(problem.size, dtype=np.int64), np.zeros(problem.size)
    results = []
    for chunk_uavs in (10**9, 7 * problem.size, 1):  # one chunk; 7 rows; one row each
        monkeypatch.setattr(fallback, "CHUNK_UAVS", chunk_uavs)
        results.append(fallback.choose(problem, *start))
    assert results[0].source == "repair"
    for r in results[1:]:
        assert np.array_equal(r.levels, results[0].levels)
        assert np.array_equal(r.headings, results[0].headings)
        assert r.evaluations == results[0].evaluations


def test_disturbance_observer_measures_the_drift_of_the_last_step() -> None:
    """Observed displacement minus commanded velocity, over the UAVs seen at both steps."""
    from eospp.planners.disturbance import DisturbanceObserver

    wind = np.array([-0.2, 0.87])  # m/s
    pos = np.array([[10.0, 10.0], [20.0, 20.0], [30.0, 10.0]])
    vel = np.array([[2.0, 0.0], [0.0, -0.75], [0.0, 0.0]])
    observer = DisturbanceObserver()
    first = _observation(pos, pos + 5.0)
    assert observer.estimate(first) is None  # nothing seen before
    observer.record(first, vel)
    moved = pos + TAU * (vel + wind)
    # UAV 1 has dropped out: the other two are matched by their ids.
    later = Observation(**{**_observation(moved[[0, 2]], pos[[0, 2]]).__dict__, "step": 1,
                           "uav_ids": np.array([0, 2])})
    assert observer.estimate(later) == pytest.approx(wind, abs=1e-9)
    calm = Observation(**{**_observation(pos + TAU * vel, pos).__dict__, "step": 1})
    assert observer.estimate(calm) is None  # rounding only: no drift
    late = Observation(**{**later.__dict__, "step": 2})
    assert observer.estimate(late) is None  # not the next step


def test_drift_problem_predicts_each_uav_moved_by_the_drift_too() -> None:
    """`problem(observation, drift)` scores a plan exactly as p̂ = p + τ (v + drift) would:
    the reference folds the drift into each UAV's commanded velocity instead."""
    from eospp.problem.step import StepProblem

    obs = _observation(np.array([[10.0, 10.0], [11.6, 10.0]]), [[10.0, 20.0], [11.6, 20.0]],
                       centers=[[10.0, 12.8]], radii=[1.0], velocities=np.array([[0.3, 0.0]]))
    planner = _planner()
    drift = np.array([0.4, 4.5])  # m/s: hover drifts 0.9 m north, into the clearance
    levels, headings = np.array([[0, 0], [2, 1], [3, 3]]), np.array([[0.0, 0.0], [1.0, 4.0],
                                                                      [4.5, 4.7]])
    got = planner.problem(obs, drift).evaluate(levels, headings)
    speed = np.asarray(Limits().speed_levels)[levels]
    vx, vy = speed * np.cos(headings) + drift[0], speed * np.sin(headings) + drift[1]
    reference = StepProblem.build(
        obs.positions, obs.targets, speed_levels=np.hypot(vx, vy).ravel(), tau=TAU,
        d_uav=D_UAV, bounds=obs.bounds, obstacle_centers=obs.obstacle_centers,
        obstacle_radii=obs.obstacle_radii, obstacle_velocities=obs.obstacle_velocities,
        obstacle_clearance=D_OBS).evaluate(np.arange(vx.size).reshape(vx.shape),
                                           np.arctan2(vy, vx))
    assert got.violation == pytest.approx(reference.violation, abs=1e-9)
    assert got.mean_distance == pytest.approx(reference.mean_distance, abs=1e-9)
    assert got.log_fitness == pytest.approx(reference.log_fitness, abs=1e-9)
    assert not got.feasible[0] and planner.problem(obs).evaluate(levels, headings).feasible[0]


# --- with acceleration limits (issue 13) ---------------------------------------------------
# Under `[dynamics]` hover is braking at the full rate, and every step's plan must leave
# that manoeuvre free (problem/step.py): by induction the static, calm closed loop keeps
# every margin (docs/dynamics.md). The same generated cases, flown with 1-2 m/s² limits.


def _with_limits(case: Case, accel: float) -> Case:
    return Case(data={**case.data, "dynamics": {"max_acceleration": accel}}, seed=case.seed,
                generations=case.generations)


@given(cases(wind=False, moving=False), st.floats(1.0, 2.0))
@settings(FAST, max_examples=3)
def test_static_calm_scenarios_with_acceleration_limits_never_violate_a_margin(
        case: Case, accel: float) -> None:
    _assert_no_violation(_with_limits(case, accel))


@given(cases(), st.floats(1.0, 2.0))
@settings(FAST, max_examples=2)
def test_generated_scenarios_with_acceleration_limits_never_collide(case: Case,
                                                                     accel: float) -> None:
    _assert_collision_free(_with_limits(case, accel))


@given(cases(wind=False, moving=False), st.floats(1.0, 2.0))
@settings(SLOW, max_examples=200)
@pytest.mark.slow
def test_many_static_calm_scenarios_with_acceleration_limits_never_violate_a_margin(
        case: Case, accel: float) -> None:
    _assert_no_violation(_with_limits(case, accel))
