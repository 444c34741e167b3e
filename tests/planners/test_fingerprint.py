"""The eospp planner's trajectories on counted budgets, pinned bit for bit: a change of
structure in the planner must leave every one of them as it was.

Each case runs a built-in scenario for a few steps on a counted budget (generations, fixed
seed: deterministic, unlike a wall-clock budget) and hashes what the run recorded:
positions, assignment, commanded levels and headings, generations, evaluations and
feasibility. The pins are in fingerprints.json next to this file; to print the table, or
to re-pin after a change that is meant to change trajectories (say so in the commit):

    PYTHONPATH=src python tests/planners/test_fingerprint.py [--write]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import run

PINNED = Path(__file__).with_name("fingerprints.json")
# (scenario, preset, generations, steps): every branch of the planner at least once — the
# joint ES with the horizon and the guidance field (obstacle-blocking, corridor, u-trap),
# the swaps and the roundabout rule (swap, circle-16), the coevolution above ES_UP_TO
# (circle-64), 3D (3d-calm), a mixed swarm (mixed), acceleration limits in a wind
# (accel-wind), the disturbance observer (wind), the fast and the paper presets, stall
# escapes and the fallback (doorway, crossing), buildings in 3D (3d-city).
CASES = (
    ("obstacle-blocking", "guided", 5, 60),
    ("corridor", "guided", 5, 60),
    ("swap", "guided", 5, 60),
    ("u-trap", "guided", 5, 60),
    ("circle-16", "guided", 3, 60),
    ("circle-64", "guided", 3, 25),
    ("3d-calm", "guided", 5, 40),
    ("mixed", "guided", 5, 40),
    ("accel-wind", "guided", 5, 40),
    ("wind", "guided", 5, 40),
    ("obstacle-blocking", "fast", 5, 60),
    ("3d-calm", "fast", 5, 40),
    ("circle-16", "paper", 5, 40),
    ("doorway", "guided", 3, 150),  # stall escapes and the fallback
    ("crossing", "guided", 3, 150),  # stall escapes
    ("narrow-gap", "guided", 3, 60),  # the assignment's field shared with the planning one
    ("3d-city", "guided", 3, 60),  # 3D anchors around buildings
)


def fingerprint(name: str, preset: str, generations: int, steps: int, seed: int = 0) -> str:
    """sha256 (16 hex digits) of one counted run's trajectory records."""
    sc = builtin_scenario(name).with_planner(preset=preset)
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))
    r = run(sc, "eospp", seed=seed, budget=Budget(generations=generations))
    h = hashlib.sha256()
    for a in (r.positions, r.assignment, r.levels, r.headings, r.generations,
              r.evaluations, r.feasible):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def key(case: tuple) -> str:
    name, preset, generations, steps = case
    return f"{name}/{preset}/g{generations}/s{steps}"


@pytest.mark.parametrize("case", CASES, ids=[key(c) for c in CASES])
def test_the_planner_flies_each_pinned_case_exactly_as_pinned(case):
    assert fingerprint(*case) == json.loads(PINNED.read_text())[key(case)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="pin the hashes to the json file")
    args = p.parse_args(argv)
    pinned = json.loads(PINNED.read_text()) if PINNED.exists() else {}
    found, same = {}, True
    for case in CASES:
        found[key(case)] = fingerprint(*case)
        ok = pinned.get(key(case)) == found[key(case)]
        same &= ok
        print(f"{key(case):36s} {found[key(case)]}  {'same' if ok else 'DIFFERENT'}",
              flush=True)
    if args.write:
        PINNED.write_text(json.dumps(found, indent=1) + "\n")
    return 0 if same or args.write else 1


if __name__ == "__main__":
    sys.exit(main())
