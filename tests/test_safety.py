"""Closed-loop safety of the EOSPP planner, property-tested over generated scenarios.

Hypothesis builds scenario files (N from 2 to 30 in random formations that pass the loader's
validation, 0 to 5 obstacles, some moving at most half as fast as the UAVs, wind up to half
the top speed with random gusts), and each is flown with a counted budget. Over them:

- no run ever collides;
- with no wind and only static obstacles, no step violates a separation or clearance
  (SPEC §5) under the swept check: the swarm starts feasible and hover keeps it so, and
  the planner's fallback always tries hover.

The default run flies a few dozen scenarios; `pytest -m slow` flies a thousand.
Deterministic: derandomized hypothesis, counted budgets, fixed seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eospp.es import Budget
from eospp.metrics import compute_metrics
from eospp.planners.base import Observation
from eospp.planners.eospp import EOSPPPlanner
from eospp.scenario import Limits, PlannerSettings, Scenario, scenario_from_dict
from eospp.simulation import RunResult, run

D_UAV, D_OBS, S_MAX = 1.5, 1.0, 2.0  # m, m, m/s: the defaults every generated case keeps
FLIGHTS = {"default": 0, "static": 0}  # scenarios flown in this session (for the report)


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


@st.composite
def cases(draw: st.DrawFn, wind: bool = True, moving: bool = True) -> Case:
    n = draw(st.integers(2, 30), label="uavs")
    seed = draw(st.integers(0, 2**32 - 1), label="seed")
    cell = draw(st.floats(1.6, 4.0), label="cell")
    n_obstacles = draw(st.integers(0, 5), label="obstacles")
    rng = np.random.default_rng(seed)
    cols = max(2, math.ceil(math.sqrt(2 * n)))
    size = 4.0 + (cols + 1) * cell  # m, side of the region one formation occupies
    low = max(24.0, 2.2 * size)
    side = float(draw(st.floats(low, low + 40.0), label="workspace"))
    margin = 1.0 + cell
    start = _jittered_grid(rng, n, cell, rng.uniform(margin, side - size, 2), cols)
    target = _jittered_grid(rng, n, cell, rng.uniform(margin, side - size, 2), cols)
    pts = np.vstack([start, target])

    obstacles = []
    for _ in range(n_obstacles):
        radius = float(rng.uniform(0.5, 3.0))
        for _try in range(50):
            c = rng.uniform(0.0, side, 2)
            if np.linalg.norm(pts - c, axis=1).min() >= radius + D_OBS + 0.05:
                break
        else:
            continue
        ob = {"center": c.tolist(), "radius": radius}
        if moving and rng.random() < 0.5:  # moving, at most half the UAVs' top speed
            speed, angle = rng.uniform(0.1, 0.5 * S_MAX), rng.uniform(0.0, 2 * math.pi)
            ob["velocity"] = [speed * math.cos(angle), speed * math.sin(angle)]
        obstacles.append(ob)

    data: dict = {
        "workspace": {"bounds": [[0.0, side], [0.0, side]]},
        "swarm": {"start": {"kind": "points", "points": start.tolist()},
                  "target": {"kind": "points", "points": target.tolist()}},
        "run": {"max_steps": draw(st.integers(40, 80), label="max_steps")},
        "obstacles": obstacles,
    }
    if wind and draw(st.booleans(), label="windy"):
        def breeze() -> list[float]:
            speed, angle = rng.uniform(0.0, 0.5 * S_MAX), rng.uniform(0.0, 2 * math.pi)
            return [speed * math.cos(angle), speed * math.sin(angle)]

        data["wind"] = {"velocity": breeze(), "onset_step": int(rng.integers(0, 30)),
                        "gusts": [{"step": int(rng.integers(0, 60)), "velocity": breeze()}
                                  for _ in range(int(rng.integers(0, 4)))]}
    return Case(data=data, seed=int(rng.integers(0, 1000)),
                generations=draw(st.integers(20, 40), label="generations"))


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    """With `-s`, print how many generated scenarios were flown (for the safety report)."""
    yield
    print(f"\n[test_safety] scenarios flown: {FLIGHTS}")


FAST = settings(max_examples=24, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(FAST, max_examples=1000)


def _assert_collision_free(case: Case) -> None:
    result = case.fly()
    FLIGHTS["default"] += 1
    assert result.outcome != "collision", f"{result.collision}; case {case.data}"


def _assert_no_violation(case: Case) -> None:
    result = case.fly()
    FLIGHTS["static"] += 1
    m = compute_metrics(result)
    assert result.outcome != "collision", result.collision
    assert m.safety_violations == 0, (
        f"min separation {m.min_separation}, min clearance {m.min_clearance}; {case.data}")
    assert result.feasible.all()


@given(cases())
@FAST
def test_generated_scenarios_never_collide(case: Case) -> None:
    _assert_collision_free(case)


@given(cases(wind=False, moving=False))
@settings(FAST, max_examples=16)
def test_static_calm_scenarios_never_violate_a_margin(case: Case) -> None:
    _assert_no_violation(case)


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
    from eospp import fallback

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
