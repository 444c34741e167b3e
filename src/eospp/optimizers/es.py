"""The mixed-integer evolution strategy of paper §III-C and docs/model.md, The ES.

The optimizer holds configuration only; its state is an explicit, immutable value passed in
and returned (`ask(state, rng) -> offspring`, `tell(state, offspring, evaluation) -> state`),
so tests can inspect it and callers can drive the loop themselves. `minimize` runs the loop
under a `Budget` and returns an `OptimizeResult`.

In 3D (a problem whose `dimension` is 3) every UAV has a third, continuous gene, its
elevation φ: recombined and mutated as the heading is (discrete crossover from the same two
tournament winners, its own self-adapted step size under the same log-normal rule), then
reflected into [−π/2, π/2]. Its random draws come after a generation's 2D ones, in numpy;
a 2D problem draws exactly what it always did.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from eospp import kernels
from eospp.geometry.deb import deb_better
from eospp.geometry.heading import ELEVATION, TWO_PI, control_angles
from eospp.optimizers.budget import Budget, Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.params import param

MAX_ES_SIZE = 100_000  # mu, lambda, tournament size: beyond this one generation exhausts memory
DRAW_SECONDS_PER_GENE = 2e-7  # s, what `ask` is expected to cost per (offspring, UAV) before
# a generation has been timed: about 0.1 µs on an idle 2020s core, twice that for a margin


@dataclass(frozen=True)
class ESConfig:
    """Settings of the ES (paper Table I, docs/model.md, The ES)."""

    # the [planner] table's ES keys: default, range and description (eospp.planners.keys)
    mu: int = param(30, 1, MAX_ES_SIZE, "parents")
    lam: int = param(60, 1, MAX_ES_SIZE, "offspring (>= mu), 2 mu", key="lambda")
    tournament_size: int = param(6, 1, MAX_ES_SIZE, "tournament size")
    crossover_rate: float = param(1.0, 0.0, 1.0, "p_c")
    mutation_rate: float = param(1.0, 0.0, 1.0, "p_m")
    arithmetic_weight: float = param(0.2, 0.0, 1.0, "whole arithmetic crossover of the "
                                     "step sizes")
    sigma0: float = param(0.05 * TWO_PI, 0.0, None, "rad, initial heading step size",
                          low_open=True)
    zeta0: float = param(1.0, 0.0, None, "initial speed-level step size", low_open=True)
    sigma_max: float = math.pi  # rad, cap of the heading step size
    elevation_sigma0: float = 0.05 * math.pi  # rad, 3D: initial elevation step size (the
    # heading's share of its range π)
    elevation_sigma_max: float = 0.5 * math.pi  # rad, 3D: cap of the elevation step size

    def __post_init__(self) -> None:
        # The compiled operators index tournaments and parents without bounds checks, and
        # are compiled for int sizes and float rates: both are settled here.
        for name in ("mu", "lam", "tournament_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"ESConfig.{name}: must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("crossover_rate", "mutation_rate", "arithmetic_weight", "sigma0", "zeta0",
                     "sigma_max", "elevation_sigma0", "elevation_sigma_max"):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True, eq=False)
class Population:
    """P candidates for an N-UAV swarm: control genes and their step sizes."""

    levels: np.ndarray  # (P, N) int, speed level index
    headings: np.ndarray  # (P, N) float, rad in [0, 2π)
    zeta: np.ndarray  # (P, N) float, integer-mutation step size
    sigma: np.ndarray  # (P, N) float, rad, heading-mutation step size
    elevations: np.ndarray | None = None  # (P, N) float, rad in [−π/2, π/2], 3D only
    elevation_sigma: np.ndarray | None = None  # (P, N) float, rad, its step size, 3D only

    def __len__(self) -> int:
        return len(self.levels)

    def float_genes(self) -> tuple[np.ndarray, ...]:
        """The float genes in field order: headings, zeta, sigma, then (3D) elevations and
        elevation_sigma."""
        return tuple(g for g in (self.headings, self.zeta, self.sigma, self.elevations,
                                 self.elevation_sigma) if g is not None)

    def take(self, index: np.ndarray) -> Population:
        # ndarray.take is the same gather as fancy indexing, at a fraction of its call cost
        if self.elevations is None:
            return Population(self.levels.take(index, axis=0),
                              self.headings.take(index, axis=0),
                              self.zeta.take(index, axis=0), self.sigma.take(index, axis=0))
        assert self.elevation_sigma is not None
        return Population(self.levels.take(index, axis=0), self.headings.take(index, axis=0),
                          self.zeta.take(index, axis=0), self.sigma.take(index, axis=0),
                          self.elevations.take(index, axis=0),
                          self.elevation_sigma.take(index, axis=0))


class Scores(Protocol):
    """What `tell` needs from an evaluation (see `eospp.problem.Evaluation`)."""

    @property
    def log_fitness(self) -> np.ndarray: ...  # (P,) float

    @property
    def violation(self) -> np.ndarray: ...  # (P,) float, m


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
    best_elevations: np.ndarray | None = None  # (N,) float, rad, 3D only


def reflect_elevations(elevations: np.ndarray) -> np.ndarray:
    """Angles (rad, any shape) reflected into [−π/2, π/2] at both ends (π/2 + a → π/2 − a,
    period 2π)."""
    y = np.mod(np.asarray(elevations, dtype=float) + 0.5 * math.pi, TWO_PI)
    y = np.where(y > math.pi, TWO_PI - y, y)
    return np.clip(y - 0.5 * math.pi, -0.5 * math.pi, 0.5 * math.pi)


def deb_order(log_fitness: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Indices best first by Deb's rules (`eospp.geometry.deb`), from the compiled twin."""
    order = np.empty(len(log_fitness), dtype=np.intp)
    kernels.deb_order(np.ascontiguousarray(log_fitness, dtype=float),
                      np.ascontiguousarray(violation, dtype=float), order)
    return order


def reflect_levels(levels: np.ndarray, n_levels: int) -> np.ndarray:
    """Reflect integers into {0, …, n_levels - 1} at both ends (for 4: −1→1, 4→2, 6→0)."""
    levels = np.asarray(levels)
    if not np.issubdtype(levels.dtype, np.integer):
        raise ValueError(f"levels: must be integers, got dtype {levels.dtype}")
    table = _reflection_table(n_levels)
    return table[np.mod(levels, len(table))]


def _reflection_table(n_levels: int) -> np.ndarray:
    """Reflected level of each residue modulo 2 (n_levels − 1): 0, 1, …, top, top − 1, …, 1
    (a single level: [0])."""
    if n_levels < 1:
        raise ValueError(f"n_levels: must be >= 1, got {n_levels}")
    top = n_levels - 1
    if top == 0:
        return np.zeros(1, dtype=np.int64)
    k = np.arange(2 * top)
    return np.where(k > top, 2 * top - k, k)


def geometric_difference(zeta: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """MIES integer step G1 − G2 with mean |step| = zeta / n (Li et al. 2013).

    p = 1 − (ζ/n) / (1 + √(1 + (ζ/n)²)), G = ⌊ln(1−u) / ln(1−p)⌋ (docs/model.md, The ES), with p
    floored at 1e-12 (only ever active for ζ/n > 10¹², where the reflected step is uniform anyway),
    since p = 0 would make G infinite. zeta: (...) float, step sizes >= 1; returns an int
    array of the same shape. The same kernels as `MixedIntegerES.ask`.
    """
    shape = np.shape(zeta)
    zeta = np.ascontiguousarray(zeta, dtype=float).reshape(-1)
    u = rng.random((2, zeta.size))
    logs = np.empty((3, zeta.size))
    kernels.geometric_log_arguments(zeta, n, u, logs)
    steps = np.empty(zeta.size, dtype=np.int64)
    kernels.geometric_steps(logs, steps)
    return steps.reshape(shape)


class MixedIntegerES:
    """(mu, lambda) mixed-integer ES over (speed level, heading) per UAV."""

    def __init__(self, config: ESConfig | None = None, n_levels: int = 4):
        self.config = config or ESConfig()
        self.n_levels = n_levels
        self._reflect = _reflection_table(n_levels)
        kernels.warm_up()

    # -- population -------------------------------------------------------------------

    def initial_population(self, n_uav: int, rng: np.random.Generator,
                           size: int | None = None, dimension: int = 2) -> Population:
        """Uniform levels and headings (3D: and elevations, drawn after them), initial step
        sizes (docs/model.md, The ES)."""
        c = self.config
        size = c.mu if size is None else size
        levels = rng.integers(0, self.n_levels, size=(size, n_uav))
        headings, *elevations = [rng.uniform(a.low, a.high, size=(size, n_uav))
                                 for a in control_angles(dimension)]
        zeta, sigma = np.full((size, n_uav), c.zeta0), np.full((size, n_uav), c.sigma0)
        elevation_sigma = [np.full((size, n_uav), c.elevation_sigma0) for _ in elevations]
        return Population(levels, headings, zeta, sigma, *elevations, *elevation_sigma)

    def start(self, population: Population, scores: Scores) -> ESState:
        """State after evaluating the initial population."""
        order = deb_order(scores.log_fitness, scores.violation)
        top = order[: self.config.mu]
        # The kernels are compiled for int64 levels and float64 step sizes and headings: a
        # population handed in with other dtypes is converted once here.
        parents = Population(population.levels.take(top, axis=0).astype(np.int64, copy=False),
                             *(g.take(top, axis=0).astype(float, copy=False)
                               for g in population.float_genes()))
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
            best_elevations=(population.elevations[order[0]].copy()
                             if population.elevations is not None else None),
        )

    # -- one generation -----------------------------------------------------------------

    def draw(self, rng: np.random.Generator, mu: int, n: int
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A generation's random numbers, in the order the operators use them (four calls).

        Tournament entrants (2, λ, t) int; uniforms (2λ + 2λN,) for crossover per child,
        level and heading masks per gene, mutation per child; normals (2λ + 3λN,) for the
        heading step size (global, local), the heading, the level step size (global,
        local); and the work array (8, λ, N) of `kernels.select_and_recombine` with the
        geometric-difference uniforms already in rows U_G1, U_G2.
        """
        c = self.config
        lam, ln = c.lam, c.lam * n
        entrants = rng.integers(0, mu, size=(2, lam, c.tournament_size))
        u = rng.random(2 * lam + 2 * ln)
        z = rng.standard_normal(2 * lam + 3 * ln)
        work = np.empty((8, lam, n))
        rng.random(out=work[kernels.U_G1:])
        return entrants, u, z, work

    def ask(self, state: ESState, rng: np.random.Generator) -> Population:
        """Offspring: tournament selection, crossover, mutation (docs/model.md, The ES).

        Compiled kernels (`eospp.kernels`) apply the operators; numpy draws the random
        numbers and applies exp and log1p between kernels. The draws are four batched calls
        (integers, uniforms, normals, uniforms), which consume the generator's stream in
        exactly the order of one call per operator, so a seed gives the same offspring as
        the operator-by-operator code.
        """
        c = self.config
        parents = state.parents
        mu, n = parents.levels.shape
        lam, ln = c.lam, c.lam * n
        entrants, u, z, work = self.draw(rng, mu, n)
        levels = np.empty((lam, n), dtype=np.int64)
        kernels.select_and_recombine(
            entrants, u, z, parents.levels, parents.headings, parents.zeta, parents.sigma,
            c.arithmetic_weight, c.crossover_rate, 1.0 / math.sqrt(2.0 * n),
            1.0 / math.sqrt(2.0 * math.sqrt(n)), levels, work)
        new, logs = np.empty((3, lam, n)), np.empty((3, lam * n))
        kernels.mutate_real(work, n, c.sigma_max, new, logs)
        new_levels = np.empty((lam, n), dtype=np.int64)
        kernels.mutate_levels(levels, logs, self._reflect, new_levels)
        new_sigma, new_headings, new_zeta = new
        elevations = {} if parents.elevations is None else self._elevations(
            parents, entrants, u, rng)
        if c.mutation_rate >= 1.0:
            return Population(levels=new_levels, headings=new_headings, zeta=new_zeta,
                              sigma=new_sigma, **{k: v[0] for k, v in elevations.items()})
        mutate = (u[lam + 2 * ln:] < c.mutation_rate)[:, None]
        return Population(
            levels=np.where(mutate, new_levels, levels),
            headings=np.where(mutate, new_headings, work[kernels.HEADINGS]),
            zeta=np.where(mutate, new_zeta, work[kernels.ZETA]),
            sigma=np.where(mutate, new_sigma, work[kernels.SIGMA]),
            **{k: np.where(mutate, *v) for k, v in elevations.items()},
        )

    def _elevations(self, parents: Population, entrants: np.ndarray, u: np.ndarray,
                    rng: np.random.Generator) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The 3D gene of the offspring, as `ask` treats the heading: the same tournament
        winners and crossover decision per child, a fair coin per gene, the whole
        arithmetic crossover of the step size, then its log-normal self-adaptation
        (learning rates 1/√(2N), 1/√(2√N)) and a Gaussian step reflected into
        [−π/2, π/2] (compiled: `kernels.recombine_mutate_elevations`). Draws λN uniforms
        and λ + 2λN normals after the 2D ones. Returns
        {"elevations": (mutated, recombined), "elevation_sigma": (mutated, recombined)},
        each (λ, N)."""
        c = self.config
        assert parents.elevations is not None and parents.elevation_sigma is not None
        n = parents.levels.shape[1]
        lam = c.lam
        coin = rng.random((lam, n))
        z = rng.standard_normal(lam + 2 * lam * n)
        new, old = np.empty((2, lam, n)), np.empty((2, lam, n))
        kernels.recombine_mutate_elevations(
            entrants, u, coin, z, parents.elevations, parents.elevation_sigma,
            c.arithmetic_weight, c.crossover_rate, 1.0 / math.sqrt(2.0 * n),
            1.0 / math.sqrt(2.0 * math.sqrt(n)), c.elevation_sigma_max, new, old)
        new_phi, new_sigma = new
        phi, sigma = old
        return {"elevations": (new_phi, phi), "elevation_sigma": (new_sigma, sigma)}

    def tell(self, state: ESState, offspring: Population, scores: Scores) -> ESState:
        """Survival selection, then best-so-far and counters."""
        order = self._survivors(offspring, scores)
        f = scores.log_fitness[order]
        v = scores.violation[order]
        f0, v0 = float(f[0]), float(v[0])
        improved = deb_better((f0, v0), (state.best_log_fitness, state.best_violation))
        first = order[0]
        return ESState(
            parents=offspring.take(order),
            parent_log_fitness=f,
            parent_violation=v,
            best_levels=offspring.levels[first].copy() if improved else state.best_levels,
            best_headings=offspring.headings[first].copy() if improved
            else state.best_headings,
            best_log_fitness=f0 if improved else state.best_log_fitness,
            best_violation=v0 if improved else state.best_violation,
            generation=state.generation + 1,
            evaluations=state.evaluations + len(offspring.levels),
            best_elevations=None if offspring.elevations is None
            else offspring.elevations[first].copy() if improved else state.best_elevations,
        )

    def _survivors(self, offspring: Population, scores: Scores) -> np.ndarray:
        """(mu, lambda) survival: the mu best offspring by Deb's rules, best first."""
        return deb_order(scores.log_fitness, scores.violation)[: self.config.mu]

    # -- the loop ---------------------------------------------------------------------

    def minimize(self, problem: EvaluatesPopulations, budget: Budget,
                 rng: np.random.Generator, initial: Population | None = None,
                 deadline: Deadline | None = None) -> OptimizeResult:
        """Run generations until the budget is reached; return the best-so-far candidate.

        deadline: the step's deadline when a planner made it earlier (default: the
        budget's, starting now)."""
        deadline = deadline or budget.deadline()
        clock = deadline.clock
        t0 = clock()
        dimension = getattr(problem, "dimension", 2)  # a problem without one is 2D
        population = initial if initial is not None else self.initial_population(
            problem.size, rng, dimension=dimension)
        elevated = population.elevations is not None
        if elevated != (ELEVATION in control_angles(dimension)):  # validation: the genes
            # are the control's angles, as `initial_population` draws them
            raise ValueError(f"initial: a {dimension}D problem needs a population "
                             f"{'without' if elevated else 'with'} elevations")
        if budget.evaluations is not None and budget.evaluations < len(population):
            raise ValueError(f"Budget(evaluations={budget.evaluations}) is smaller than the "
                             f"initial population ({len(population)} candidates)")
        state = self.start(population, _evaluate(problem, population))
        now = clock()
        # The first generation's evaluation is expected to cost what the start did per
        # candidate, and its draw (ask) DRAW_SECONDS_PER_GENE a gene. A generation is not
        # started, nor its offspring evaluated once drawn, unless that still fits: a large
        # swarm's draw alone takes milliseconds. Only a time budget stops one half-way.
        evaluating = (now - t0) * self.config.lam / max(len(population), 1)
        last = evaluating + DRAW_SECONDS_PER_GENE * self.config.lam * problem.size
        stalled = 0  # generations in a row without a better best (`Budget.patience`)
        while (stop := budget.reached(deadline, state.generation, state.evaluations,
                                      self.config.lam, last, stalled)) is None:
            offspring = self.ask(state, rng)
            if deadline.remaining() <= evaluating:
                stop = "seconds"
                break
            asked = clock()
            before = (state.best_log_fitness, state.best_violation)
            state = self.tell(state, offspring, _evaluate(problem, offspring))
            better = deb_better((state.best_log_fitness, state.best_violation), before)
            stalled = 0 if better else stalled + 1
            evaluating = clock() - asked
            last, now = clock() - now, clock()
        return OptimizeResult(
            levels=state.best_levels,
            headings=state.best_headings,
            fun=state.best_log_fitness,
            violation=state.best_violation,
            nit=state.generation,
            nfev=state.evaluations,
            wall_time=clock() - t0,
            message=stop,
            state=state,
            elevations=state.best_elevations,
        )


def _evaluate(problem: EvaluatesPopulations, population: Population) -> Scores:
    """The problem's scores of a population (with its elevations in 3D)."""
    if population.elevations is None:
        return problem.evaluate(population.levels, population.headings)
    return problem.evaluate(population.levels, population.headings, population.elevations)


class EvaluatesPopulations(Protocol):
    """A problem the ES can minimise (see `eospp.problem.StepProblem`)."""

    @property
    def size(self) -> int: ...

    # (levels, headings) in 2D, (levels, headings, elevations) in 3D: a Callable, so that a
    # problem with an optional third argument and one with only two both fit.
    @property
    def evaluate(self) -> Callable[..., Scores]: ...
