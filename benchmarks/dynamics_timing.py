"""Planning time per step under small acceleration limits, at a small wall-clock budget.

    python benchmarks/dynamics_timing.py [--budget-ms 5] [--steps 500] [--seed 0]
                                         [--cases wind:0.05,obstacle:0.05,wind:0.01,show]

Each case flies one run with the default planner at `--budget-ms` per step: `wind:A` and
`obstacle:A` are the built-ins `accel-wind` and `accel-obstacle` with `max_acceleration =
A` m/s², `show` is `show-sequence` (1.5 m/s², 100 UAVs) cut to `--steps`. Prints, per case,
the planning wall time per step (p50 / p99 / max, ms, the run record's `plan_time`, as
`eospp run --json` reports it), this thread's CPU time per step (p50 / max, ms: what a
dedicated core would take) and the steps over the budget. With a small acceleration the
braking manoeuvre the step problem checks is long (⌈s / (a τ)⌉ steps: 200 at 0.05 m/s²
and 2 m/s, 1,000 at 0.01); its cost is what this measures. Timing depends on the machine
and its load (printed); a measurement, never part of the test run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.problem.dynamics import Dynamics
from eospp.scenario import Scenario, builtin_scenario
from eospp.world.loop import simulate
from eospp.world.registry import make_planner

BUILTIN = {"wind": "accel-wind", "obstacle": "accel-obstacle", "show": "show-sequence"}


class _CPUTimed:
    """A planner that records the thread CPU time of every plan() call (s)."""

    def __init__(self, planner) -> None:
        self._planner = planner
        self.name = planner.name
        self.cpu: list[float] = []
        if hasattr(planner, "assign"):
            self.assign = planner.assign

    def plan(self, observation):
        started = time.thread_time()
        plan = self._planner.plan(observation)
        self.cpu.append(time.thread_time() - started)
        return plan


def scenario(case: str, steps: int) -> Scenario:
    """The scenario of a case name (`wind:0.05`, `obstacle:0.01`, `show`)."""
    kind, _, accel = case.partition(":")
    sc = builtin_scenario(BUILTIN[kind])
    if accel:
        dyn = sc.limits.dynamics
        assert dyn is not None
        sc = dataclasses.replace(sc, limits=dataclasses.replace(
            sc.limits, dynamics=Dynamics(float(accel), dyn.max_turn_rate)))
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=steps))


def measure(case: str, budget_ms: float, steps: int, seed: int) -> str:
    sc = scenario(case, steps)
    world_ss, planner_ss, fault_ss = np.random.SeedSequence(seed).spawn(3)
    instance = sc.instantiate(np.random.default_rng(world_ss))
    planner = _CPUTimed(make_planner("eospp", sc, np.random.default_rng(planner_ss),
                                     Budget(seconds=budget_ms / 1000.0)))
    result = simulate(instance, planner, rng=np.random.default_rng(fault_ss), seed=seed)
    wall = np.asarray(result.plan_time) * 1000.0
    cpu = np.asarray(planner.cpu) * 1000.0
    return (f"{case:14s} {result.steps:5d} {result.outcome!s:9s} "
            f"{np.percentile(wall, 50):7.2f} {np.percentile(wall, 99):7.2f} {wall.max():7.2f}"
            f"   {np.percentile(cpu, 50):7.2f} {cpu.max():7.2f}   "
            f"{int((wall > budget_ms).sum()):5d}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-ms", type=float, default=5.0)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default="wind:0.05,obstacle:0.05,wind:0.01,show")
    args = ap.parse_args()
    print(f"budget {args.budget_ms:g} ms, load average {os.getloadavg()[0]:.1f}")
    print("case           steps outcome   wall ms: p50     p99     max   cpu ms: p50  "
          "   max   over")
    for case in args.cases.split(","):
        print(measure(case, args.budget_ms, args.steps, args.seed), flush=True)


if __name__ == "__main__":
    main()
