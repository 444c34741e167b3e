"""The eospp planner's trajectories on counted budgets, pinned bit for bit: a change of
structure in the planner must leave every one of them as it was
(benchmarks/planner_fingerprint.py says which branch each case exercises)."""

from __future__ import annotations

import json

import pytest
from benchmarks.planner_fingerprint import CASES, PINNED, fingerprint, key

PINS = json.loads(PINNED.read_text())


@pytest.mark.parametrize("case", CASES, ids=[key(c) for c in CASES])
def test_the_planner_flies_each_pinned_case_exactly_as_pinned(case):
    assert fingerprint(*case) == PINS[key(case)]
