"""The compiled kernels compute exactly what the numpy formulation they replaced computed.

The oracles below are that numpy formulation (the ES operators of SPEC §2 and the step
fitness of SPEC §1 as they were written before eospp.kernels), kept here only as references.
tests/test_golden.py pins three short closed-loop runs; these cover what those runs do not
reach: crossover and mutation rates below 1, k-d tree pair lists, the end-point check,
moving obstacles, UAVs at the workspace boundary, long rows in the pairwise sum.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eospp import kernels, portable
from eospp.geometry.deb import deb_order as reference_deb_order
from eospp.geometry.heading import wrap_heading
from eospp.optimizers.es import ESConfig, ESState, MixedIntegerES, Population, deb_order
from eospp.problem.step import StepProblem

TWO_PI = 2.0 * math.pi
TINY = np.finfo(float).tiny


# ----------------------------------------------------------------------------- oracles


def _wrap(x: np.ndarray) -> np.ndarray:
    x = np.fmod(x, TWO_PI)
    x = np.where(x < 0.0, x + TWO_PI, x)
    return np.where(x >= TWO_PI, 0.0, x)


def reference_ask(es: MixedIntegerES, parents: Population, rng: np.random.Generator
                  ) -> Population:
    """SPEC §2 offspring, one numpy operation at a time."""
    c = es.config
    mu, n = parents.levels.shape
    lam, ln = c.lam, c.lam * n
    winners = rng.integers(0, mu, size=(2, lam, c.tournament_size)).min(axis=2)
    u = rng.random(2 * lam + 2 * ln)
    take_a = u[lam:lam + 2 * ln].reshape(2, lam, n) < 0.5
    lv, hd = parents.levels.take(winners, axis=0), parents.headings.take(winners, axis=0)
    ze, sg = parents.zeta.take(winners, axis=0), parents.sigma.take(winners, axis=0)
    cross = (u[:lam] < c.crossover_rate)[:, None] | (c.crossover_rate >= 1.0)
    w = np.where(cross, c.arithmetic_weight, 0.0)
    levels = np.where(~cross | take_a[0], lv[0], lv[1])
    headings = np.where(~cross | take_a[1], hd[0], hd[1])
    zeta = (1.0 - w) * ze[0] + w * ze[1]
    sigma = (1.0 - w) * sg[0] + w * sg[1]
    z = rng.standard_normal(2 * lam + 3 * ln)
    gamma, gamma_local = 1.0 / math.sqrt(2.0 * n), 1.0 / math.sqrt(2.0 * math.sqrt(n))
    t = gamma_local * z[lam:lam + ln].reshape(lam, n)
    t += gamma * z[:lam, None]
    new_sigma = np.minimum(portable.exp(t) * sigma, c.sigma_max)
    new_headings = _wrap(headings + new_sigma * z[lam + ln:lam + 2 * ln].reshape(lam, n))
    t = gamma_local * z[2 * lam + 2 * ln:].reshape(lam, n)
    t += gamma * z[lam + 2 * ln:2 * lam + 2 * ln, None]
    new_zeta = np.maximum(portable.exp(t) * zeta, 1.0)
    s = new_zeta / n
    log_q = portable.log1p(np.minimum(s / (1.0 + np.sqrt(1.0 + s * s)) - 1.0, -1e-12))
    g = np.floor(portable.log1p(-rng.random((2, lam, n))) / log_q)
    step = (g[0] - g[1]).astype(np.int64) + levels
    new_levels = es._reflect[np.mod(step, len(es._reflect))]
    mutate = (u[lam + 2 * ln:] < c.mutation_rate)[:, None] | (c.mutation_rate >= 1.0)
    return Population(levels=np.where(mutate, new_levels, levels),
                      headings=np.where(mutate, new_headings, headings),
                      zeta=np.where(mutate, new_zeta, zeta),
                      sigma=np.where(mutate, new_sigma, sigma))


def reference_terms(pb: StepProblem, levels: np.ndarray, headings: np.ndarray):
    """SPEC §1 mean distance, violation and penalty over (P, K) numpy arrays: all pair
    terms in one (2, P, K) array, summed per kind (UAV pairs, then obstacles)."""
    p, n = levels.shape
    step = (pb.speed_levels * pb.tau)[levels]
    dx, dy = portable.cos(headings) * step, portable.sin(headings) * step
    px, py = pb.positions[:, 0] + dx, pb.positions[:, 1] + dy
    ex, ey = pb.targets[:, 0] - px, pb.targets[:, 1] - py
    mean_d = np.sqrt(ex * ex + ey * ey).sum(axis=1) / n
    (x0, x1), (y0, y1) = pb.bounds
    violation = (np.maximum(x0 - px, 0.0) + np.maximum(px - x1, 0.0)
                 + np.maximum(y0 - py, 0.0) + np.maximum(py - y1, 0.0)).sum(axis=1)
    i, j, u, o = pb.pair_i, pb.pair_j, pb.near_uav, pb.near_obstacle
    kp = len(i)
    if kp + len(u) == 0:
        return mean_d, violation, None
    shift = pb.obstacle_velocities[o] * pb.tau
    r = np.concatenate([pb.positions[i] - pb.positions[j],
                        pb.positions[u] - pb.obstacle_centers[o]])
    rdx = np.concatenate([dx[:, i] - dx[:, j], dx[:, u] - shift[:, 0]], axis=1)
    rdy = np.concatenate([dy[:, i] - dy[:, j], dy[:, u] - shift[:, 1]], axis=1)
    need = np.concatenate([np.full(kp, pb.d_uav),
                           pb.obstacle_radii[o] + pb.obstacle_clearance[o]])
    rx, ry = r[:, 0], r[:, 1]
    s = np.clip(-(rx * rdx + ry * rdy) / np.maximum(rdx * rdx + rdy * rdy, TINY), 0.0, 1.0)
    swept = np.sqrt((rx + s * rdx) ** 2 + (ry + s * rdy) ** 2)
    check = np.hypot(rx + rdx, ry + rdy) if pb.collision_check == "endpoint" else swept
    terms = np.ascontiguousarray(np.stack([np.maximum(need - check, 0.0),  # rows summed
                                           np.maximum((need + pb.delta) - swept, 0.0) ** 2]))
    penalty = np.zeros(p)
    for part in (slice(0, kp), slice(kp, None)):
        if terms[:, :, part].shape[2]:
            v, pen = terms[:, :, part].sum(axis=2)
            violation, penalty = violation + v, penalty + pen
    return mean_d, violation, penalty


# ------------------------------------------------------------------------------- tests


@pytest.mark.parametrize("n", [*range(0, 40), 127, 128, 129, 255, 256, 257, 1000, 4099])
def test_pairwise_sum_equals_numpys_row_sum_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(n)
    rows = rng.standard_normal((5, n)) * rng.uniform(1e-3, 1e3, size=(5, n))
    expected = rows.sum(axis=1)
    got = [kernels.pairwise_sum(np.ascontiguousarray(r), 0, n) for r in rows]
    assert np.array_equal(got, expected)
    if n > 3:  # an offset row inside a longer buffer, as the kernels use it
        flat = rows.reshape(-1)
        assert kernels.pairwise_sum(flat, 3, n - 3) == flat[3:n].sum()


def test_wrap_angle_equals_numpys_float_mod_including_edges() -> None:
    x = np.concatenate([np.random.default_rng(0).uniform(-40.0, 40.0, 20_000), np.array([
        TWO_PI, -TWO_PI, 2 * TWO_PI, -2 * TWO_PI, np.nextafter(TWO_PI, 0.0),
        np.nextafter(-TWO_PI, 0.0), np.nextafter(2 * TWO_PI, 0.0), -1e-17, -0.0, 0.0,
        1e300, -1e300])])
    got = np.array([kernels.wrap_angle(v) for v in x])
    assert np.array_equal(got, _wrap(x))
    assert np.array_equal(got, wrap_heading(x))  # the twin equals the one definition
    assert np.array_equal(np.signbit(got), np.signbit(_wrap(x)))
    assert np.all((got >= 0.0) & (got < TWO_PI))


@pytest.mark.parametrize("config", [
    ESConfig(),
    ESConfig(mu=7, lam=13, tournament_size=3, crossover_rate=0.6, mutation_rate=0.4),
    ESConfig(mu=5, lam=10, tournament_size=1, crossover_rate=0.0, mutation_rate=0.0),
    ESConfig(mu=12, lam=5, tournament_size=20),
], ids=["paper", "partial-rates", "no-variation", "lambda-below-mu"])
@pytest.mark.parametrize("n_levels", [1, 2, 4, 7])
@pytest.mark.parametrize("n, wide", [(11, False), (1, True)], ids=["N11", "N1-wide"])
def test_ask_equals_the_numpy_operators_bit_for_bit(config: ESConfig, n_levels: int, n: int,
                                                    wide: bool) -> None:
    # wide: headings far outside (−4π, 4π) (the fmod path of the wrap) and step sizes up to
    # 1e160, where the geometric parameter p is floored at 1e-12.
    es = MixedIntegerES(config, n_levels=n_levels)
    setup = np.random.default_rng(1)
    parents = Population(levels=setup.integers(0, n_levels, (config.mu, n)),
                         headings=setup.uniform(-1.0, 7.0, (config.mu, n)) * (50.0 if wide
                                                                             else 1.0),
                         zeta=10.0 ** setup.uniform(0.0, 160.0 if wide else 1.6,
                                                    (config.mu, n)),
                         sigma=setup.uniform(1e-4, 4.0, (config.mu, n)))
    state = ESState(parents=parents, parent_log_fitness=np.zeros(config.mu),
                    parent_violation=np.zeros(config.mu), best_levels=parents.levels[0],
                    best_headings=parents.headings[0], best_log_fitness=0.0,
                    best_violation=0.0)
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(5):
        got, want = es.ask(state, a), reference_ask(es, parents, b)
        for field in ("levels", "headings", "zeta", "sigma"):
            assert np.array_equal(getattr(got, field), getattr(want, field)), field
    assert a.bit_generator.state == b.bit_generator.state


def _problem(n: int, m: int, check: str, seed: int, moving: bool) -> StepProblem:
    rng = np.random.default_rng(seed)
    side = 2.2 * math.sqrt(n)
    pos = rng.uniform(0.0, side, (n, 2))
    return StepProblem.build(
        pos, pos + rng.uniform(-5.0, 5.0, (n, 2)), speed_levels=np.array([0.0, 0.7, 1.4, 2.0]),
        tau=0.2 * 5, d_uav=1.0, bounds=np.array([[0.5, side - 0.5], [0.5, side - 0.5]]),
        obstacle_centers=rng.uniform(0.0, side, (m, 2)), obstacle_radii=rng.uniform(0.2, 1.5, m),
        obstacle_velocities=rng.uniform(-0.8, 0.8, (m, 2)) * moving,
        obstacle_clearance=rng.uniform(0.5, 1.5, m), collision_check=check,
        penalty_weight=rng.uniform(0.5, 3.0), delta=1.0)


@pytest.mark.parametrize("n, m", [(1, 0), (2, 1), (9, 1), (30, 5), (70, 4), (300, 12)])
@pytest.mark.parametrize("check", ["swept", "endpoint"])
@pytest.mark.parametrize("moving", [False, True])
def test_step_terms_equal_the_numpy_formulation_bit_for_bit(n, m, check, moving) -> None:
    pb = _problem(n, m, check, seed=n + m, moving=moving)
    rng = np.random.default_rng(3)
    levels = rng.integers(0, 4, (23, n))
    headings = rng.uniform(0.0, TWO_PI, (23, n))
    mean_d, violation, penalty = pb.terms(levels, headings)
    r_mean, r_violation, r_penalty = reference_terms(pb, levels, headings)
    assert np.array_equal(mean_d, r_mean)
    assert np.array_equal(violation, r_violation)
    if penalty is None:
        assert len(pb.pair_i) + len(pb.near_uav) == 0
    else:
        assert np.array_equal(penalty, r_penalty)
    assert violation.max() > 0.0 or n < 9  # the cases reach the constraints they test


def test_deb_order_is_numpys_stable_lexsort() -> None:
    rng = np.random.default_rng(5)
    specials = np.array([np.inf, -np.inf, np.nan, -0.0])
    for trial in range(50):
        f = rng.integers(0, 4, 40).astype(float)  # many ties
        v = np.where(rng.random(40) < 0.5, 0.0, rng.integers(0, 3, 40) * 0.5)
        if trial % 2:  # non-finite fitness and violations sort where numpy puts them
            f[rng.integers(0, 40, 4)] = specials
            v[rng.integers(0, 40, 2)] = specials[[0, 3]]
        want = (np.argsort(f, kind="stable") if not (v > 0).any()
                else np.lexsort((f, np.maximum(v, 0.0))))
        assert np.array_equal(deb_order(f, v), want)
        if trial % 2 == 0:  # the compiled twin equals the one definition (finite scores)
            assert np.array_equal(deb_order(f, v), reference_deb_order(f, v))
    for n in (*range(0, 18), 31, 32, 33, 63, 64, 65, 129):  # every shape of the merge passes
        f = rng.integers(0, 3, n).astype(float)
        f[rng.random(n) < 0.2] = np.nan
        v = np.where(rng.random(n) < 0.5, 0.0, rng.integers(-1, 3, n) * 0.5)
        v[rng.random(n) < 0.1] = np.nan
        for vv in (np.zeros(n), v):
            want = (np.argsort(f, kind="stable") if not (vv > 0).any()
                    else np.lexsort((f, np.maximum(vv, 0.0))))
            assert np.array_equal(deb_order(f, vv), want), (n, f, vv)


KERNELS = ("select_and_recombine", "mutate_real", "mutate_levels", "deb_order", "step_terms")


def test_closed_loop_runs_use_one_compiled_specialisation_per_kernel() -> None:
    # A second signature would mean some caller passes another dtype or layout, and the
    # kernel would compile anew (seconds) in the middle of a flight.
    import dataclasses

    from eospp.optimizers.budget import Budget
    from eospp.scenario import builtin_scenario
    from eospp.world.loop import run

    for name, preset, steps in (("obstacle-blocking", "paper", 40), ("wind", "paper", 10),
                                ("scale-100", "fast", 3), ("crossing", "paper", 10)):
        sc = builtin_scenario(name).with_planner(preset=preset)
        sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))
        run(sc, "eospp", seed=1, budget=Budget(generations=3))
    for name in KERNELS:
        assert len(getattr(kernels, name).signatures) == 1, (name, getattr(
            kernels, name).signatures)


def test_the_kernels_refuse_what_would_read_past_their_arrays() -> None:
    # numba does not check bounds; where numpy's indexing raised, these must raise too.
    pb = _problem(9, 1, "swept", seed=3, moving=False)
    levels, headings = np.zeros((4, 9), dtype=np.int64), np.zeros((4, 9))
    with pytest.raises(IndexError, match="speed level"):
        pb.evaluate(np.full((4, 9), 4), headings)  # 4 levels: 0..3
    with pytest.raises(IndexError, match="speed level"):
        pb.evaluate(np.full((4, 9), -1), headings)
    with pytest.raises(ValueError, match="N UAVs"):
        pb.evaluate(levels[:, :5], headings[:, :5])
    with pytest.raises(ValueError, match="N UAVs"):
        pb.evaluate(levels, headings[:, :5])
    for bad in ({"tournament_size": 0}, {"mu": 0}, {"lam": -1}, {"mu": 2.5}):
        with pytest.raises(ValueError, match="ESConfig"):
            ESConfig(**bad)
    with pytest.raises(ValueError, match="n_levels"):
        MixedIntegerES(n_levels=0)


def test_compiled_cylinder_distances_equal_the_geometry(rng):
    """`kernels.cylinder_min_distances` is `min_distance_to_cylinder`, number for number,
    on motions past the side, over and under the caps, from inside and along the axis."""
    from eospp.geometry.distance import min_distance_to_cylinder

    k, p = 200, 7
    start = np.column_stack([rng.uniform(-4, 4, k), rng.uniform(-4, 4, k),
                             rng.uniform(-3, 8, k)])
    start[:10, :2] = 0.0  # on the axis
    moves = rng.normal(0.0, 2.0, (p, k, 3))
    moves[:, 10:20, :2] = 0.0  # straight up or down
    radius, bottom = rng.uniform(0.2, 2.0, k), rng.uniform(-1.0, 1.0, k)
    top = bottom + rng.uniform(0.0, 5.0, k)
    out = np.empty((p, k))
    kernels.cylinder_min_distances(start, moves, radius, bottom, top, out)
    want = min_distance_to_cylinder(start[None], moves, radius, bottom, top)
    np.testing.assert_array_equal(out, want)


def test_compiled_3d_step_terms_equal_numpy(rng):
    """`kernels.step_terms_3d` against the same terms written in numpy (min_distance_nd)."""
    from eospp.geometry.distance import endpoint_distance, min_distance_nd
    from eospp.problem.step import StepProblem

    pos = np.column_stack([rng.uniform(1, 7, 15), rng.uniform(1, 7, 15), rng.uniform(0.3, 3, 15)])
    levels = np.array([0.0, 0.75, 1.5, 2.0])
    for check in ("swept", "endpoint"):
        pb = StepProblem.build(pos, pos + rng.normal(0, 3, (15, 3)), speed_levels=levels,
                               tau=0.2, d_uav=1.5, bounds=[[0, 8], [0, 8], [0, 4]],
                               obstacle_centers=[[3, 3, 2]], obstacle_radii=[0.8],
                               obstacle_velocities=[[0.5, 0, -0.5]], collision_check=check,
                               max_vertical_speed=0.8)
        lv = rng.integers(0, 4, (30, 15))
        hd, el = rng.uniform(0, 6.3, (30, 15)), rng.uniform(-1.6, 1.6, (30, 15))
        mean_d, violation, penalty = pb.terms(lv, hd, el)
        moved = pb.tau * pb.commanded_velocities(lv, hd, el)
        end = pos + moved
        np.testing.assert_allclose(mean_d, np.linalg.norm(pb.targets - end, axis=-1).mean(-1),
                                   rtol=1e-14, atol=1e-14)
        i, j, u, o = pb.pair_i, pb.pair_j, pb.near_uav, pb.near_obstacle
        start = np.vstack([pos[i] - pos[j], pos[u] - pb.obstacle_centers[o]])
        rel = np.concatenate([moved[:, i] - moved[:, j],
                              moved[:, u] - pb.obstacle_velocities[o] * pb.tau], axis=1)
        need = np.concatenate([np.full(len(i), 1.5), pb.obstacle_radii[o] + 1.0])
        swept = min_distance_nd(start, rel)
        hard = endpoint_distance(start, rel) if check == "endpoint" else swept
        outside = (np.maximum(pb.bounds[:, 0] - end, 0) + np.maximum(end - pb.bounds[:, 1], 0))
        want_v = outside.sum(axis=(1, 2)) + np.maximum(need - hard, 0).sum(-1)
        want_p = (np.maximum(need + 1.0 - swept, 0) ** 2).sum(-1)
        np.testing.assert_allclose(violation, want_v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(penalty, want_p, rtol=1e-12, atol=1e-12)
        assert (violation > 0).any()


def test_compiled_elevation_gene_equals_its_numpy_formulation(rng):
    """`kernels.recombine_mutate_elevations` against the numpy formulation of the 3D gene
    (tournament winners, crossover, log-normal step size, reflection into [−π/2, π/2])."""
    from eospp.optimizers.es import reflect_elevations

    mu, lam, n, t = 30, 60, 9, 6
    entrants = rng.integers(0, mu, size=(2, lam, t))
    u, coin = rng.random(lam), rng.random((lam, n))
    z = rng.standard_normal(lam + 2 * lam * n)
    phi_p = rng.uniform(-np.pi / 2, np.pi / 2, (mu, n))
    sig_p = rng.uniform(0.01, 1.0, (mu, n))
    gamma, gamma_local = 1 / math.sqrt(2 * n), 1 / math.sqrt(2 * math.sqrt(n))
    for rate in (1.0, 0.5):
        new, old = np.empty((2, lam, n)), np.empty((2, lam, n))
        kernels.recombine_mutate_elevations(entrants, u, coin, z, phi_p, sig_p, 0.2, rate,
                                            gamma, gamma_local, np.pi / 2, new, old)
        a, b = entrants[0].min(axis=-1), entrants[1].min(axis=-1)
        keep_a = ~((rate >= 1.0) | (u < rate))[:, None]
        phi = np.where(keep_a | (coin < 0.5), phi_p[a], phi_p[b])
        w = np.where(keep_a, 0.0, 0.2)
        sigma = (1 - w) * sig_p[a] + w * sig_p[b]
        s = np.minimum(np.exp(gamma_local * z[lam:lam + lam * n].reshape(lam, n)
                              + gamma * z[:lam, None]) * sigma, np.pi / 2)
        np.testing.assert_array_equal(old[0], phi)
        np.testing.assert_allclose(old[1], sigma, rtol=1e-15)
        np.testing.assert_allclose(new[1], s, rtol=1e-14)
        np.testing.assert_allclose(
            new[0], reflect_elevations(phi + s * z[lam + lam * n:].reshape(lam, n)),
            rtol=0, atol=1e-12)
