"""The fitness of paper §III-C.4 in the log domain (docs/model.md, The problem): the one home of the
formula.

f = J + w_p P with J = exp(mean_i d_i). exp(mean d) overflows float64 once mean d > 709 m,
so candidates are ranked by log f = log(exp(mean d) + w_p P), computed as
logaddexp(mean d, log(w_p P)) with log 0 = −inf: exactly monotone in f, never overflowing.
`Evaluation` holds a population's scores: that log fitness, the violation of the hard
constraints and the mean distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eospp import portable


def log_fitness(mean_distance: np.ndarray | float, weighted_penalty: np.ndarray | float,
                out: np.ndarray | None = None) -> np.ndarray:
    """log(exp(mean_distance) + weighted_penalty), elementwise.

    mean_distance: (P,) float, m; weighted_penalty: (P,) float, w_p P >= 0 (m²). `out` may
    be `weighted_penalty` itself (computed in place, as the ES's hot path does).
    """
    with np.errstate(divide="ignore"):
        logp = portable.log(weighted_penalty, out=out)
    return portable.logaddexp(mean_distance, logp, out=out if out is not None else logp)


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Scores of a population of P candidates."""

    log_fitness: np.ndarray  # (P,) float, log f = log(J + w_p P)
    violation: np.ndarray  # (P,) float, m, total amount by which hard constraints fail
    mean_distance: np.ndarray  # (P,) float, m, mean predicted distance to the targets

    @property
    def feasible(self) -> np.ndarray:
        """(P,) bool."""
        return self.violation <= 0.0
