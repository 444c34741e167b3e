"""A long seeded sweep of tests/planners/test_safety.py's generator, beyond the test run's.

    python benchmarks/safety_sweep.py [--seconds 900] [--first-seed 200]

Even seeds: the generator with wind and moving obstacles allowed, checked for collisions;
odd seeds: static obstacles and no wind, checked for any safety violation. Prints each
failure and a count. Not part of the test run; failures found go into test_safety.py as
regression tests.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "planners"))

import test_safety as ts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=900.0)
    parser.add_argument("--first-seed", type=int, default=200)
    args = parser.parse_args()
    t0, seed, n, collisions, violations = time.time(), args.first_seed, 0, 0, 0
    while time.time() - t0 < args.seconds:
        windy = seed % 2 == 0
        case = ts._seeded_case(seed, windy, windy)
        try:
            (ts._assert_collision_free if windy else ts._assert_no_violation)(case)
        except AssertionError as exc:
            collisions += windy
            violations += not windy
            print(f"FAIL seed {seed} ({'wind+moving' if windy else 'static'}): "
                  f"{str(exc)[:120]}", flush=True)
        n += 1
        seed += 1
    print(f"cases {n} (seeds {args.first_seed}-{seed - 1}), collisions {collisions}, "
          f"static violations {violations}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
