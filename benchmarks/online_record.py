"""A record-size swarm planned online: is every step within its wall-clock budget, and does
the swarm move from step 1?

    python benchmarks/online_record.py [--rows 100] [--cols 100] [--spacing 4.0]
                                       [--budget-ms 1000] [--steps 5] [--seed 0] [--cpu-time]

Flies scale-10000's layout (a rows x cols grid at 2 m to a grid at `--spacing` m rotated 30
degrees; 3 m is the issue's file, 4 m the built-in's) online with the default planner on a
wall-clock budget of `--budget-ms` per step, for `--steps` steps. Prints the planner's
`prepare` (before the first step, untimed by the loop) and, per step, the plan's wall time
(`planner.plan`, every set-up piece of the step included), its generations, the UAVs
commanded to move, the swarm's summed distance to its targets after the step and the
plan's message. The load average is printed: timing depends on the machine and its load;
a measurement, never part of the tests. `--cpu-time`: the budget on this process's CPU clock
(`Budget(cpu_time=True)`) and each plan's CPU time beside its wall time; on a machine other
jobs share, the wall clock measures them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.scenario.reader import scenario_from_dict
from eospp.world.loop import World
from eospp.world.registry import make_planner


def grid(rows: int, cols: int, spacing: float, steps: int):
    """scale-10000's layout at rows x cols UAVs, online, `steps` steps."""
    side = 4.0 * max(rows, cols) * 1.5 + 100.0
    g = {"kind": "grid", "rows": rows, "cols": cols, "center": [side / 2.0, side / 2.0]}
    return scenario_from_dict({
        "name": f"grid-{rows * cols}", "workspace": {"bounds": [[0.0, side], [0.0, side]]},
        "swarm": {"start": {**g, "spacing": 2.0},
                  "target": {**g, "spacing": spacing, "rotation": 30.0}},
        "limits": {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, 2.0], "d_uav": 1.5,
                   "d_obs": 1.0},
        "run": {"max_steps": steps}})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=100)
    ap.add_argument("--cols", type=int, default=100)
    ap.add_argument("--spacing", type=float, default=4.0)
    ap.add_argument("--budget-ms", type=float, default=1000.0)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cpu-time", action="store_true")
    args = ap.parse_args()
    sc = grid(args.rows, args.cols, args.spacing, args.steps)
    world_ss, planner_ss, faults = np.random.SeedSequence(args.seed).spawn(3)
    planner = make_planner("eospp", sc, np.random.default_rng(planner_ss),
                           Budget(seconds=args.budget_ms / 1000.0, cpu_time=args.cpu_time))
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"{args.rows * args.cols} UAVs, budget {args.budget_ms:g} ms "
          f"({'CPU' if args.cpu_time else 'wall'} clock), seed {args.seed}", flush=True)
    t0 = time.perf_counter()
    world = World(sc.instantiate(np.random.default_rng(world_ss)),
                  np.random.default_rng(faults), assign=planner.assign,
                  planner_assigns=True)
    t1 = time.perf_counter()
    planner.prepare(world.observe())
    t2 = time.perf_counter()
    print(f"world set-up (its first assignment) {1000 * (t1 - t0):.0f} ms; planner prepare "
          f"{1000 * (t2 - t1):.0f} ms (wall)")
    print("| step | plan, wall (ms) | plan, CPU (ms) | generations | moving | "
          "summed distance to targets (m) | message |")
    print("|---|---|---|---|---|---|---|", flush=True)
    over = step = 0
    while not world.done:
        step += 1
        obs = world.observe()
        start, cpu_start = time.perf_counter(), time.process_time()
        plan = planner.plan(obs)
        ms = 1000.0 * (time.perf_counter() - start)
        cpu = 1000.0 * (time.process_time() - cpu_start)
        over += (cpu if args.cpu_time else ms) > args.budget_ms
        world.step(plan, plan_time=ms / 1000.0)
        after = world.observe()
        gap = float(np.linalg.norm(after.targets - after.positions, axis=1).sum())
        print(f"| {step} | {ms:.0f} | {cpu:.0f} | {plan.generations} | "
              f"{int((plan.speeds > 0).sum())} | {gap:.0f} | {plan.message[:80]} |",
              flush=True)
    world.close()
    print(f"steps over the budget: {over}; load average after: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
