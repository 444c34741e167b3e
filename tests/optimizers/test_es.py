"""The mixed-integer ES: mutation distributions, ranking, best-so-far, budgets, adaptation."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from scipy.stats import chisquare

from eospp.geometry.heading import TWO_PI
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.es import (
    ESConfig,
    MixedIntegerES,
    Population,
    deb_order,
    geometric_difference,
    reflect_levels,
)
from eospp.optimizers.result import OptimizeResult
from eospp.problem.step import Evaluation, StepProblem

# ---------------------------------------------------------------- helpers


def scores(log_fitness, violation) -> Evaluation:
    f = np.asarray(log_fitness, dtype=float)
    return Evaluation(log_fitness=f, violation=np.asarray(violation, dtype=float),
                      mean_distance=f)


def uniform_population(size: int, n: int, *, level: int = 0, heading: float = 0.5,
                       zeta: float = 1.0, sigma: float = 0.3) -> Population:
    return Population(levels=np.full((size, n), level), headings=np.full((size, n), heading),
                      zeta=np.full((size, n), zeta), sigma=np.full((size, n), sigma))


def deb_better_or_equal(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """(f, v) a is at least as good as b under Deb's rules."""
    (fa, va), (fb, vb) = a, b
    if (va <= 0.0) != (vb <= 0.0):
        return va <= 0.0
    return fa <= fb if va <= 0.0 else va <= vb


class FarHeading:
    """Minimise sum |heading - 3|, starting far below at 0.5 rad: a linear slope where
    bigger steps upwards always pay (wrapping below 0 lands farther away, 3.28 rad)."""

    def __init__(self, n: int):
        self.size = n

    def evaluate(self, levels: np.ndarray, headings: np.ndarray) -> Evaluation:
        return scores(np.abs(headings - 3.0).sum(axis=1), np.zeros(len(headings)))


class CountingClock:
    """A fake `time` module whose perf_counter advances 1 s at every problem evaluation."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


class ClockedProblem:
    def __init__(self, problem, clock: CountingClock):
        self.problem, self.clock = problem, clock
        self.size = problem.size

    def evaluate(self, levels, headings):
        self.clock.now += 1.0
        return self.problem.evaluate(levels, headings)


def precise_heading_problem(rng: np.random.Generator, n: int = 4) -> StepProblem:
    """UAVs far apart, each target exactly one full-speed step away in a random direction:
    the optimum is level 3 with the exact heading, so only small heading steps pay off."""
    pos = np.array([[10.0, 10.0], [30.0, 10.0], [10.0, 30.0], [30.0, 30.0]])[:n]
    theta = rng.uniform(0.0, TWO_PI, n)
    targets = pos + 0.4 * np.column_stack([np.cos(theta), np.sin(theta)])
    return StepProblem.build(pos, targets, speed_levels=np.array([0.0, 0.75, 1.5, 2.0]),
                             tau=0.2, d_uav=1.5, bounds=[[0.0, 60.0], [0.0, 60.0]])


# ---------------------------------------------------------------- integer mutation


def difference_pmf(k: np.ndarray, p: float) -> np.ndarray:
    return p * (1.0 - p) ** np.abs(k) / (2.0 - p)


def difference_p(zeta: float, n: int) -> float:
    s = zeta / n
    return 1.0 - s / (1.0 + math.sqrt(1.0 + s * s))


@pytest.mark.parametrize(("zeta", "n"), [(1.0, 9), (1.7, 1), (4.0, 2), (12.0, 3)])
def test_geometric_difference_follows_its_exact_distribution(rng, zeta, n):
    draws = 400_000
    z = geometric_difference(np.full(draws, zeta), n, rng)
    assert z.dtype.kind == "i" and z.shape == (draws,)
    p = difference_p(zeta, n)
    q = 1.0 - p
    tail = lambda k: q ** (k + 1) / (2.0 - p)  # noqa: E731  P(Z > k) = P(Z < -k)
    # Largest K whose bins and pooled tails all expect at least 5 counts.
    big_k = 0
    while draws * difference_pmf(big_k + 1, p) >= 5 and draws * tail(big_k + 1) >= 5:
        big_k += 1
    ks = np.arange(-big_k, big_k + 1)
    expected = np.concatenate([[tail(big_k)], difference_pmf(ks, p), [tail(big_k)]]) * draws
    observed = np.concatenate([[np.sum(z < -big_k)],
                               [np.sum(z == k) for k in ks],
                               [np.sum(z > big_k)]])
    assert expected.sum() == pytest.approx(draws)
    assert expected.min() >= 5 and len(ks) >= 3
    assert chisquare(observed, expected).pvalue > 1e-3


@pytest.mark.parametrize(("zeta", "n"), [(1.0, 9), (1.0, 1), (3.0, 2), (20.0, 4)])
def test_geometric_difference_mean_absolute_step_is_zeta_over_n(rng, zeta, n):
    z = np.abs(geometric_difference(np.full(1_000_000, zeta), n, rng))
    se = z.std() / math.sqrt(len(z))
    assert se < 0.005 * zeta / n  # the tolerance below is tight
    assert abs(z.mean() - zeta / n) < 5.0 * se


def test_geometric_difference_uses_each_elements_own_step_size(rng):
    zeta = np.empty((2, 300_000))
    zeta[0], zeta[1] = 1.0, 6.0
    z = np.abs(geometric_difference(zeta, 2, rng))
    assert z.shape == zeta.shape
    assert z[0].mean() == pytest.approx(0.5, rel=0.02)
    assert z[1].mean() == pytest.approx(3.0, rel=0.02)


def test_geometric_difference_is_symmetric(rng):
    z = geometric_difference(np.full(500_000, 2.0), 1, rng)
    assert abs(z.mean()) < 5.0 * z.std() / math.sqrt(len(z))


# ---------------------------------------------------------------- reflection


def test_reflect_levels_reflects_at_both_ends_exactly():
    got = reflect_levels(np.array([-1, 4, 5, 6, 0, 1, 2, 3, -2, -3, 7]), 4)
    assert got.tolist() == [1, 2, 1, 0, 0, 1, 2, 3, 2, 3, 1]


def test_reflect_levels_stays_in_range_and_is_a_fold():
    k = np.arange(-10_000, 10_001)
    r = reflect_levels(k, 4)
    assert r.dtype.kind == "i"
    assert set(np.unique(r).tolist()) == {0, 1, 2, 3}
    assert np.array_equal(r, reflect_levels(-k, 4))  # mirror at 0
    assert np.array_equal(r, reflect_levels(6 - k, 4))  # mirror at 3
    assert np.array_equal(r[(k >= 0) & (k <= 3)], [0, 1, 2, 3])  # identity inside


def test_reflect_levels_for_other_level_counts():
    assert reflect_levels(np.array([-1, 2, 3, 4]), 2).tolist() == [1, 0, 1, 0]
    assert reflect_levels(np.array([-5, 0, 9]), 1).tolist() == [0, 0, 0]


# ---------------------------------------------------------------- ask


def test_ask_keeps_headings_in_half_open_circle_and_step_sizes_bounded(rng):
    es = MixedIntegerES(ESConfig(mu=8, lam=64))
    n = 8
    headings = np.array([TWO_PI - 1e-17, np.nextafter(TWO_PI, 0.0), -1e-17, -0.0, 0.0,
                         math.pi, 1e-300, TWO_PI])  # 2π - 1e-17 == 2π in float64
    sigmas = np.array([1e-300, 1e-300, 1e-300, 1e-300, 3.0, 1e6, 1e300, 1e200])
    pop = Population(levels=np.tile(np.arange(n) % 4, (8, 1)),
                     headings=np.tile(headings, (8, 1)),
                     zeta=np.tile(np.array([1.0, 0.01, 50.0, 1.0, 1.0, 1e6, 1.0, 1.0]), (8, 1)),
                     sigma=np.tile(sigmas, (8, 1)))
    state = es.start(pop, scores(np.arange(8.0), np.zeros(8)))
    for _ in range(200):
        child = es.ask(state, rng)
        assert np.all(child.headings >= 0.0) and np.all(child.headings < TWO_PI)
        assert np.all(child.sigma <= math.pi) and np.all(child.sigma > 0.0)
        assert np.all(child.zeta >= 1.0) and np.all(np.isfinite(child.zeta))
        assert np.all((child.levels >= 0) & (child.levels <= 3))
        assert child.levels.dtype.kind == "i"


def test_ask_from_initial_population_keeps_every_invariant(paper_problem, rng):
    es = MixedIntegerES()
    pop = es.initial_population(paper_problem.size, rng)
    state = es.start(pop, paper_problem.evaluate(pop.levels, pop.headings))
    for _ in range(30):
        child = es.ask(state, rng)
        assert len(child) == es.config.lam
        assert np.all((child.headings >= 0.0) & (child.headings < TWO_PI))
        assert np.all(child.sigma <= math.pi) and np.all(child.zeta >= 1.0)
        state = es.tell(state, child, paper_problem.evaluate(child.levels, child.headings))


def test_ask_without_mutation_recombines_parent_genes(rng):
    es = MixedIntegerES(ESConfig(mu=5, lam=40, mutation_rate=0.0))
    n = 3
    pop = Population(levels=rng.integers(0, 4, (5, n)), headings=rng.uniform(0, TWO_PI, (5, n)),
                     zeta=rng.uniform(1, 5, (5, n)), sigma=rng.uniform(0.1, 1, (5, n)))
    state = es.start(pop, scores(np.arange(5.0), np.zeros(5)))
    child = es.ask(state, rng)
    p = state.parents
    for c in range(len(child)):
        for k in range(n):
            assert child.headings[c, k] in p.headings[:, k]
            assert child.levels[c, k] in p.levels[:, k]
        # Whole arithmetic crossover: one pair (a, b) of parents gives s' = 0.8 s_a + 0.2 s_b.
        mix = 0.8 * p.sigma[:, None, :] + 0.2 * p.sigma[None, :, :]
        hit = np.all(np.isclose(mix, child.sigma[c], rtol=1e-12), axis=2)
        assert hit.any()


# ---------------------------------------------------------------- ranking


def test_deb_order_puts_feasible_by_fitness_first_then_infeasible_by_violation():
    f = np.array([5.0, 1.0, 0.5, 3.0, -np.inf, 2.0, 9.0])
    v = np.array([0.0, 0.2, 0.0, 0.0, 0.7, 0.1, 0.05])
    assert deb_order(f, v).tolist() == [2, 3, 0, 6, 5, 1, 4]


def test_deb_order_on_random_scores_is_a_sorted_permutation(rng):
    f = rng.normal(size=500)
    v = np.where(rng.random(500) < 0.5, 0.0, rng.exponential(size=500))
    order = deb_order(f, v)
    assert sorted(order.tolist()) == list(range(500))
    feasible = v[order] <= 0.0
    n_feasible = int(feasible.sum())
    assert feasible[:n_feasible].all() and not feasible[n_feasible:].any()
    assert np.all(np.diff(f[order][:n_feasible]) >= 0.0)
    assert np.all(np.diff(v[order][n_feasible:]) >= 0.0)


def test_tell_keeps_the_mu_best_offspring_sorted(rng):
    es = MixedIntegerES(ESConfig(mu=4, lam=10))
    pop = uniform_population(4, 2)
    state = es.start(pop, scores(np.zeros(4), np.zeros(4)))
    offspring = es.ask(state, rng)
    f = np.array([3.0, 1.0, 2.0, 0.0, 5.0, 4.0, 7.0, 6.0, 8.0, 9.0])
    v = np.array([0.0, 0.0, 0.3, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    state = es.tell(state, offspring, scores(f, v))
    assert state.parent_log_fitness.tolist() == [1.0, 3.0, 4.0, 5.0]
    assert np.array_equal(state.parents.headings, offspring.headings[[1, 0, 5, 4]])


# ---------------------------------------------------------------- best-so-far


def test_best_so_far_is_the_deb_best_of_everything_seen_and_never_worsens(paper_scenario, rng):
    # A crowded grid (spacing 1.55 > d_uav = 1.5) below an obstacle: every random candidate
    # of the initial population is infeasible, so the best-so-far crosses to feasible.
    lim = paper_scenario.limits
    start = np.array([[30.0 + 1.55 * i, 30.0 + 1.55 * j] for i in range(3) for j in range(3)])
    targets = start + np.array([0.0, 10.0])
    problem = StepProblem.build(start, targets, speed_levels=np.asarray(lim.speed_levels),
                                tau=lim.tau, d_uav=lim.d_uav, bounds=[[0.0, 60.0]] * 2,
                                obstacle_centers=[[31.55, 36.7]], obstacle_radii=[2.0])
    es = MixedIntegerES()
    pop = es.initial_population(problem.size, rng)
    ev = problem.evaluate(pop.levels, pop.headings)
    state = es.start(pop, ev)
    assert np.all(ev.violation > 0.0)
    seen_f, seen_v = list(ev.log_fitness), list(ev.violation)
    previous = (state.best_log_fitness, state.best_violation)
    crossed = False
    for _ in range(40):
        offspring = es.ask(state, rng)
        ev = problem.evaluate(offspring.levels, offspring.headings)
        state = es.tell(state, offspring, ev)
        seen_f.extend(ev.log_fitness)
        seen_v.extend(ev.violation)
        current = (state.best_log_fitness, state.best_violation)
        assert deb_better_or_equal(current, previous)
        crossed |= previous[1] > 0.0 and current[1] <= 0.0
        previous = current
        best = deb_order(np.array(seen_f), np.array(seen_v))[0]
        assert (state.best_log_fitness, state.best_violation) == (seen_f[best], seen_v[best])
        again = problem.evaluate(state.best_levels[None], state.best_headings[None])
        assert again.log_fitness[0] == state.best_log_fitness
        assert again.violation[0] == state.best_violation
    assert crossed, "the case should start infeasible and become feasible"
    assert state.evaluations == 30 + 40 * 60 and state.generation == 40


def test_minimize_returns_the_best_so_far_not_the_last_generation(paper_problem, rng):
    result = MixedIntegerES().minimize(paper_problem, Budget(generations=15), rng)
    state = result.state
    assert np.array_equal(result.levels, state.best_levels)
    assert result.fun == state.best_log_fitness
    assert deb_better_or_equal((result.fun, result.violation),
                               (state.parent_log_fitness[0], state.parent_violation[0]))
    assert result.feasible and result.success


# ---------------------------------------------------------------- reproducibility and budgets


def assert_identical_results(a: OptimizeResult, b: OptimizeResult) -> None:
    assert np.array_equal(a.levels, b.levels)
    assert np.array_equal(a.headings, b.headings)
    assert (a.fun, a.violation, a.nit, a.nfev, a.message) == (
        b.fun, b.violation, b.nit, b.nfev, b.message)
    for name in ("levels", "headings", "zeta", "sigma"):
        assert np.array_equal(getattr(a.state.parents, name), getattr(b.state.parents, name))
    assert np.array_equal(a.state.parent_log_fitness, b.state.parent_log_fitness)


def test_same_seed_and_counted_budget_give_bit_identical_results(paper_problem):
    es = MixedIntegerES()
    a = es.minimize(paper_problem, Budget(generations=12), np.random.default_rng(7))
    b = MixedIntegerES().minimize(paper_problem, Budget(generations=12),
                                  np.random.default_rng(7))
    assert_identical_results(a, b)
    c = es.minimize(paper_problem, Budget(evaluations=500), np.random.default_rng(7))
    d = es.minimize(paper_problem, Budget(evaluations=500), np.random.default_rng(7))
    assert_identical_results(c, d)
    other = es.minimize(paper_problem, Budget(generations=12), np.random.default_rng(8))
    assert not np.array_equal(a.headings, other.headings)


def test_generation_budget_stops_after_exactly_that_many_generations(paper_problem, rng):
    result = MixedIntegerES().minimize(paper_problem, Budget(generations=7), rng)
    assert result.message == "generations"
    assert result.nit == 7 and result.nfev == 30 + 7 * 60


def test_zero_generations_evaluates_only_the_initial_population(paper_problem, rng):
    result = MixedIntegerES().minimize(paper_problem, Budget(generations=0), rng)
    assert (result.nit, result.nfev, result.message) == (0, 30, "generations")


@pytest.mark.parametrize("cap", [30, 89, 90, 91, 500, 1000])
def test_evaluation_budget_never_exceeds_the_cap(paper_problem, rng, cap):
    result = MixedIntegerES().minimize(paper_problem, Budget(evaluations=cap), rng)
    assert result.message == "evaluations"
    assert result.nfev <= cap < result.nfev + 60  # one more generation would exceed it
    assert result.nfev == 30 + 60 * result.nit


def test_evaluation_budget_below_the_initial_population_is_not_exceeded(paper_problem, rng):
    # An evaluation budget the initial population alone would exceed is refused up front.
    with pytest.raises(ValueError, match="initial population"):
        MixedIntegerES().minimize(paper_problem, Budget(evaluations=10), rng)


def test_budget_stops_for_the_first_limit_reached(paper_problem, rng):
    es = MixedIntegerES()
    by_gen = es.minimize(paper_problem, Budget(generations=3, evaluations=10_000), rng)
    assert by_gen.message == "generations" and by_gen.nit == 3
    by_eval = es.minimize(paper_problem, Budget(generations=100, evaluations=200), rng)
    assert by_eval.message == "evaluations" and by_eval.nfev <= 200
    by_time = es.minimize(paper_problem, Budget(seconds=0.0, generations=100), rng)
    assert by_time.message == "seconds" and by_time.nit == 0


def test_seconds_budget_keeps_the_deadline_measured_with_perf_counter(
        paper_problem, rng, monkeypatch):
    clock = CountingClock()  # each evaluation of a population "takes" one second
    monkeypatch.setattr("eospp.optimizers.budget.time",
                        types.SimpleNamespace(perf_counter=clock.perf_counter))
    result = MixedIntegerES().minimize(ClockedProblem(paper_problem, clock),
                                       Budget(seconds=3.5), rng)
    # Initial population done at t = 1, generations end at t = 2, 3; a third would end at
    # t = 4, past the deadline, so it is not started.
    assert result.message == "seconds"
    assert result.wall_time <= 3.5 < result.wall_time + 1.0
    assert result.nit == 2 and result.nfev == 30 + 2 * 60


def _at(now: float, end: float = math.inf) -> Deadline:
    """A deadline ending at `end` whose clock always reads `now`."""
    return Deadline(lambda: now, end)


def test_budget_reached_names_the_limit():
    assert Budget(generations=5).reached(_at(0.0), 5, 0, 60) == "generations"
    assert Budget(generations=5).reached(_at(1e9), 4, 10**9, 60) is None
    assert Budget(evaluations=150).reached(_at(0.0), 2, 90, 60) is None  # 150 is allowed
    assert Budget(evaluations=150).reached(_at(0.0), 2, 91, 60) == "evaluations"
    assert Budget(seconds=0.2).reached(_at(0.25, 0.2), 0, 0, 60) == "seconds"
    assert Budget(seconds=0.2).reached(_at(0.1, 0.2), 0, 0, 60) is None
    assert Budget(seconds=0.2).reached(_at(0.1, 0.2), 0, 0, 60, next_seconds=0.1) == "seconds"


def test_budget_requires_a_limit():
    with pytest.raises(ValueError, match="Budget"):
        Budget()


# ---------------------------------------------------------------- self-adaptation


def geometric_mean_sigma(state) -> float:
    return float(np.exp(np.log(state.parents.sigma).mean()))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_heading_step_size_shrinks_when_precision_pays(seed):
    rng = np.random.default_rng(seed)
    problem = precise_heading_problem(rng)
    es = MixedIntegerES()
    pop = es.initial_population(problem.size, rng)
    state = es.start(pop, problem.evaluate(pop.levels, pop.headings))
    for _ in range(60):
        child = es.ask(state, rng)
        state = es.tell(state, child, problem.evaluate(child.levels, child.headings))
    assert geometric_mean_sigma(state) < es.config.sigma0 / 10.0
    assert state.best_log_fitness < 0.01  # mean distance to the targets below 1 cm
    assert np.all(state.best_levels == 3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_heading_step_size_grows_when_big_moves_pay(seed):
    rng = np.random.default_rng(seed)
    es = MixedIntegerES(ESConfig(sigma0=1e-3))
    problem = FarHeading(4)
    pop = uniform_population(30, 4, heading=0.5, sigma=1e-3)
    state = es.start(pop, problem.evaluate(pop.levels, pop.headings))
    for _ in range(10):
        child = es.ask(state, rng)
        state = es.tell(state, child, problem.evaluate(child.levels, child.headings))
    assert geometric_mean_sigma(state) > 5e-3
    assert state.parents.headings.mean() > 0.6  # climbed the slope


# ---------------------------------------------------------------- 3D: the elevation gene


def step_problem_3d(n: int = 8) -> StepProblem:
    """N UAVs on a horizontal line, each target 6 m above and 2 m ahead."""
    start = np.column_stack([np.arange(n) * 2.0 + 2.0, np.full(n, 5.0), np.full(n, 3.0)])
    return StepProblem.build(start, start + np.array([2.0, 0.0, 6.0]),
                             speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2,
                             d_uav=1.5, bounds=[[0.0, 2.0 * n + 4.0], [0.0, 10.0],
                                                [0.0, 12.0]])


def test_reflect_elevations_folds_into_the_closed_half_circle():
    from eospp.optimizers.es import reflect_elevations

    x = np.array([0.0, 0.3, math.pi / 2 + 0.2, -math.pi / 2 - 0.2, math.pi, 2 * math.pi + 0.1,
                  -7.0])
    want = [0.0, 0.3, math.pi / 2 - 0.2, -math.pi / 2 + 0.2, 0.0, 0.1, -7.0 + 2 * math.pi]
    np.testing.assert_allclose(reflect_elevations(x), want, atol=1e-12)
    y = reflect_elevations(np.random.default_rng(1).normal(0.0, 10.0, 10_000))
    assert y.min() >= -math.pi / 2 and y.max() <= math.pi / 2


def test_ask_in_3d_keeps_elevations_in_range_with_their_own_step_sizes(rng):
    es = MixedIntegerES(ESConfig(elevation_sigma0=0.4))
    pop = es.initial_population(5, rng, dimension=3)
    state = es.start(pop, scores(rng.random(30), np.zeros(30)))
    for _ in range(20):
        child = es.ask(state, rng)
        assert child.elevations.shape == child.elevation_sigma.shape == (60, 5)
        assert np.abs(child.elevations).max() <= math.pi / 2
        assert child.elevation_sigma.min() > 0.0
        assert child.elevation_sigma.max() <= math.pi / 2
        state = es.tell(state, child, scores(rng.random(60), np.zeros(60)))
    assert state.best_elevations.shape == (5,)
    # its own step size: it starts at 0.4 while the heading's starts at 0.05 · 2π
    assert abs(float(np.median(np.log(child.elevation_sigma))) - math.log(0.4)) < 1.5


def test_ask_in_3d_without_mutation_recombines_parent_elevations(rng):
    es = MixedIntegerES(ESConfig(mutation_rate=0.0))
    pop = es.initial_population(4, rng, dimension=3)
    state = es.start(pop, scores(rng.random(30), np.zeros(30)))
    child = es.ask(state, rng)
    parent_genes = state.parents.elevations
    for i in range(4):
        assert np.isin(child.elevations[:, i], parent_genes[:, i]).all()


def test_2d_draws_are_unchanged_by_the_elevation_gene(paper_problem):
    """2D: the same draws as before 3D existed (the golden tests hold it end to end); the
    generator's state after a 2D generation is the 2D draws' alone."""
    es = MixedIntegerES()
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    es.minimize(paper_problem, Budget(generations=3), a)
    pop = es.initial_population(paper_problem.size, b)
    state = es.start(pop, paper_problem.evaluate(pop.levels, pop.headings))
    for _ in range(3):
        state = es.tell(state, child := es.ask(state, b),
                        paper_problem.evaluate(child.levels, child.headings))
        assert child.elevations is None
    assert a.random() == b.random()


def test_minimize_in_3d_climbs_towards_the_targets(rng):
    pb = step_problem_3d()
    result = MixedIntegerES().minimize(pb, Budget(generations=40), rng)
    assert result.elevations is not None and result.feasible
    # the best move for a target 6 m up and 2 m ahead is steeply up at the top speed
    moved = pb.commanded_velocities(result.levels[None], result.headings[None],
                                    result.elevations[None])[0] * pb.tau
    assert np.median(moved[:, 2]) > 0.25
    e = pb.evaluate(result.levels[None], result.headings[None], result.elevations[None])
    assert e.mean_distance[0] < np.hypot(2.0, 6.0) - 0.3  # a top-speed step is 0.4 m


def test_minimize_refuses_a_2d_population_for_a_3d_problem(rng):
    es = MixedIntegerES()
    with pytest.raises(ValueError, match="elevations"):
        es.minimize(step_problem_3d(), Budget(generations=1), rng,
                    initial=es.initial_population(8, rng))


def test_a_population_whose_angle_genes_are_not_the_problems_control_is_refused(rng):
    # the genes are the control's angles: heading, and in 3D elevation (`control_angles`)
    es = MixedIntegerES(n_levels=4)
    flat = precise_heading_problem(rng, n=2)
    solid = StepProblem.build(np.array([[10.0, 10.0, 5.0], [30.0, 10.0, 5.0]]),
                              np.array([[10.0, 12.0, 6.0], [30.0, 12.0, 6.0]]),
                              speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2, d_uav=1.5,
                              bounds=[[0.0, 60.0], [0.0, 60.0], [0.0, 20.0]])
    with pytest.raises(ValueError, match="a 2D problem needs a population without elevations"):
        es.minimize(flat, Budget(generations=1), rng,
                    initial=es.initial_population(2, rng, dimension=3))
    with pytest.raises(ValueError, match="a 3D problem needs a population with elevations"):
        es.minimize(solid, Budget(generations=1), rng,
                    initial=es.initial_population(2, rng, dimension=2))
    assert es.minimize(solid, Budget(generations=1), rng).elevations is not None
