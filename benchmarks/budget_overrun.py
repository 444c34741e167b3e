"""Does the default planner keep a small time budget? Plan time per step against B.

    python benchmarks/budget_overrun.py [--budget-ms 5] [--seeds 0 1 2] [--wall]
        [--scenarios calm obstacle obstacle-blocking wind narrow-gap] [--large-ms 200]
        [--large scale-400]

Flies each scenario with the default `eospp` planner and `Budget(seconds=B)` for each seed,
and the large one (one seed) at --large-ms, and prints for each run the outcome, the steps,
the largest plan time and how many steps took longer than B, in CPU time of this process
(`Budget(cpu_time=True)`, the budget's own clock: what a dedicated core would give) and in
wall clock (what the simulator records). With --wall the budget itself is wall clock (for
a machine at low load). The promise: no step over B. Timing depends on the machine and its
load (printed); a measurement, never part of the test run.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.planners.base import Planner
from eospp.scenario import builtin_scenario
from eospp.world.loop import simulate
from eospp.world.registry import make_planner

SCENARIOS = ("calm", "obstacle", "obstacle-blocking", "wind", "narrow-gap")


class Timed:
    """Wraps a planner: records the CPU time of this process in each plan() call and
    passes its assignment rule on to the world."""

    def __init__(self, inner: Planner):
        self.inner, self.name, self.cpu = inner, inner.name, []
        if hasattr(inner, "assign"):
            self.assign = inner.assign

    def plan(self, observation: Observation) -> Plan:
        c0 = time.process_time()
        out = self.inner.plan(observation)
        self.cpu.append(time.process_time() - c0)
        return out


def one_run(name: str, seed: int, budget: Budget) -> dict:
    """One run of scenario `name`: outcome, steps, CPU and wall plan times (ms) per step."""
    sc = builtin_scenario(name)
    world, planner_ss, faults = np.random.SeedSequence(seed).spawn(3)
    timed = Timed(make_planner("eospp", sc, np.random.default_rng(planner_ss), budget))
    result = simulate(sc.instantiate(np.random.default_rng(world)), timed,
                      rng=np.random.default_rng(faults), seed=seed)
    return {"outcome": str(result.outcome), "steps": len(result.plan_time),
            "cpu": np.array(timed.cpu) * 1000.0, "wall": result.plan_time * 1000.0}


def row(name: str, seed: int, budget_ms: float, wall: bool) -> str:
    budget = Budget(seconds=budget_ms / 1000.0, cpu_time=not wall)
    r = one_run(name, seed, budget)
    cpu, clock = r["cpu"], r["wall"]
    return (f"| {name} | {seed} | {budget_ms:g} | {r['outcome']} | {r['steps']} | "
            f"{cpu.max():.2f} | {int((cpu > budget_ms).sum())} | {clock.max():.2f} | "
            f"{int((clock > budget_ms).sum())} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-ms", type=float, default=5.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--large", nargs="*", default=["scale-400"])
    ap.add_argument("--large-ms", type=float, default=200.0)
    ap.add_argument("--wall", action="store_true",
                    help="wall-clock budgets (default: CPU time of this process)")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    clock = "wall clock" if args.wall else "CPU time (Budget(cpu_time=True))"
    print(f"default planner, budgets in {clock}, load average {load:.1f}")
    print("| scenario | seed | B (ms) | outcome | steps | CPU max (ms) | CPU > B | "
          "wall max (ms) | wall > B |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.scenarios:
        for seed in args.seeds:
            print(row(name, seed, args.budget_ms, args.wall), flush=True)
    for name in args.large:
        print(row(name, args.seeds[0], args.large_ms, args.wall), flush=True)


if __name__ == "__main__":
    main()
