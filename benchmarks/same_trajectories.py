"""Do two source trees fly the same trajectories? The check behind a change that claims to
make the planner faster without changing what it plans.

Flies each built-in with the default `eospp` planner on a counted budget (G generations a
step, no clock: the only budgets whose plans cannot depend on the machine's speed), seed 0,
cut to S steps, once in each tree (a subprocess per tree and scenario), and prints a row per
built-in: the steps flown and a digest of the executed positions (SHA-1 of their bytes) in
each tree, and whether they are equal bit for bit. Exit status 1 if any differs.

    git worktree add /tmp/before <REV>
    python benchmarks/same_trajectories.py --before /tmp/before/src --after src
        [--scenarios NAME:STEPS:GENERATIONS ...]

The default list is every online built-in at a size that runs in a few minutes in all.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

DEFAULT = (
    "calm:60:5", "obstacle:60:5", "obstacle-blocking:60:3", "wind:60:3", "circle-16:80:5",
    "circle-64:60:3", "crossing:80:5", "swap:60:5", "dense-field:60:5", "narrow-gap:80:5",
    "corridor:80:3", "doorway:80:3", "u-trap:80:3", "forest:60:3", "mixed:60:3",
    "accel-obstacle:60:3", "accel-wind:60:3", "scale-100:60:3", "scale-400:30:2",
    "scale-1000:20:1", "scale-1000-obstacles:25:1", "3d-calm:40:3", "3d-city:60:3",
    "3d-mixed:60:3", "3d-scale-1000:15:1", "show-1000-3d:8:1", "show-sequence:30:2",
    "show-takeoff-landing:30:2")

PROGRAM = """
import dataclasses, hashlib, sys
import numpy as np
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import run
name, steps, generations = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
sc = builtin_scenario(name)
sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))
r = run(sc, "eospp", seed=0, budget=Budget(generations=generations))
positions = np.ascontiguousarray(r.positions)
print(len(positions) - 1, hashlib.sha1(positions.tobytes()).hexdigest()[:12])
"""


def fly(source: str, case: str) -> tuple[int, str]:
    """(steps flown, digest of the executed positions) of `case` NAME:STEPS:GENERATIONS,
    eospp from `source`."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(source)}
    out = subprocess.run([sys.executable, "-c", PROGRAM, *case.split(":")], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    return int(out[-2]), out[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ folder of the old tree")
    parser.add_argument("--after", default="src", help="the src/ folder of the new tree")
    parser.add_argument("--scenarios", nargs="+", default=list(DEFAULT),
                        metavar="NAME:STEPS:GENERATIONS")
    args = parser.parse_args()
    for case in args.scenarios:
        if len(case.split(":")) != 3:
            parser.error(f"--scenarios: {case!r} is not NAME:STEPS:GENERATIONS")
    print("| built-in | steps | generations | before | after | same |")
    print("|---|---|---|---|---|---|")
    differ = 0
    for case in args.scenarios:
        name, _, generations = case.split(":")
        (steps, before), (_, after) = fly(args.before, case), fly(args.after, case)
        differ += before != after
        print(f"| {name} | {steps} | {generations} | {before} | {after} | "
              f"{'yes' if before == after else 'NO'} |", flush=True)
    print(f"{len(args.scenarios) - differ} of {len(args.scenarios)} the same")
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
