"""Deb's feasibility rules (docs/model.md, The ES): the one ordering every optimiser and the
fallback use.

A candidate is feasible when its total violation is 0. Feasible candidates come first, by
fitness; infeasible ones follow, by violation, and equal violations are ordered by fitness.
That tie-break matters when a constraint is already violated at the start of a step (wind
pushed a UAV into a margin): every candidate then has at least that violation, and those
with exactly that much are ranked by fitness instead of arbitrarily, so the rest of the
swarm keeps being optimised. Remaining ties keep index order (a stable sort).

The compiled twin used inside the ES generation is `eospp.kernels.deb_order`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def deb_key(fitness: float, violation: float, *refinements: float) -> tuple[float, ...]:
    """Sort key of one candidate: smaller is better.

    refinements: extra measures that rank infeasible candidates before their violation, in
    order of priority (the fallback ranks by predicted collision first); feasible
    candidates ignore them.
    """
    if violation <= 0.0:
        return (0.0, *(0.0 for _ in refinements), fitness, fitness)
    return (1.0, *refinements, violation, fitness)


def deb_better(a: Sequence[float], b: Sequence[float]) -> bool:
    """Is candidate a = (fitness, violation, *refinements) strictly better than b?"""
    return deb_key(*a) < deb_key(*b)


def deb_order(fitness: np.ndarray, violation: np.ndarray,
              *refinements: np.ndarray) -> np.ndarray:
    """(P,) int: indices best first, by `deb_key` (stable)."""
    fitness = np.asarray(fitness, dtype=float)
    infeasible = np.asarray(violation, dtype=float) > 0.0
    keys = [fitness, np.where(infeasible, violation, fitness)]
    keys += [np.where(infeasible, r, 0.0) for r in reversed(refinements)]
    return np.lexsort((*keys, infeasible))


def deb_pick(score: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """(R,) int: per row of (R, C) scores and violations, the column best by `deb_key`."""
    violation = np.maximum(violation, 0.0)
    least = violation.min(axis=1, keepdims=True)
    return np.argmin(np.where(violation <= least, score, np.inf), axis=1)
