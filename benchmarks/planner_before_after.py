"""The default (guided) planner's speed in two source trees, interleaved: a before/after of
a change to the planner's structure.

Each round runs, in a fresh subprocess per tree, (1) obstacle-blocking (9 UAVs, the joint ES
on the horizon) for 40 steps of 10 generations and reads ES generations per CPU second, and
(2) scale-1000 (1,000 UAVs, the coevolution) for 6 steps of 3 generations and reads the
mean step's CPU time after the first (the difference of a 6-step and a 1-step run); CPU
seconds of the whole run, the world included (a shared machine's wall clock is too noisy).
Rounds alternate the trees, so the machine's load falls on both alike. Prints the best of
the rounds for each and the ratio after / before.

    git worktree add /tmp/before <REV>
    python benchmarks/planner_before_after.py --before /tmp/before/src --after src [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

PROGRAM = """
import dataclasses
import time
import numpy as np
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import run
def fly(name, steps, generations):
    sc = builtin_scenario(name)
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))
    t = time.process_time()
    r = run(sc, "eospp", seed=0, budget=Budget(generations=generations))
    return r, time.process_time() - t
fly("obstacle-blocking", 3, 10)  # compile / load
r, cpu = fly("obstacle-blocking", 40, 10)
print(r.generations.sum() / cpu)
_, one = fly("scale-1000", 1, 3)
_, six = fly("scale-1000", 6, 3)
print((six - one) / 5)
"""


def measure(source: str) -> tuple[float, float]:
    """(ES generations per CPU s at 9 UAVs, CPU s per step at 1,000 UAVs), eospp from
    `source`."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(source)}
    out = subprocess.run([sys.executable, "-c", PROGRAM], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    return float(out[-2]), float(out[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ folder of the old tree")
    parser.add_argument("--after", default="src", help="the src/ folder of the new tree")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    rate = {"before": 0.0, "after": 0.0}
    step = {"before": float("inf"), "after": float("inf")}
    for _ in range(args.rounds):
        for key in ("before", "after"):
            g, s = measure(getattr(args, key))
            rate[key], step[key] = max(rate[key], g), min(step[key], s)
    print(f"guided planner, CPU time, best of {args.rounds} interleaved rounds")
    print(f"  obstacle-blocking ES generations/s: before {rate['before']:,.0f}, after "
          f"{rate['after']:,.0f}, ratio after / before {rate['after'] / rate['before']:.3f}")
    print(f"  scale-1000 s/step: before {step['before'] * 1e3:.1f} ms, after "
          f"{step['after'] * 1e3:.1f} ms, ratio after / before "
          f"{step['after'] / step['before']:.3f}")


if __name__ == "__main__":
    main()
