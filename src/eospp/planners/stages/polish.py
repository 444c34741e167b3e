"""The polish stage: one UAV at a time, the obvious control where the search left a worse one.

The joint ES mutates every UAV's genes at once; in a crowd of 25 within 20 generations its
best candidate leaves UAVs that have a free way below top speed, and UAVs on their targets
drifting a few centimetres (out of the arrival tolerance, so the swarm "arrives" only when
every one happens to be in at once). The polish is coordinate descent on the horizon's own
objective from the search's answer: each round scores, in one batch, the answer with one
UAV's control replaced by one of its alternatives (its own obvious candidate: top speed
along its guidance or the level that lands on its target; the cheap layer's), and takes the
best feasible one that lowers the objective, until none does, `rounds` are done or the
next round would end past the deadline (under a time budget the search stops `SHARE` of the
step early for it): a round is predicted to take its A N candidates at the search's rate
(its seconds per evaluation, the ES's overhead included) or what the last round took,
whichever is longer, so it does not overrun the step at any N.
What the hard constraints judge is unchanged: every candidate is scored by
the same `HorizonProblem.evaluate`, whose violation is the step problem's.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eospp.optimizers.budget import Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.problem.horizon import HorizonProblem

ROUNDS = 8  # rounds of one-UAV changes at most a step (each one batch of A N candidates)
SHARE = 0.2  # of the time left when the search starts: kept for the polish (time budgets)


def search_deadline(deadline: Deadline) -> Deadline:
    """The search's deadline: `deadline` less SHARE of what is left of it, which the
    polish then has (a counted budget: `deadline` itself)."""
    if deadline.end == math.inf:
        return deadline
    return Deadline(deadline.clock, deadline.end - SHARE * max(deadline.remaining(), 0.0))


def polish(horizon: HorizonProblem, result: OptimizeResult, levels: np.ndarray,
           headings: np.ndarray, deadline: Deadline, rounds: int = ROUNDS) -> OptimizeResult:
    """`result` (feasible: else returned as it is) with single-UAV changes to the
    alternatives `levels` (A, N) int, `headings` (A, N) rad taken while they lower the
    horizon's objective and keep it feasible (module docstring)."""
    if not result.feasible or deadline.passed():
        return result
    timed = deadline.end < math.inf
    per = result.wall_time / result.nfev if result.nfev else 0.0  # s a candidate
    last = 0.0  # s the last round took
    n = horizon.size
    best_l, best_h = result.levels.copy(), result.headings.copy()
    best = float(horizon.evaluate(best_l[None, :], best_h[None, :]).log_fitness[0])
    rows = np.arange(n)
    changed = 0
    for _ in range(rounds):
        if timed and deadline.remaining() < max(per * len(levels) * n, last):
            break  # the round would end past the deadline
        started = deadline.clock()
        # candidate (a, i): the current plan with UAV i on alternative a
        cand_l = np.repeat(best_l[None, :], len(levels) * n, axis=0)
        cand_h = np.repeat(best_h[None, :], len(levels) * n, axis=0)
        for a in range(len(levels)):
            block = slice(a * n, (a + 1) * n)
            cand_l[block][rows, rows] = levels[a]
            cand_h[block][rows, rows] = headings[a]
        same = (cand_l == best_l[None, :]).all(axis=1) & (cand_h == best_h[None, :]).all(axis=1)
        verdict = horizon.evaluate(cand_l, cand_h)
        score = np.where((verdict.violation <= 0.0) & ~same, verdict.log_fitness, np.inf)
        k = int(np.argmin(score))
        last = deadline.clock() - started
        if not score[k] < best - 1e-9:
            break
        best_l, best_h, best = cand_l[k], cand_h[k], float(score[k])
        changed += 1
    if not changed:
        return result
    return dataclasses.replace(result, levels=best_l, headings=best_h, fun=best,
                               message=f"{result.message}; polished {changed}")
