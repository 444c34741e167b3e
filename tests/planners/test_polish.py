"""The polish stage: one UAV at a time, the obvious control where the search left a worse
one, on the horizon's own objective and hard constraints."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eospp.optimizers.budget import Deadline
from eospp.optimizers.result import OptimizeResult
from eospp.planners.stages.polish import SHARE, polish, search_deadline
from eospp.problem.horizon import Guide, HorizonProblem
from eospp.problem.step import StepProblem


def horizon(positions: np.ndarray, targets: np.ndarray) -> HorizonProblem:
    pb = StepProblem.build(positions, targets, speed_levels=np.array([0.0, 0.75, 1.5, 2.0]),
                           tau=0.2, d_uav=1.5, bounds=np.array([[0.0, 40.0], [0.0, 40.0]]))
    return HorizonProblem(pb, Guide.straight(pb.targets), steps=3)


def answer(levels, headings, hp: HorizonProblem) -> OptimizeResult:
    levels, headings = np.asarray(levels), np.asarray(headings, dtype=float)
    e = hp.evaluate(levels[None, :], headings[None, :])
    return OptimizeResult(levels, headings, float(e.log_fitness[0]), float(e.violation[0]),
                          20, 1200, 0.0, "generations")


def test_a_free_uav_left_slow_by_the_search_flies_at_top_speed_after_the_polish():
    # two UAVs far apart, each flying east to its target; the search left UAV 1 at level 1
    hp = horizon(np.array([[5.0, 10.0], [5.0, 30.0]]), np.array([[35.0, 10.0], [35.0, 30.0]]))
    found = answer([3, 1], [0.0, 0.0], hp)
    out = polish(hp, found, np.array([[3, 3]]), np.array([[0.0, 0.0]]), Deadline.never())
    np.testing.assert_array_equal(out.levels, [3, 3])
    assert out.feasible and out.fun < found.fun and "polished 1" in out.message


def test_the_polish_takes_no_change_that_breaks_the_separation():
    # UAV 1 hovers 1.6 m ahead of UAV 0, both headed east: UAV 0 at top speed would close
    # to within d_uav, so it keeps the search's hover although that ranks worse
    hp = horizon(np.array([[10.0, 10.0], [11.6, 10.0]]), np.array([[30.0, 10.0], [11.6, 10.0]]))
    found = answer([0, 0], [0.0, 0.0], hp)
    assert found.feasible
    out = polish(hp, found, np.array([[3, 0]]), np.array([[0.0, 0.0]]), Deadline.never())
    assert out is found


def test_an_infeasible_answer_or_a_passed_deadline_is_returned_as_it_is():
    hp = horizon(np.array([[10.0, 10.0], [11.0, 10.0]]), np.array([[30.0, 10.0], [31.0, 10.0]]))
    found = answer([3, 0], [0.0, 0.0], hp)  # UAV 0 flies into UAV 1
    assert not found.feasible
    assert polish(hp, found, np.array([[0, 0]]), np.array([[0.0, 0.0]]),
                  Deadline.never()) is found
    free = horizon(np.array([[5.0, 10.0], [5.0, 30.0]]), np.array([[35.0, 10.0], [35.0, 30.0]]))
    slow = answer([1, 1], [0.0, 0.0], free)
    passed = Deadline(lambda: 1.0, 0.5)
    assert polish(free, slow, np.array([[3, 3]]), np.array([[0.0, 0.0]]), passed) is slow


def test_under_a_time_limit_the_search_leaves_its_share_of_the_step_to_the_polish():
    assert search_deadline(Deadline.never()).end == math.inf
    clock = [0.0]
    d = Deadline(lambda: clock[0], 0.2)
    assert math.isclose(search_deadline(d).end, 0.2 - SHARE * 0.2)


CANDIDATE = 1e-4  # s of the fake clock each candidate's evaluation takes


def _slow_line(n: int, monkeypatch) -> tuple[HorizonProblem, list[float]]:
    """n UAVs 4 m apart on a line, each with a free way east; evaluating a candidate
    advances the returned clock by CANDIDATE s."""
    ys = 2.0 + 4.0 * np.arange(n)
    pb = StepProblem.build(np.column_stack([np.full(n, 5.0), ys]),
                           np.column_stack([np.full(n, 35.0), ys]),
                           speed_levels=np.array([0.0, 0.75, 1.5, 2.0]), tau=0.2, d_uav=1.5,
                           bounds=np.array([[0.0, 40.0], [0.0, 4.0 * n + 4.0]]))
    clock = [0.0]
    evaluate = HorizonProblem.evaluate

    def timed(self, levels, headings):
        clock[0] += CANDIDATE * len(levels)
        return evaluate(self, levels, headings)

    monkeypatch.setattr(HorizonProblem, "evaluate", timed)
    return HorizonProblem(pb, Guide.straight(pb.targets), steps=3), clock


def test_the_polish_ends_by_its_deadline_its_rounds_predicted_at_the_search_s_rate(
        monkeypatch):
    # 40 UAVs the search left at level 1: each round (40 candidates, 4 ms here) would
    # take one to top speed. A round starts only while it ends by the deadline: predicted
    # at the search's seconds per evaluation, or at what the last round took
    n = 40
    hp, clock = _slow_line(n, monkeypatch)
    found = answer([1] * n, [0.0] * n, hp)
    top = np.full((1, n), 3)
    for rate, budget, rounds in [(0.0, 0.0105, 2), (CANDIDATE, 0.0105, 2),
                                 (CANDIDATE, 0.003, 0), (0.0, 1.0, 8)]:
        result = dataclasses.replace(found, wall_time=rate * found.nfev)
        clock[0] = 0.0
        d = Deadline(lambda: clock[0], budget)
        out = polish(hp, result, top, np.zeros((1, n)), d)
        assert clock[0] <= d.end  # never past the deadline
        assert int((out.levels == 3).sum()) == rounds
