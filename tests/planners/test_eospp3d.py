"""The EOSPP planners in 3D (issue 12): 3D plans, max_vertical_speed, the fallback's 3D set
and a tiny closed loop flown without the world (positions += τ v)."""

from __future__ import annotations

import numpy as np
import pytest

from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners import fallback
from eospp.planners.eospp import EOSPPPlanner
from eospp.planners.fast import FastPlanner
from eospp.planners.guided import GuidedPlanner
from eospp.planners.presets import eospp_planner
from eospp.planners.settings import PlannerSettings, Preset

LIMITS = Limits(max_vertical_speed=0.5)
BOUNDS = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
BUILDING = dict(cylinder_centers=[[20.0, 20.0]], cylinder_radii=[3.0],
                cylinder_z=[[0.0, 14.0]])


def block(n_side: int = 3, spacing: float = 2.0, center=(8.0, 8.0, 6.0)) -> np.ndarray:
    g = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + center


def observe(positions: np.ndarray, targets: np.ndarray, step: int = 0,
            velocities: np.ndarray | None = None, limits: Limits = LIMITS) -> Observation:
    return Observation(step=step, positions=positions, targets=targets,
                       obstacle_centers=[[13.5, 8.0, 5.0]], obstacle_radii=[0.5],
                       obstacle_velocities=[[0.0, 0.0, 0.0]], obstacle_clearance=1.0,
                       limits=limits, bounds=BOUNDS, velocities=velocities, **BUILDING)


def gaps(obs: Observation, move: np.ndarray) -> tuple[float, float, float]:
    """Smallest separation, sphere clearance and cylinder clearance (m) over a step of the
    given displacements (N, 3), measured with the geometry functions."""
    p = obs.positions
    i, j = np.triu_indices(len(p), 1)
    sep = float(min_distance_over_step(p[i] - p[j], move[i] - move[j]).min())
    sphere = float((min_distance_over_step(p - obs.obstacle_centers[0], move)
                    - obs.obstacle_radii[0]).min())
    axis = np.array([*obs.cylinder_centers[0], 0.0])
    cyl = float(min_distance_to_cylinder(p - axis, move, obs.cylinder_radii[0],
                                         *obs.cylinder_z[0]).min())
    return sep, sphere, cyl


@pytest.mark.parametrize("cls", [EOSPPPlanner, FastPlanner, GuidedPlanner])
def test_every_eospp_planner_says_it_flies_3d(cls) -> None:
    assert cls.dimensions == (2, 3)


@pytest.mark.parametrize("preset", list(Preset))
def test_a_3d_plan_is_feasible_moves_towards_the_targets_and_keeps_vz(preset) -> None:
    start = block()
    targets = start + np.array([6.0, 6.0, 5.0])
    obs = observe(start, targets)
    planner = eospp_planner(PlannerSettings(preset=preset), Budget(generations=10),
                            np.random.default_rng(1))
    plan = planner.plan(obs)
    assert plan.elevations is not None and plan.elevations.shape == (27,)
    assert plan.feasible
    v = plan.velocities
    assert v.shape == (27, 3)
    assert np.abs(v[:, 2]).max() <= LIMITS.max_vertical_speed + 1e-12
    assert np.abs(plan.elevations).max() <= np.pi / 2
    move = LIMITS.tau * v
    before = np.linalg.norm(targets - start, axis=1).mean()
    after = np.linalg.norm(targets - start - move, axis=1).mean()
    assert after < before - 0.1
    sep, sphere, cyl = gaps(obs, move)
    assert sep >= LIMITS.d_uav and sphere >= LIMITS.d_obs and cyl >= LIMITS.d_obs


def test_the_3d_fallback_set_has_hover_towards_and_away(rng) -> None:
    start = block()
    targets = start + np.array([0.0, 0.0, 8.0])
    planner = EOSPPPlanner(PlannerSettings(), Budget(generations=1), rng)
    problem = planner.problem(observe(start, targets))
    towards, towards_e = fallback.direction_to_targets(problem)
    np.testing.assert_allclose(towards_e, np.pi / 2)  # straight up
    away, away_e = fallback.direction_away_from_threat(problem)
    assert away_e is not None and np.isfinite(away).all()
    levels, headings, names = fallback.fixed_set(problem, towards, away)
    phi = fallback.fixed_set_elevations(problem, towards_e, away_e)
    assert names[0] == "hover" and (levels[0] == 0).all()
    assert phi.shape == levels.shape == headings.shape
    # the fallback from a hopeless ES answer (every UAV down at full speed into the floor
    # region below the block's bottom layer is fine, but into each other is not) is feasible
    n = len(start)
    fb = fallback.choose(problem, np.full(n, 3), np.zeros(n), elevations=np.zeros(n))
    assert fb.feasible and fb.elevations is not None


def test_a_uav_inside_a_buildings_margin_is_led_out(rng) -> None:
    """Start 0.5 m from the wall (clearance 1): the fallback's 3D escape ends outside it."""
    start = np.array([[20.0, 16.5, 6.0], [30.0, 30.0, 6.0]])
    obs = observe(start, start + np.array([0.0, 10.0, 0.0]))
    planner = EOSPPPlanner(PlannerSettings(), Budget(generations=3), rng)
    plan = planner.plan(obs)
    move = LIMITS.tau * plan.velocities
    axis = np.array([20.0, 20.0, 0.0])
    before = float(min_distance_to_cylinder(start[:1] - axis, 0 * move[:1], 3.0, 0.0, 14.0)[0])
    after = float(min_distance_to_cylinder(start[:1] + move[:1] - axis, 0 * move[:1], 3.0,
                                           0.0, 14.0)[0])
    assert after > before


@pytest.mark.parametrize("preset", [Preset.PAPER, Preset.GUIDED])
def test_a_tiny_3d_closed_loop_arrives_without_a_violation(preset) -> None:
    """Eight UAVs climb past a sphere to a block 3 m up and 3 m over, a building near: every
    step is flown
    exactly as planned (positions += τ v, no wind), checked with the geometry functions."""
    start = block(2, 2.5, (12.0, 12.0, 4.0))
    targets = start + np.array([3.0, 0.0, 3.0])  # each UAV its own point of the block
    planner = eospp_planner(PlannerSettings(preset=preset), Budget(generations=10),
                            np.random.default_rng(5))
    positions, velocities = start.copy(), np.zeros_like(start)
    for step in range(150):
        obs = observe(positions, targets, step, velocities)
        plan = planner.plan(obs)
        velocities = plan.velocities_in(3)
        assert np.abs(velocities[:, 2]).max() <= LIMITS.max_vertical_speed + 1e-12
        move = LIMITS.tau * velocities
        sep, sphere, cyl = gaps(obs, move)
        assert sep >= LIMITS.d_uav - 1e-9
        assert sphere >= LIMITS.d_obs - 1e-9 and cyl >= LIMITS.d_obs - 1e-9
        positions = positions + move
        if np.linalg.norm(targets - positions, axis=1).max() < 0.5:
            break
    # 3 m at 2 m/s needs 8 steps horizontally, 3 m at 0.5 m/s 30 steps vertically (a shift:
    # no UAV's way crosses another's, so the paper's one-step objective has no trap)
    assert np.linalg.norm(targets - positions, axis=1).max() < 0.5
    assert step < 100
    assert (positions[:, 2] > start[:, 2] + 2.5).all()


def test_the_disturbance_observer_measures_a_3d_drift(rng) -> None:
    """A 3D wind moved every UAV by τ (v + w): the observer's estimate is w, (3,)."""
    from eospp.planners.disturbance import DisturbanceObserver

    start = block()
    wind = np.array([0.2, -0.1, 0.3])
    observer = DisturbanceObserver()
    first = observe(start, start + 5.0)
    command = rng.normal(0.0, 1.0, start.shape)
    observer.record(first, command)
    second = observe(start + LIMITS.tau * (command + wind), start + 5.0, step=1)
    np.testing.assert_allclose(observer.estimate(second), wind, atol=1e-12)


WINDY_BLOCK = """
name = "windy-block"
[workspace]
bounds = [[0.0, 40.0], [0.0, 40.0], [0.0, 20.0]]
[swarm]
start = { kind = "points", points = [[8.0, 14.0, 6.0], [8.0, 18.0, 6.0], [8.0, 22.0, 8.0],
                                    [8.0, 26.0, 8.0]] }
target = { kind = "points", points = [[32.0, 14.0, 8.0], [32.0, 18.0, 8.0], [32.0, 22.0, 6.0],
                                     [32.0, 26.0, 6.0]] }
[limits]
max_vertical_speed = 1.0
[run]
max_steps = 160
[[obstacles]]
kind = "cylinder"
center = [20.0, 12.0]
radius = 3.0
z = [0.0, 18.0]
[wind]
velocity = [0.0, -0.5, 0.0]
onset_step = 0
"""


def test_the_default_planner_keeps_its_margins_in_a_3d_wind_past_a_building() -> None:
    # The wind blows the swarm towards the building: the guided planner poses a 3D step in
    # the drifting frame, so what it finds feasible keeps d_obs in the wind too (before, it
    # raised on the (3,) drift, and posed calm it let the wind push UAVs into the margin).
    from eospp.results.metrics import compute_metrics
    from eospp.scenario import parse_scenario
    from eospp.world.loop import run

    sc = parse_scenario(WINDY_BLOCK, default_name="windy-block", source="windy.toml")
    m = compute_metrics(run(sc, "eospp", seed=0, budget=Budget(generations=10)))
    assert m.success, m.outcome
    assert m.safety_violations == 0 and m.min_clearance >= sc.limits.d_obs - 1e-9


def test_the_default_planner_assigns_3d_targets_by_their_climb() -> None:
    """3d-calm's world assignment (least squared distances) sends a UAV 10.7 m up at
    1 m/s: 53 steps. The first plan re-solves it on the ways' times, climb included, and
    the swarm arrives at the makespan bound over every assignment (47)."""
    from eospp.results.metrics import compute_metrics
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import run

    result = run(builtin_scenario("3d-calm"), "eospp", seed=0, budget=Budget(generations=5))
    m = compute_metrics(result)
    assert m.success and m.safety_violations == 0
    assert m.lower_bound_steps == 53  # the world's t = 0 assignment
    assert m.steps == m.makespan_lower_bound == 47
    assert (result.assignment[1] != result.assignment[0]).any()  # re-solved by the planner


def test_the_first_3d_step_among_buildings_builds_no_field_inside_its_deadline(monkeypatch
                                                                               ) -> None:
    # `prepare` (the world calls it before the first, timed, step) builds the field round
    # the footprints, tangent graph and all; a step whose targets differ from the observed
    # ones (the filling's, here) rebuilds only the targets' part (`like=`).
    from eospp.problem.guidance import GuidanceField
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import World
    from eospp.world.registry import make_planner

    sc = builtin_scenario("3d-city")
    rng = np.random.default_rng(0)
    planner = make_planner("eospp", sc, rng, Budget(generations=2))
    world = World(sc.instantiate(rng), rng, assign=planner.assign, planner_assigns=True)
    builds: list[bool] = []
    real = GuidanceField.build.__func__

    def counted(cls, *args, **kwargs):
        builds.append(kwargs.get("like") is not None)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(GuidanceField, "build", classmethod(counted))
    planner.prepare(world.observe())
    assert builds == [False]  # the one full build, untimed
    for _ in range(6):
        world.step(planner.plan(world.observe()))
    assert builds[0] is False and all(builds[1:])  # every timed build keeps the graph
