"""Where a 1,000-UAV step's fixed layers spend their time, in two source trees side by side.

The pieces of a step that run whatever the budget (the step problem's build, the roundabout
rule's yield angles, the cheap layer's repair `give_way`, the straight lines' broad phase at
set-up) are what a cut budget cannot shorten. This times them in each tree on the same work:

- `step`: S steps of a built-in (default scale-1000-obstacles, 40 steps) flown by the default
  `eospp` planner on a counted budget (G generations of the search a step, default 0: the
  fixed layers alone, the plan a starved step flies; seed 0), so both trees plan the same
  steps whatever the machine (`benchmarks/same_trajectories.py` checks that they do). Per
  step: the planner's CPU time without a profiler (median over the steps; the first
  step's set-up is in the mean, not the median; a counted budget has no deadline, so the
  set-up pieces a timed step bounds or spreads, the assignment's swaps above all, run
  whole in it), and under cProfile the cumulative time of each piece (mean over the
  steps).
- `one-shot`: `eospp.plan` on 2,000 UAVs on a 2 m grid, targets 10 m away (the grid of
  `benchmarks/plan_deadline.py`), G generations, K calls after a warm-up: the call's CPU
  time without a profiler (median), and each piece under cProfile (mean over the calls).

    git worktree add --detach /tmp/before <REV>
    python benchmarks/fixed_layers.py --before /tmp/before/src --after src [--steps 40]
        [--scenario scale-1000-obstacles] [--calls 5] [--rounds 3] [--generations 0]

One subprocess per tree and round, the trees alternated (before, after, before, ...), so
that a change in the machine's speed during the run shows as a spread between rounds of
the same tree; a last table gives each figure's median over the rounds, before → after.
cProfile's overhead inflates functions that make many small calls more than numpy-bound
ones: compare a piece between the trees, not with the CPU column. A piece not called (the
straight lines in flight), or that a tree does not have, reads "–". Timing depends on the
machine; a measurement, never part of the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

PIECES = {  # label: (file name, function name); cumulative time, summed over matches
    "step problem build": ("step.py", "build"),
    "yield angles": ("guide.py", "yield_angles"),
    "give_way": ("fallback.py", "give_way"),
    "straight lines": ("straight.py", "synchronised_separations"),
    "assignment stage": ("assign.py", "step"),  # not a fixed layer: a timed step bounds it
}

PROGRAM = """
import cProfile, dataclasses, json, os, pstats, sys, time
import numpy as np
import eospp
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario
from eospp.world.loop import simulate
from eospp.world.registry import make_planner

name, steps, calls, generations = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(
    sys.argv[4])
pieces, benchmarks = json.loads(sys.argv[5]), sys.argv[6]


def cumulative(profile):
    stats = pstats.Stats(profile).stats
    out = {}
    for label, (file, function) in pieces.items():
        hits = [v[3] for k, v in stats.items()
                if os.path.basename(k[0]) == file and k[2] == function]
        out[label] = sum(hits) if hits else None
    return out


def fly(profile):
    sc = builtin_scenario(name)
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))
    world, planner_ss, faults = np.random.SeedSequence(0).spawn(3)
    planner = make_planner("eospp", sc, np.random.default_rng(planner_ss),
                           Budget(generations=generations))
    cpu = []
    plan = planner.plan

    def timed(observation):
        started = time.process_time()
        if profile is not None:
            profile.enable()
        out = plan(observation)
        if profile is not None:
            profile.disable()
        cpu.append(time.process_time() - started)
        return out

    planner.plan = timed
    result = simulate(sc.instantiate(np.random.default_rng(world)), planner,
                      rng=np.random.default_rng(faults), seed=0)
    return result.steps, cpu


flown, cpu = fly(None)
profile = cProfile.Profile()
fly(profile)
step = {"cpu": 1000.0 * float(np.median(cpu)), "steps": flown,
        **{k: None if v is None else 1000.0 * v / flown
           for k, v in cumulative(profile).items()}}

sys.path.insert(0, benchmarks)
from plan_deadline import swarm  # the grid of benchmarks/plan_deadline.py
positions, targets, bounds = swarm(2000)
budget = Budget(generations=generations)
eospp.plan(positions, targets, bounds=bounds, budget=budget)  # warm-up
times = []
for seed in range(calls):
    started = time.process_time()
    eospp.plan(positions, targets, bounds=bounds, budget=budget, seed=seed)
    times.append(time.process_time() - started)
profile = cProfile.Profile()
profile.enable()
for seed in range(calls):
    eospp.plan(positions, targets, bounds=bounds, budget=budget, seed=seed)
profile.disable()
shot = {"cpu": 1000.0 * float(np.median(times)),
        **{k: None if v is None else 1000.0 * v / calls
           for k, v in cumulative(profile).items()}}
print(json.dumps({"step": step, "one-shot": shot}))
"""


def measure(source: str, scenario: str, steps: int, calls: int, generations: int) -> dict:
    """One subprocess's figures for eospp from `source`: {"step": {...}, "one-shot": {...}},
    ms (medians without the profiler, means of the pieces under it)."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(source)}
    command = [sys.executable, "-c", PROGRAM, scenario, str(steps), str(calls),
               str(generations), json.dumps(PIECES), os.path.dirname(os.path.abspath(__file__))]
    out = subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def cell(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def median(values: list[float | None]) -> float | None:
    """The median of a piece's figures over the rounds (None: not called in some)."""
    return None if any(v is None for v in values) else float(np.median(values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ folder of the old tree")
    parser.add_argument("--after", default="src", help="the src/ folder of the new tree")
    parser.add_argument("--scenario", default="scale-1000-obstacles", help="a built-in")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--calls", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--generations", type=int, default=0,
                        help="of the search a step or call (0: the fixed layers alone)")
    args = parser.parse_args()
    for flag in ("steps", "calls", "rounds", "generations"):
        if getattr(args, flag) < (0 if flag == "generations" else 1):
            parser.error(f"--{flag} must be at least {0 if flag == 'generations' else 1}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"{args.scenario}, {args.steps} steps and 2,000-UAV one-shot calls ({args.calls}), "
          f"{args.generations} generations each, CPU ms")
    columns = ["cpu", *PIECES]
    print("| what | tree | round | steps | CPU (no profiler) | " + " | ".join(PIECES) + " |")
    print("|---|---|---|---|" + "---|" * len(columns))
    seen: dict[tuple[str, str], list[dict]] = {}  # (what, tree): a round's figures each
    for round_ in range(1, args.rounds + 1):
        for tree, source in (("before", args.before), ("after", args.after)):
            figures = measure(source, args.scenario, args.steps, args.calls,
                              args.generations)
            for what in ("step", "one-shot"):
                f = figures[what]
                seen.setdefault((what, tree), []).append(f)
                print(f"| {what} | {tree} | {round_} | {f.get('steps', '–')} | "
                      + " | ".join(cell(f[k]) for k in columns) + " |", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"\nMedian over the {args.rounds} rounds, before → after (after / before):\n")
    print("| what | " + " | ".join(["CPU (no profiler)", *PIECES]) + " |")
    print("|---|" + "---|" * len(columns))
    for what in ("step", "one-shot"):
        cells = []
        for k in columns:
            before, after = (median([f[k] for f in seen[what, tree]])
                             for tree in ("before", "after"))
            cells.append("–" if before is None or after is None else
                         f"{before:.2f} → {after:.2f} ({after / before:.2f})")
        print(f"| {what} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
