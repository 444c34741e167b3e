"""The one-step problem: hard constraints, log fitness, exact pair pruning, check modes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from eospp.optimizers.budget import Budget
from eospp.optimizers.es import MixedIntegerES
from eospp.problem.step import DENSE_PAIRS_UP_TO, CollisionCheck, StepProblem

PAPER_SPEEDS = np.array([0.0, 0.75, 1.5, 2.0])  # m/s
TOL = 1e-9  # m, rounding allowance of the independent checks

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------- independent oracles


@dataclasses.dataclass
class Case:
    """Everything StepProblem.build takes, plus a population of candidates."""

    positions: np.ndarray
    targets: np.ndarray
    speed_levels: np.ndarray
    tau: float
    d_uav: float
    bounds: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    clearance: np.ndarray
    check: str
    levels: np.ndarray
    headings: np.ndarray
    penalty_weight: float = 1.0
    delta: float = 1.0

    def problem(self) -> StepProblem:
        return StepProblem.build(
            self.positions, self.targets, speed_levels=self.speed_levels, tau=self.tau,
            d_uav=self.d_uav, bounds=self.bounds, obstacle_centers=self.centers,
            obstacle_radii=self.radii, obstacle_velocities=self.velocities,
            obstacle_clearance=self.clearance, collision_check=self.check,
            penalty_weight=self.penalty_weight, delta=self.delta)


def displacement(case: Case, levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Eq. (1) over the step: (P, N, 2) float, m."""
    step = case.speed_levels[levels] * case.tau
    return step[..., None] * np.stack([np.cos(headings), np.sin(headings)], axis=-1)


def constraint_slack(case: Case, levels, headings, oracle) -> np.ndarray:
    """Independent measure of every hard constraint for P candidates: (P,) float, m.

    The smallest slack over all UAV pairs (distance - d_uav), UAV-obstacle pairs (centre
    distance - r - clearance) and end points (distance inside the bounds). Swept mode
    samples the motion densely (an upper bound of the true minimum distance, within 1e-6 m);
    endpoint mode measures the end points. Every constraint holds iff the slack is >= 0.
    """
    disp = displacement(case, levels, headings)
    n = len(case.positions)
    i, j = np.triu_indices(n, k=1)
    rel0 = case.positions[i] - case.positions[j]  # (K, 2)
    rel_d = disp[:, i] - disp[:, j]  # (P, K, 2)
    obs0 = case.positions[:, None, :] - case.centers[None, :, :]  # (N, M, 2)
    obs_d = disp[:, :, None, :] - (case.velocities * case.tau)[None, None, :, :]
    if case.check == "swept":
        pair = oracle(rel0, rel_d)
        obstacle = oracle(obs0, obs_d)
    else:
        pair = np.linalg.norm(rel0 + rel_d, axis=-1)
        obstacle = np.linalg.norm(obs0 + obs_d, axis=-1)
    end = case.positions + disp
    (x0, x1), (y0, y1) = case.bounds
    slack = np.minimum.reduce([end[..., 0] - x0, x1 - end[..., 0],
                               end[..., 1] - y0, y1 - end[..., 1]]).min(axis=1)
    if len(i):
        slack = np.minimum(slack, (pair - case.d_uav).min(axis=1))
    if len(case.centers):
        need = case.radii + case.clearance
        slack = np.minimum(slack, (obstacle - need).min(axis=(1, 2)))
    return slack


def satisfied(case: Case, levels, headings, oracle) -> np.ndarray:
    """(P,) bool: every hard constraint holds, up to rounding."""
    return constraint_slack(case, levels, headings, oracle) >= -TOL


def assert_feasible_iff_constraints_hold(case: Case, oracle) -> np.ndarray:
    ev = case.problem().evaluate(case.levels, case.headings)
    feasible = ev.violation == 0.0
    assert np.array_equal(feasible, ev.feasible)
    slack = constraint_slack(case, case.levels, case.headings, oracle)
    # violation == 0 implies every constraint holds, measured independently ...
    assert np.all(slack[feasible] >= -TOL), "a candidate marked feasible breaks a constraint"
    # ... and a candidate that clearly breaks one is not marked feasible.
    assert not np.any(feasible & (slack < -TOL))
    assert np.all(ev.violation[slack < -TOL] > 0.0)
    assert np.all(ev.violation >= 0.0) and np.all(np.isfinite(ev.violation))
    return feasible


# ---------------------------------------------------------------- hypothesis strategies


def floats(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def cases(draw) -> Case:
    n = draw(st.integers(1, 6))
    m = draw(st.integers(0, 3))
    pop = draw(st.integers(1, 12))
    top = draw(floats(0.5, 4.0))
    speeds = np.array([0.0, top / 3.0, 2.0 * top / 3.0, top])
    x0, y0 = draw(floats(-1.0, 1.0)), draw(floats(-1.0, 1.0))
    x1, y1 = draw(floats(7.0, 9.0)), draw(floats(7.0, 9.0))
    return Case(
        positions=draw(arrays(float, (n, 2), elements=floats(0.0, 8.0))),
        targets=draw(arrays(float, (n, 2), elements=floats(-2.0, 10.0))),
        speed_levels=speeds,
        tau=draw(floats(0.05, 1.0)),
        d_uav=draw(floats(0.2, 2.0)),
        bounds=np.array([[x0, x1], [y0, y1]]),
        centers=draw(arrays(float, (m, 2), elements=floats(-2.0, 10.0))),
        radii=draw(arrays(float, (m,), elements=floats(0.0, 2.5))),
        velocities=draw(arrays(float, (m, 2), elements=floats(-3.0, 3.0))),
        clearance=draw(arrays(float, (m,), elements=floats(0.0, 1.5))),
        check=draw(st.sampled_from(["swept", "endpoint"])),
        levels=draw(arrays(np.int64, (pop, n), elements=st.integers(0, 3))),
        headings=draw(arrays(float, (pop, n),
                             elements=st.floats(0.0, 2 * math.pi, exclude_max=True))),
    )


# ---------------------------------------------------------------- hard constraints


@PROPERTY
@given(case=cases())
def test_feasible_candidates_satisfy_every_hard_constraint(case, dense_min_distance):
    assert_feasible_iff_constraints_hold(case, dense_min_distance)


def random_crowded_case(rng: np.random.Generator, check: str, n: int = 4) -> Case:
    """UAVs and obstacles (one moving) packed close enough that constraints bind often."""
    return Case(
        positions=rng.uniform(0.0, 9.0, (n, 2)), targets=rng.uniform(0.0, 9.0, (n, 2)),
        speed_levels=PAPER_SPEEDS * 2.0, tau=0.4, d_uav=1.0,
        bounds=np.array([[0.3, 8.7], [0.3, 8.7]]),
        centers=np.array([[4.0, 4.0], [8.0, 1.0]]), radii=np.array([0.6, 0.4]),
        velocities=np.array([[0.0, 0.0], [-2.0, 1.5]]), clearance=np.array([0.5, 0.6]),
        check=check, levels=rng.integers(0, 4, (100, n)),
        headings=rng.uniform(0.0, 2 * math.pi, (100, n)))


@pytest.mark.parametrize("check", ["swept", "endpoint"])
def test_feasibility_matches_dense_checks_on_crowded_random_cases(rng, dense_min_distance,
                                                                  check):
    n_feasible = n_infeasible = 0
    for _ in range(10):
        feasible = assert_feasible_iff_constraints_hold(random_crowded_case(rng, check),
                                                        dense_min_distance)
        n_feasible += feasible.sum()
        n_infeasible += (~feasible).sum()
    assert n_feasible > 50 and n_infeasible > 50  # both sides of the property exercised


@pytest.mark.parametrize(("check", "seed"), [("swept", 0), ("swept", 1), ("endpoint", 2)])
def test_feasible_es_result_satisfies_every_hard_constraint(dense_min_distance, check, seed):
    rng = np.random.default_rng(seed)
    # A crowded grid next to a static and a moving obstacle, workspace edge close by.
    start = np.array([[2.0 + 1.6 * i, 2.0 + 1.6 * j] for i in range(3) for j in range(3)])
    case = Case(
        positions=start, targets=start[::-1] + np.array([3.0, 0.0]),
        speed_levels=PAPER_SPEEDS, tau=0.2, d_uav=1.5,
        bounds=np.array([[1.9, 20.0], [1.9, 20.0]]),
        centers=np.array([[8.6, 3.6], [3.6, 8.8]]), radii=np.array([1.5, 1.0]),
        velocities=np.array([[0.0, 0.0], [0.0, -2.0]]), clearance=np.array([1.0, 1.0]),
        check=check, levels=np.zeros((1, 9), int), headings=np.zeros((1, 9)))
    result = MixedIntegerES().minimize(case.problem(), Budget(generations=15), rng)
    assert result.feasible
    assert satisfied(case, result.levels[None], result.headings[None], dense_min_distance)[0]


# ---------------------------------------------------------------- fitness


def dense_penalty(case: Case, levels, headings, oracle) -> np.ndarray:
    """P(c) of SPEC §1 over all pairs, with distances along the sampled motion: (P,)."""
    disp = displacement(case, levels, headings)
    n = len(case.positions)
    rel0 = case.positions[:, None, :] - case.positions[None, :, :]
    d_pair = oracle(rel0, disp[:, :, None, :] - disp[:, None, :, :])
    upper = np.triu(np.ones((n, n), bool), k=1)
    phi_pair = np.where(upper & (d_pair < case.d_uav + case.delta),
                        (case.d_uav + case.delta - d_pair) ** 2, 0.0)
    penalty = phi_pair.sum(axis=(1, 2))
    if len(case.centers):
        obs0 = case.positions[:, None, :] - case.centers[None, :, :]
        obs_d = disp[:, :, None, :] - (case.velocities * case.tau)[None, None, :, :]
        d_obs = oracle(obs0, obs_d) - case.radii  # to the obstacle boundary
        d_min = case.clearance
        phi_obs = np.where(d_obs < d_min + case.delta, (d_min + case.delta - d_obs) ** 2, 0.0)
        penalty = penalty + phi_obs.sum(axis=(1, 2))
    return penalty


def near_target_case(rng: np.random.Generator, check: str, w_p: float) -> Case:
    """The paper's 3x3 grid with targets about 1 m away, so J and w_p P are comparable."""
    start = np.array([[30.0 + 2.0 * i, 30.0 + 2.0 * j] for i in range(3) for j in range(3)])
    theta = rng.uniform(0, 2 * math.pi, 9)
    return Case(
        positions=start, targets=start + np.column_stack([np.cos(theta), np.sin(theta)]),
        speed_levels=PAPER_SPEEDS, tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, 60.0], [0.0, 60.0]]),
        centers=np.array([[36.5, 32.0], [31.0, 25.5]]), radii=np.array([2.5, 1.0]),
        velocities=np.array([[0.0, 0.0], [1.0, 0.5]]), clearance=np.array([1.0, 1.0]),
        check=check, levels=rng.integers(0, 4, (60, 9)),
        headings=rng.uniform(0.0, 2 * math.pi, (60, 9)), penalty_weight=w_p)


@pytest.mark.parametrize(("check", "w_p"), [("swept", 1.0), ("swept", 2.5), ("endpoint", 0.4)])
def test_log_fitness_is_log_of_exp_mean_distance_plus_weighted_penalty(rng, dense_min_distance,
                                                                       check, w_p):
    case = near_target_case(rng, check, w_p)
    ev = case.problem().evaluate(case.levels, case.headings)
    end = case.positions + displacement(case, case.levels, case.headings)
    mean_d = np.linalg.norm(case.targets - end, axis=-1).mean(axis=1)
    penalty = dense_penalty(case, case.levels, case.headings, dense_min_distance)
    assert np.all(penalty > 0.0)  # the grid spacing 2.0 < d_uav + delta: always penalised
    expected = np.log(np.exp(mean_d) + w_p * penalty)
    assert np.allclose(ev.mean_distance, mean_d, rtol=1e-12)
    assert np.allclose(ev.log_fitness, expected, rtol=0.0, atol=1e-5)
    # The penalty matters here: leaving it out would be far off.
    assert np.all(np.abs(ev.log_fitness - mean_d) > 1e-2)


def test_log_fitness_without_penalty_is_the_mean_distance(rng):
    case = near_target_case(rng, "swept", 1.0)
    zero_weight = dataclasses.replace(case, penalty_weight=0.0).problem()
    ev = zero_weight.evaluate(case.levels, case.headings)
    assert np.array_equal(ev.log_fitness, ev.mean_distance)
    # Far from everything, P = 0 and log f = mean d exactly, whatever w_p.
    lone = dataclasses.replace(case, positions=case.positions[:1] + 10.0,
                               targets=case.targets[:1] + 10.0, levels=case.levels[:, :1],
                               headings=case.headings[:, :1], penalty_weight=5.0)
    ev = lone.problem().evaluate(lone.levels, lone.headings)
    assert np.array_equal(ev.log_fitness, ev.mean_distance)


@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_log_fitness_stays_finite_when_exp_mean_distance_overflows(rng, offset):
    # Targets 1e4 m (and 1e6 m) away: exp(mean d) is far beyond float64, P > 0.
    start = np.array([[100.0 + 1.6 * i, 100.0 + 1.6 * j] for i in range(3) for j in range(3)])
    case = Case(
        positions=start, targets=start + offset, speed_levels=PAPER_SPEEDS, tau=0.2,
        d_uav=1.5, bounds=np.array([[0.0, 3.0 * offset], [0.0, 3.0 * offset]]),
        centers=np.array([[104.0, 97.0]]), radii=np.array([1.0]),
        velocities=np.zeros((1, 2)), clearance=np.array([1.0]), check="swept",
        levels=rng.integers(0, 4, (100, 9)), headings=rng.uniform(0, 2 * math.pi, (100, 9)))
    with np.errstate(over="raise", invalid="raise"):
        ev = case.problem().evaluate(case.levels, case.headings)
    assert np.all(ev.mean_distance > 709.0)
    assert np.all(np.isfinite(ev.log_fitness)) and np.all(np.isfinite(ev.violation))
    # log(exp(d) + w P) = d + log1p(w P exp(-d)) = d in float64 here.
    assert np.allclose(ev.log_fitness, ev.mean_distance, rtol=1e-15)
    # Ranking by log f is still ranking by distance.
    order = np.argsort(ev.log_fitness, kind="stable")
    assert np.all(np.diff(ev.mean_distance[order]) >= 0.0)


# ---------------------------------------------------------------- exact pair pruning


def brute_force_evaluate(case: Case, levels, headings) -> tuple[np.ndarray, np.ndarray]:
    """(log fitness, violation) over every UAV pair and UAV-obstacle pair, closed form."""
    disp = displacement(case, levels, headings)
    end = case.positions + disp
    mean_d = np.linalg.norm(case.targets - end, axis=-1).mean(axis=1)
    (x0, x1), (y0, y1) = case.bounds
    out = (np.clip(x0 - end[..., 0], 0, None) + np.clip(end[..., 0] - x1, 0, None)
           + np.clip(y0 - end[..., 1], 0, None) + np.clip(end[..., 1] - y1, 0, None))
    violation = out.sum(axis=1)

    def closest(r0, d):
        dd = np.sum(d * d, axis=-1)
        safe = np.where(dd > 0, dd, 1.0)
        s = np.where(dd > 0, np.clip(-np.sum(r0 * d, axis=-1) / safe, 0.0, 1.0), 0.0)
        return np.linalg.norm(r0 + s[..., None] * d, axis=-1), np.linalg.norm(r0 + d, axis=-1)

    n = len(case.positions)
    i, j = np.triu_indices(n, k=1)
    swept, at_end = closest(case.positions[i] - case.positions[j], disp[:, i] - disp[:, j])
    check = at_end if case.check == "endpoint" else swept
    violation = violation + np.clip(case.d_uav - check, 0, None).sum(axis=1)
    penalty = (np.clip(case.d_uav + case.delta - swept, 0, None) ** 2).sum(axis=1)
    if len(case.centers):
        u, o = np.meshgrid(np.arange(n), np.arange(len(case.centers)), indexing="ij")
        u, o = u.ravel(), o.ravel()
        swept, at_end = closest(case.positions[u] - case.centers[o],
                                disp[:, u] - case.velocities[o] * case.tau)
        check = at_end if case.check == "endpoint" else swept
        need = case.radii[o] + case.clearance[o]
        violation = violation + np.clip(need - check, 0, None).sum(axis=1)
        penalty = penalty + (np.clip(need + case.delta - swept, 0, None) ** 2).sum(axis=1)
    with np.errstate(divide="ignore"):
        log_f = np.logaddexp(mean_d, np.log(case.penalty_weight * penalty))
    return log_f, violation


def spread_case(rng: np.random.Generator, n: int, check: str) -> Case:
    """n UAVs scattered over a workspace: some pairs interact, most cannot this step."""
    size = 4.0 * math.sqrt(n)
    m = 6
    return Case(
        positions=rng.uniform(0.0, size, (n, 2)), targets=rng.uniform(0.0, size, (n, 2)),
        speed_levels=PAPER_SPEEDS, tau=0.2, d_uav=1.5,
        bounds=np.array([[0.0, size], [0.0, size]]),
        centers=rng.uniform(0.0, size, (m, 2)), radii=rng.uniform(0.2, 2.0, m),
        velocities=rng.normal(scale=1.0, size=(m, 2)), clearance=np.full(m, 1.0),
        check=check, levels=rng.integers(0, 4, (60, n)),
        headings=rng.uniform(0, 2 * math.pi, (60, n)))


@pytest.mark.parametrize("n", [12, 40, DENSE_PAIRS_UP_TO + 36])  # the last uses the k-d tree
@pytest.mark.parametrize("check", ["swept", "endpoint"])
def test_pruned_pair_lists_give_the_brute_force_all_pairs_evaluation(rng, n, check):
    case = spread_case(rng, n, check)
    problem = case.problem()
    assert 0 < len(problem.pair_i) < n * (n - 1) // 2  # pruning does prune
    assert 0 < len(problem.near_uav) < n * len(case.centers)
    ev = problem.evaluate(case.levels, case.headings)
    log_f, violation = brute_force_evaluate(case, case.levels, case.headings)
    assert np.allclose(ev.violation, violation, rtol=1e-12, atol=1e-12)
    assert np.allclose(ev.log_fitness, log_f, rtol=1e-12, atol=1e-12)
    assert np.any(violation > 0.0) and np.all(ev.log_fitness > ev.mean_distance)  # both bind
    # Same code, all pairs listed: the pruned pairs contribute exactly nothing.
    i, j = np.triu_indices(n, k=1)
    u, o = np.nonzero(np.ones((n, len(case.centers)), bool))
    full = dataclasses.replace(problem, pair_i=i, pair_j=j, near_uav=u, near_obstacle=o)
    ev_full = full.evaluate(case.levels, case.headings)
    assert np.allclose(ev.violation, ev_full.violation, rtol=1e-12, atol=1e-12)
    assert np.allclose(ev.log_fitness, ev_full.log_fitness, rtol=1e-12, atol=1e-12)


def test_pruning_keeps_pairs_that_can_just_reach_the_penalty_zone():
    # Two UAVs head-on at full speed, just inside the pruning radius d_uav + delta + 2 reach:
    # at the end of the step they are 1e-3 m inside d_uav + delta, so the pair must count.
    reach = 0.4
    gap = 1.5 + 1.0 + 2 * reach - 1e-3
    case = Case(
        positions=np.array([[10.0, 10.0], [10.0 + gap, 10.0]]),
        targets=np.array([[20.0, 10.0], [0.0, 10.0]]), speed_levels=PAPER_SPEEDS, tau=0.2,
        d_uav=1.5, bounds=np.array([[0.0, 30.0], [0.0, 30.0]]), centers=np.zeros((0, 2)),
        radii=np.zeros(0), velocities=np.zeros((0, 2)), clearance=np.zeros(0),
        check="swept", levels=np.array([[3, 3]]), headings=np.array([[0.0, math.pi]]))
    problem = case.problem()
    assert len(problem.pair_i) == 1
    ev = problem.evaluate(case.levels, case.headings)
    log_f, _ = brute_force_evaluate(case, case.levels, case.headings)
    assert ev.log_fitness[0] > ev.mean_distance[0]
    assert ev.log_fitness[0] == pytest.approx(log_f[0], rel=1e-12)


# ---------------------------------------------------------------- endpoint vs swept


def two_body_case(check: str, **changes) -> Case:
    base = Case(
        positions=np.array([[10.0, 10.0], [10.5, 10.0]]),
        targets=np.array([[20.0, 10.0], [0.0, 10.0]]), speed_levels=PAPER_SPEEDS, tau=0.2,
        d_uav=0.3, bounds=np.array([[0.0, 30.0], [0.0, 30.0]]), centers=np.zeros((0, 2)),
        radii=np.zeros(0), velocities=np.zeros((0, 2)), clearance=np.zeros(0), check=check,
        levels=np.array([[3, 3]]), headings=np.array([[0.0, math.pi]]))
    return dataclasses.replace(base, **changes)


def test_uavs_passing_through_each_other_are_feasible_at_endpoints_but_not_swept():
    # 0.5 m apart, each flies 0.4 m towards the other: they cross mid-step and end 0.3 m
    # apart, which is exactly d_uav.
    endpoint = two_body_case("endpoint").problem()
    swept = two_body_case("swept").problem()
    levels, headings = np.array([[3, 3]]), np.array([[0.0, math.pi]])
    assert endpoint.evaluate(levels, headings).violation[0] == 0.0
    assert swept.evaluate(levels, headings).violation[0] == pytest.approx(0.3, abs=1e-12)
    assert swept.collision_check is CollisionCheck.SWEPT


def test_uav_passing_through_an_obstacle_is_feasible_at_endpoints_but_not_swept():
    fast = np.array([0.0, 10.0])  # m/s: 5 m in one step of 0.5 s
    for centers, velocities, levels in (
            (np.array([[12.5, 20.0]]), np.zeros((1, 2)), np.array([[1]])),  # UAV moves
            (np.array([[7.0, 20.0]]), np.array([[12.0, 0.0]]), np.array([[0]]))):  # obstacle
        kw = dict(positions=np.array([[10.0, 20.0]]), targets=np.array([[20.0, 20.0]]),
                  speed_levels=fast, tau=0.5, d_uav=1.5, centers=centers,
                  radii=np.array([0.5]), velocities=velocities, clearance=np.array([1.0]),
                  levels=levels, headings=np.zeros((1, 1)))
        endpoint = two_body_case("endpoint", **kw).problem()
        swept = two_body_case("swept", **kw).problem()
        assert endpoint.evaluate(levels, np.zeros((1, 1))).violation[0] == 0.0
        assert swept.evaluate(levels, np.zeros((1, 1))).violation[0] == pytest.approx(1.5)


def test_workspace_violation_counts_how_far_end_points_leave_the_bounds():
    case = two_body_case("swept", positions=np.array([[0.1, 15.0], [29.8, 15.0]]), d_uav=1.5)
    problem = case.problem()
    ev = problem.evaluate(np.array([[3, 3], [3, 3], [0, 0]]),
                          np.array([[math.pi, 0.0], [0.0, math.pi], [0.0, 0.0]]))
    assert ev.violation[0] == pytest.approx(0.3 + 0.2)
    assert ev.violation[1] == 0.0 and ev.violation[2] == 0.0


@pytest.mark.parametrize("dimension", [2, 3])
def test_the_uav_to_obstacle_distances_are_np_linalg_norm_s_bit_for_bit(dimension: int):
    # `StepProblem.build` measures them by components (no (N, M, D) temporary); which
    # obstacles are near a UAV, and so the step's constraints, must not move by a bit
    from eospp.problem.step import _center_distances
    rng = np.random.default_rng(dimension)
    points, centers = rng.uniform(-300.0, 300.0, (400, dimension)), rng.normal(0.0, 90.0,
                                                                              (37, dimension))
    np.testing.assert_array_equal(
        _center_distances(points, centers),
        np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2))
