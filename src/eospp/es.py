"""The mixed-integer evolution strategy of paper §III-C and SPEC §2.

The optimizer holds configuration only; its state is an explicit, immutable value passed in
and returned (`ask(state, rng) -> offspring`, `tell(state, offspring, evaluation) -> state`),
so tests can inspect it and callers can drive the loop themselves. `minimize` runs the loop
under a `Budget` and returns an `ESResult`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ESConfig:
    """Settings of the ES (paper Table I, SPEC §2)."""

    mu: int = 30  # parents
    lam: int = 60  # offspring, 2 mu
    tournament_size: int = 6
    crossover_rate: float = 1.0  # p_c
    mutation_rate: float = 1.0  # p_m
    arithmetic_weight: float = 0.2  # whole arithmetic crossover of the step sizes
    sigma0: float = 0.05 * TWO_PI  # rad, initial heading step size
    zeta0: float = 1.0  # initial speed-level step size
    sigma_max: float = math.pi  # rad, cap of the heading step size


@dataclass(frozen=True)
class Budget:
    """When to stop: whichever limit is reached first; at least one must be set."""

    seconds: float | None = None  # wall clock, time.perf_counter
    generations: int | None = None
    evaluations: int | None = None

    def __post_init__(self) -> None:
        if self.seconds is None and self.generations is None and self.evaluations is None:
            raise ValueError("Budget needs seconds, generations or evaluations")

    def reached(self, elapsed: float, generations: int, evaluations: int,
                next_cost: int, next_seconds: float = 0.0) -> str | None:
        """The name of the limit that stops a run before its next generation, or None.

        next_cost: evaluations the next generation needs; next_seconds: how long it is
        expected to take. A generation that would end past the deadline is not started,
        so a wall-clock budget is kept rather than overrun by up to one generation.
        """
        if self.generations is not None and generations >= self.generations:
            return "generations"
        if self.evaluations is not None and evaluations + next_cost > self.evaluations:
            return "evaluations"
        if self.seconds is not None and elapsed + next_seconds >= self.seconds:
            return "seconds"
        return None


@dataclass(frozen=True, eq=False)
class Population:
    """P candidates for an N-UAV swarm: control genes and their step sizes."""

    levels: np.ndarray  # (P, N) int, speed level index
    headings: np.ndarray  # (P, N) float, rad in [0, 2π)
    zeta: np.ndarray  # (P, N) float, integer-mutation step size
    sigma: np.ndarray  # (P, N) float, rad, heading-mutation step size

    def __len__(self) -> int:
        return len(self.levels)

    def take(self, index: np.ndarray) -> Population:
        return Population(self.levels[index], self.headings[index], self.zeta[index],
                          self.sigma[index])


class Scores(Protocol):
    """What `tell` needs from an evaluation (see `eospp.problem.Evaluation`)."""

    log_fitness: np.ndarray
    violation: np.ndarray


@dataclass(frozen=True, eq=False)
class ESState:
    """Everything the ES carries between generations."""

    parents: Population  # sorted best first (Deb's rules)
    parent_log_fitness: np.ndarray  # (mu,)
    parent_violation: np.ndarray  # (mu,)
    best_levels: np.ndarray  # (N,) int, best-so-far candidate
    best_headings: np.ndarray  # (N,) float
    best_log_fitness: float
    best_violation: float
    generation: int = 0
    evaluations: int = 0


@dataclass(frozen=True, eq=False)
class ESResult:
    """Outcome of one optimisation (field names after scipy.optimize.OptimizeResult)."""

    levels: np.ndarray  # (N,) int, best-so-far speed levels
    headings: np.ndarray  # (N,) float, rad
    fun: float  # log fitness of the best-so-far candidate
    violation: float  # m, its total constraint violation (0 when feasible)
    nit: int  # generations
    nfev: int  # candidate evaluations, initial population included
    wall_time: float  # s
    message: str  # which budget limit stopped it
    state: ESState  # final state, for inspection or warm starts

    @property
    def feasible(self) -> bool:
        return self.violation <= 0.0

    success = feasible


def deb_order(log_fitness: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Indices best first: feasible by fitness ascending, then infeasible by violation.

    Equal violations are ordered by fitness. That matters when a constraint is already
    violated at the start of the step (wind pushed a UAV into a clearance margin): every
    candidate then has at least that violation, and those with exactly that much are ranked
    by fitness instead of arbitrarily, so the rest of the swarm keeps being optimised.
    """
    return np.lexsort((log_fitness, np.maximum(violation, 0.0)))


def _better(f_a: float, v_a: float, f_b: float, v_b: float) -> bool:
    """Deb's rules, ties in violation broken by fitness (as `deb_order`): is a better?"""
    return (max(v_a, 0.0), f_a) < (max(v_b, 0.0), f_b)


def reflect_levels(levels: np.ndarray, n_levels: int) -> np.ndarray:
    """Reflect integers into {0, …, n_levels - 1} at both ends (for 4: −1→1, 4→2, 6→0)."""
    top = n_levels - 1
    if top == 0:
        return np.zeros_like(levels)
    k = np.mod(levels, 2 * top)
    return np.where(k > top, 2 * top - k, k)


def geometric_difference(zeta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """MIES integer step G1 − G2 with mean |step| = zeta / n (Li et al. 2013).

    zeta: (...) float, step sizes >= 1; returns an int array of the same shape.
    """
    s = zeta / n
    p = 1.0 - s / (1.0 + np.sqrt(1.0 + s * s))
    log_q = np.log1p(-p)
    g1 = np.floor(np.log1p(-rng.random(zeta.shape)) / log_q)
    g2 = np.floor(np.log1p(-rng.random(zeta.shape)) / log_q)
    return (g1 - g2).astype(np.int64)


class MixedIntegerES:
    """(mu, lambda) mixed-integer ES over (speed level, heading) per UAV."""

    def __init__(self, config: ESConfig | None = None, n_levels: int = 4):
        self.config = config or ESConfig()
        self.n_levels = n_levels

    # -- population -------------------------------------------------------------------

    def initial_population(self, n_uav: int, rng: np.random.Generator,
                           size: int | None = None) -> Population:
        """Uniform levels and headings, initial step sizes (SPEC §2)."""
        c = self.config
        size = c.mu if size is None else size
        return Population(
            levels=rng.integers(0, self.n_levels, size=(size, n_uav)),
            headings=rng.uniform(0.0, TWO_PI, size=(size, n_uav)),
            zeta=np.full((size, n_uav), c.zeta0),
            sigma=np.full((size, n_uav), c.sigma0),
        )

    def start(self, population: Population, scores: Scores) -> ESState:
        """State after evaluating the initial population."""
        order = deb_order(scores.log_fitness, scores.violation)
        parents = population.take(order[: self.config.mu])
        f = scores.log_fitness[order]
        v = scores.violation[order]
        return ESState(
            parents=parents,
            parent_log_fitness=f[: self.config.mu],
            parent_violation=v[: self.config.mu],
            best_levels=population.levels[order[0]].copy(),
            best_headings=population.headings[order[0]].copy(),
            best_log_fitness=float(f[0]),
            best_violation=float(v[0]),
            generation=0,
            evaluations=len(population),
        )

    # -- one generation -----------------------------------------------------------------

    def ask(self, state: ESState, rng: np.random.Generator) -> Population:
        """Offspring: tournament selection, crossover, mutation."""
        c = self.config
        parents = state.parents
        mu, n = parents.levels.shape
        lam = c.lam
        # Parents are sorted best first, so a tournament's winner is its smallest index.
        winners = rng.integers(0, mu, size=(2, lam, c.tournament_size)).min(axis=2)
        a, b = parents.take(winners[0]), parents.take(winners[1])

        cross = (rng.random(lam) < c.crossover_rate)[:, None]
        take_a_level = ~cross | (rng.random((lam, n)) < 0.5)
        take_a_heading = ~cross | (rng.random((lam, n)) < 0.5)
        w = np.where(cross, c.arithmetic_weight, 0.0)
        levels = np.where(take_a_level, a.levels, b.levels)
        headings = np.where(take_a_heading, a.headings, b.headings)
        zeta = (1.0 - w) * a.zeta + w * b.zeta
        sigma = (1.0 - w) * a.sigma + w * b.sigma

        mutate = (rng.random(lam) < c.mutation_rate)[:, None]
        gamma = 1.0 / math.sqrt(2.0 * n)
        gamma_local = 1.0 / math.sqrt(2.0 * math.sqrt(n))
        # Real part: self-adapted Gaussian step on the heading, wrapped into [0, 2π).
        new_sigma = np.minimum(
            sigma * np.exp(gamma * rng.standard_normal((lam, 1))
                           + gamma_local * rng.standard_normal((lam, n))), c.sigma_max)
        new_headings = np.mod(headings + new_sigma * rng.standard_normal((lam, n)), TWO_PI)
        new_headings = np.where(new_headings >= TWO_PI, 0.0, new_headings)
        # Integer part: self-adapted geometric difference on the speed level, reflected.
        new_zeta = np.maximum(
            zeta * np.exp(gamma * rng.standard_normal((lam, 1))
                          + gamma_local * rng.standard_normal((lam, n))), 1.0)
        new_levels = reflect_levels(levels + geometric_difference(new_zeta, n, rng),
                                    self.n_levels)
        return Population(
            levels=np.where(mutate, new_levels, levels),
            headings=np.where(mutate, new_headings, headings),
            zeta=np.where(mutate, new_zeta, zeta),
            sigma=np.where(mutate, new_sigma, sigma),
        )

    def tell(self, state: ESState, offspring: Population, scores: Scores) -> ESState:
        """Survival selection, then best-so-far and counters."""
        order = self._survivors(offspring, scores)
        f = scores.log_fitness[order]
        v = scores.violation[order]
        best = state
        improved = _better(float(f[0]), float(v[0]), state.best_log_fitness,
                           state.best_violation)
        return ESState(
            parents=offspring.take(order),
            parent_log_fitness=f,
            parent_violation=v,
            best_levels=offspring.levels[order[0]].copy() if improved else best.best_levels,
            best_headings=offspring.headings[order[0]].copy() if improved
            else best.best_headings,
            best_log_fitness=float(f[0]) if improved else best.best_log_fitness,
            best_violation=float(v[0]) if improved else best.best_violation,
            generation=state.generation + 1,
            evaluations=state.evaluations + len(offspring),
        )

    def _survivors(self, offspring: Population, scores: Scores) -> np.ndarray:
        """(mu, lambda) survival: the mu best offspring by Deb's rules, best first."""
        return deb_order(scores.log_fitness, scores.violation)[: self.config.mu]

    # -- the loop ---------------------------------------------------------------------

    def minimize(self, problem: EvaluatesPopulations, budget: Budget,
                 rng: np.random.Generator, initial: Population | None = None) -> ESResult:
        """Run generations until the budget is reached; return the best-so-far candidate."""
        t0 = time.perf_counter()
        population = initial if initial is not None else self.initial_population(
            problem.size, rng)
        state = self.start(population, problem.evaluate(population.levels,
                                                          population.headings))
        now = time.perf_counter()
        last = now - t0  # the first generation is expected to cost what the start did
        while (stop := budget.reached(now - t0, state.generation, state.evaluations,
                                      self.config.lam, last)) is None:
            offspring = self.ask(state, rng)
            state = self.tell(state, offspring,
                              problem.evaluate(offspring.levels, offspring.headings))
            last, now = time.perf_counter() - now, time.perf_counter()
        return ESResult(
            levels=state.best_levels,
            headings=state.best_headings,
            fun=state.best_log_fitness,
            violation=state.best_violation,
            nit=state.generation,
            nfev=state.evaluations,
            wall_time=time.perf_counter() - t0,
            message=stop,
            state=state,
        )


class EvaluatesPopulations(Protocol):
    """A problem the ES can minimise (see `eospp.problem.StepProblem`)."""

    @property
    def size(self) -> int: ...

    def evaluate(self, levels: np.ndarray, headings: np.ndarray) -> Scores: ...
