"""A step problem whose hard constraints predict a drift (`StepProblem.constraint_drift`)
judges every candidate as the same step posed in the frame that drifts with the UAVs, and
keeps the world's objective."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from eospp.problem.dynamics import Dynamics
from eospp.problem.step import StepProblem

LEVELS = np.array([0.0, 0.75, 1.5, 2.0])  # m/s
TAU = 0.2  # s


def crowd(rng: np.random.Generator, dim: int) -> dict:
    """Six UAVs in a small box, 1.6 m or more apart and 0.1 m or more outside every
    margin, among four discs (spheres in 3D), two of them moving, each UAV's target a few
    metres off."""
    positions, centers = np.zeros((0, dim)), np.zeros((0, dim))
    radii = np.zeros(0)
    while len(centers) < 4:
        c, r = rng.uniform(1.0, 7.0, dim), rng.uniform(0.3, 0.9)
        if all(np.linalg.norm(c - o) > r + q for o, q in zip(centers, radii, strict=True)):
            centers, radii = np.vstack([centers, c]), np.append(radii, r)
    while len(positions) < 6:
        p = rng.uniform(0.3, 7.7, dim)
        if (np.linalg.norm(positions - p, axis=1) >= 1.6).all() and (
                np.linalg.norm(centers - p, axis=1) >= radii + 1.1).all():
            positions = np.vstack([positions, p])
    velocities = np.zeros((4, dim))
    velocities[:2] = rng.normal(0.0, 0.6, (2, dim))
    return dict(positions=positions, targets=positions + rng.normal(0.0, 3.0, (6, dim)),
                bounds=np.array([[0.0, 8.0]] * dim), centers=centers, radii=radii,
                velocities=velocities)


def posed(case: dict, drift: np.ndarray, drifting: bool, **kw) -> StepProblem:
    """The case's step with the drift in its constraints (drifting False) or posed in the
    drifting frame: targets and bounds less τ drift, obstacles at their velocity − drift
    (and, in 3D, the cylinders at −drift)."""
    shift = TAU * drift if drifting else np.zeros_like(drift)
    dim = len(drift)
    if dim == 3:
        kw = dict(kw, cylinder_centers=[[2.0, 6.0], [6.0, 2.5]], cylinder_radii=[0.7, 1.0],
                  cylinder_z=[[0.0, 1.5], [0.0, 10.0]], cylinder_clearance=1.0,
                  cylinder_velocity=-drift if drifting else None)
    return StepProblem.build(
        case["positions"], case["targets"] - shift, speed_levels=LEVELS, tau=TAU, d_uav=1.5,
        bounds=case["bounds"] - shift[:, None], obstacle_centers=case["centers"],
        obstacle_radii=case["radii"],
        obstacle_velocities=case["velocities"] - (drift if drifting else 0.0),
        obstacle_clearance=1.0, delta=1.0, constraint_drift=None if drifting else drift,
        **kw)


@pytest.mark.parametrize("dim, check, dynamics", [
    (2, "swept", None), (2, "endpoint", None), (2, "swept", Dynamics(1.5)),
    (3, "swept", None), (3, "swept", Dynamics(1.5))])
def test_constraint_drift_judges_as_the_drifting_frame(dim, check, dynamics) -> None:
    rng = np.random.default_rng(7 + dim)
    case = crowd(rng, dim)
    drift = rng.normal(0.0, 0.4, dim)
    kw = dict(collision_check=check, dynamics=dynamics,
              velocities=None if dynamics is None else rng.normal(0.0, 0.8, (6, dim)))
    judged, frame = posed(case, drift, False, **kw), posed(case, drift, True, **kw)
    world = posed(case, np.zeros(dim), False, **kw)
    assert np.array_equal(judged.near_uav, frame.near_uav)
    assert np.array_equal(judged.near_obstacle, frame.near_obstacle)
    levels = rng.integers(0, 4, (300, 6)) * (rng.random((300, 6)) < 0.5)  # half hover
    headings = rng.uniform(-np.pi, np.pi, (300, 6))
    elevations = rng.uniform(-0.6, 0.6, (300, 6)) if dim == 3 else None
    a = judged.terms(levels, headings, elevations)
    b = frame.terms(levels, headings, elevations)
    c = world.terms(levels, headings, elevations)
    assert a[1] == pytest.approx(b[1], abs=1e-9)  # the violation
    assert a[2] == pytest.approx(b[2], abs=1e-9)  # the penalty
    assert (a[1] > 0).any() and np.ptp(a[1]) > 0  # candidates judged apart
    assert not np.allclose(a[1], c[1])  # the drift moves the verdicts
    assert a[0] == pytest.approx(c[0], abs=1e-12)  # the objective stays the world's


def test_a_step_held_at_a_discs_margin_breaks_it_once_the_drift_is_predicted() -> None:
    """A UAV flying past a disc at exactly r_o + d_obs, a drift pushing it in: feasible
    when eq. (1) is the prediction, infeasible once the constraints predict the drift."""
    drift = np.array([0.0, 0.5])  # m/s, towards the disc
    kw = dict(speed_levels=LEVELS, tau=TAU, d_uav=1.5, bounds=[[-20.0, 20.0]] * 2,
              obstacle_centers=[[0.4, 2.0]], obstacle_radii=[1.0], obstacle_clearance=1.0)
    levels, headings = np.array([[3]]), np.array([[0.0]])
    calm = StepProblem.build([[0.0, 0.0]], [[10.0, 0.0]], **kw)
    windy = StepProblem.build([[0.0, 0.0]], [[10.0, 0.0]], constraint_drift=drift, **kw)
    assert calm.evaluate(levels, headings).feasible[0]
    held = windy.evaluate(levels, headings)
    assert not held.feasible[0]
    assert held.violation[0] == pytest.approx(TAU * drift[1], abs=1e-9)
    crab = np.array([[-np.arcsin(drift[1] / LEVELS[3])]])  # into the drift: the track y = 0
    assert windy.evaluate(levels, crab).feasible[0]


def test_other_uavs_discs_drift_with_the_uavs() -> None:
    """A disc that stands for another UAV (`obstacle_uavs`) is in the same wind: a UAV
    stepping towards a hovering neighbour's disc is judged as without the drift (their
    gap closes by the step alone), while a static obstacle's gap closes by the drift too."""
    drift = np.array([1.0, 0.0])
    positions = np.array([[0.0, 0.0]])
    kw = dict(speed_levels=LEVELS, tau=TAU, d_uav=1.5, bounds=np.array([[-50.0, 50.0]] * 2),
              obstacle_centers=[[2.9, 0.0]], obstacle_radii=[0.0], obstacle_velocities=[[0.0, 0.0]],
              obstacle_clearance=1.5, delta=1.0)
    levels, headings = np.array([[3]]), np.array([[0.0]])  # 0.4 m towards the disc
    calm = StepProblem.build(positions, positions, **kw).evaluate(levels, headings)
    assert calm.violation[0] == 0.0  # 2.9 - 0.4 = 2.5 >= 1.5: clear without the drift
    uav = StepProblem.build(positions, positions, constraint_drift=drift,
                            obstacle_uavs=np.array([True]), **kw).evaluate(levels, headings)
    solid = StepProblem.build(positions, positions, constraint_drift=drift,
                              **kw).evaluate(levels, headings)
    assert uav.violation[0] == calm.violation[0]
    kw_near = dict(kw, obstacle_centers=[[2.05, 0.0]])  # 0.4 + 0.2 drift: 1.45 < 1.5
    assert StepProblem.build(positions, positions, constraint_drift=drift,
                             **kw_near).evaluate(levels, headings).violation[0] > 0.0
    assert StepProblem.build(positions, positions, constraint_drift=drift,
                             obstacle_uavs=np.array([True]),
                             **kw_near).evaluate(levels, headings).violation[0] == 0.0
    assert solid.violation[0] == 0.0


def test_a_static_disc_posed_in_a_drifting_frame_keeps_its_braking_term() -> None:
    """The fallback's own check (`brake_for_moving` False) leaves out the braking terms of
    obstacles that move in the world only: a static disc the drifting frame moves at
    −drift (`obstacle_moving` False) keeps its term, and so does another UAV's disc."""
    drift = np.array([0.3, 0.0])
    positions = np.array([[0.0, 0.0]])
    dyn = Dynamics(2.0)
    levels, headings = np.array([[3]]), np.array([[0.0]])
    for marked in ({"obstacle_moving": np.array([False])},
                   {"obstacle_uavs": np.array([True])}):
        problem = StepProblem.build(
            positions, positions + 10.0, speed_levels=LEVELS, tau=TAU, d_uav=1.5,
            bounds=np.array([[-50.0, 50.0]] * 2), obstacle_centers=[[2.2, 0.0]],
            obstacle_radii=[0.0], obstacle_velocities=[-drift], obstacle_clearance=1.0,
            delta=1.0, velocities=np.array([[2.0, 0.0]]), dynamics=dyn, **marked)
        full = problem.evaluate(levels, headings).violation[0]
        own = dataclasses.replace(problem, brake_for_moving=False).evaluate(
            levels, headings).violation[0]
        assert full > 0.0 and own == full, marked
    moving = StepProblem.build(
        positions, positions + 10.0, speed_levels=LEVELS, tau=TAU, d_uav=1.5,
        bounds=np.array([[-50.0, 50.0]] * 2), obstacle_centers=[[2.2, 0.0]],
        obstacle_radii=[0.0], obstacle_velocities=[-drift], obstacle_clearance=1.0,
        delta=1.0, velocities=np.array([[2.0, 0.0]]), dynamics=dyn)
    assert dataclasses.replace(moving, brake_for_moving=False).evaluate(
        levels, headings).violation[0] < moving.evaluate(levels, headings).violation[0]
