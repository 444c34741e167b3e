"""Does the default planner's success depend on the CPU? Runs under load and cut budgets.

    python benchmarks/under_load.py [--quick] [--scenarios circle-16 obstacle-blocking scale-1000]
        [--configs k0 k2 k4 half quarter slow starved] [--seed 0] [--max-steps S] [--cpu-time]

Flies each scenario with the default `eospp` planner on the wall-clock budget (τ, 200 ms,
as `eospp run` does) while k CPU-bound competitor processes run (k = 0, 2, 4: `while True:
pass`, started before the run and killed after it), and with no competitor at the budget cut
to ½ and ¼. One markdown table, a row per scenario and configuration: success, steps, the
longest frozen stretch (consecutive steps in which no UAV moved while some had not arrived),
the share of the UAVs on their targets at the end, the plan time per step (p50, p99, max, ms,
wall), the steps over budget + 10 ms and the stalls the planner's escalate stage counted.
`--quick`: two small built-ins and scale-1000 cut to --max-steps (default 60) steps, which
shows a freeze but not an arrival. The load average (`os.getloadavg`) is printed with the
table. Timing depends on the machine and its load; a measurement, never part of the tests.
`--cpu-time`: the budget and the time columns on this process's CPU clock
(`Budget(cpu_time=True)`, `time.process_time` round each plan) instead of the wall clock:
on a machine other jobs share, the wall clock measures them; a cut budget on the CPU clock
is a machine that much slower, whatever else runs (competitors then only slow the run).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys

import numpy as np
from world_cpu import cpu_timed  # (benchmarks/, the script's directory)

from eospp.optimizers.budget import Budget
from eospp.results.metrics import result_summary
from eospp.scenario import builtin_scenario
from eospp.world.loop import simulate
from eospp.world.registry import make_planner

SCENARIOS = ("circle-16", "obstacle-blocking", "corridor", "scale-1000")
QUICK = ("circle-16", "obstacle-blocking", "scale-1000")
CONFIGS = {"k0": (0, 1.0), "k2": (2, 1.0), "k4": (4, 1.0), "half": (0, 0.5),
           "quarter": (0, 0.25), "slow": (0, 0.15), "starved": (0, 0.01)}  # name:
# (competitors, fraction of the budget); slow and starved are not in the default set:
# slow (30 ms at τ = 0.2 s) leaves 1,000 UAVs about one generation of the search a step,
# starved (2 ms) is a step whose set-up alone takes it, on any machine with --cpu-time
DEFAULT = ("k0", "k2", "k4", "half", "quarter")
SPIN = "while True: pass"


def frozen_stretch(positions: np.ndarray, arrived: np.ndarray) -> int:
    """The longest run of steps in which no UAV moved while some had not arrived.
    positions: (T+1, N, D) m; arrived: (T+1, N) bool, within the arrival tolerance."""
    moved = np.abs(np.diff(positions, axis=0)).max(axis=(1, 2)) > 1e-9  # (T,)
    waiting = ~arrived[:-1].all(axis=1)
    longest = run = 0
    for still in ~moved & waiting:
        run = run + 1 if still else 0
        longest = max(longest, run)
    return longest


def one_run(name: str, seed: int, fraction: float, competitors: int,
            max_steps: int | None, cpu_time: bool = False) -> dict:
    """One run of scenario `name` at `fraction` of its budget with `competitors` spinning;
    cpu_time: the budget and the plan times on this process's CPU clock."""
    sc = builtin_scenario(name)
    if max_steps is not None and max_steps < sc.run.max_steps:
        sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=max_steps))
    budget_s = fraction * sc.limits.tau
    world, planner_ss, faults = np.random.SeedSequence(seed).spawn(3)
    planner = make_planner("eospp", sc, np.random.default_rng(planner_ss),
                           Budget(seconds=budget_s, cpu_time=cpu_time))
    cpu = cpu_timed(planner) if cpu_time else []  # s, each plan's CPU time
    spinners = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(competitors)]
    try:
        result = simulate(sc.instantiate(np.random.default_rng(world)), planner,
                          rng=np.random.default_rng(faults), seed=seed)
    finally:
        for p in spinners:
            p.kill()
            p.wait()
    pos = result.positions
    index = np.clip(result.assignment, 0, None)  # into every leg's target points
    arrived = np.linalg.norm(pos - result.target_points[index], axis=-1) \
        <= result.arrival_tolerance
    wall = (np.array(cpu) if cpu_time else result.plan_time) * 1000.0
    escalation = result_summary(result).get("escalation") or {}
    return {"success": str(result.outcome) == "success", "outcome": str(result.outcome),
            "stalls": escalation.get("stalls", "–"),
            "steps": result.steps, "frozen": frozen_stretch(pos, arrived),
            "arrived": float(arrived[-1].mean()),
            "p50": float(np.percentile(wall, 50)), "p99": float(np.percentile(wall, 99)),
            "max": float(wall.max()), "budget_ms": budget_s * 1000.0,
            "over": int((wall > budget_s * 1000.0 + 10.0).sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scenarios", nargs="+")
    ap.add_argument("--configs", nargs="+", default=list(DEFAULT), choices=list(CONFIGS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int)
    ap.add_argument("--cpu-time", action="store_true")
    args = ap.parse_args()
    names = args.scenarios or list(QUICK if args.quick else SCENARIOS)
    cap = args.max_steps if args.max_steps is not None else (60 if args.quick else None)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"seed {args.seed}" + (f"; scale-* cut to {cap} steps" if cap else "")
          + ("; budget and times on the CPU clock" if args.cpu_time else "; wall clock"))
    print("| scenario | config | budget (ms) | outcome | steps | longest frozen | arrived | "
          "p50 (ms) | p99 (ms) | max (ms) | steps > B+10 | stalls |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        for config in args.configs:
            k, fraction = CONFIGS[config]
            r = one_run(name, args.seed, fraction, k,
                        cap if name.startswith("scale") else None, args.cpu_time)
            print(f"| {name} | {config} | {r['budget_ms']:g} | {r['outcome']} | "
                  f"{r['steps']} | {r['frozen']} | {100 * r['arrived']:.0f} % | "
                  f"{r['p50']:.1f} | {r['p99']:.1f} | "
                  f"{r['max']:.1f} | {r['over']} | {r['stalls']} |", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
