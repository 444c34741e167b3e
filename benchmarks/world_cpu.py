"""A world run with every plan() timed in process CPU time (docs/three-dimensions.md,
"1,000 UAVs in 3D"): on a machine shared by other jobs the wall clock of a step is inflated
by preemption, so a time budget is measured in CPU time instead.

    PYTHONPATH=src python benchmarks/world_cpu.py --scenario 3d-scale-1000 [--seconds 0.2]
        [--generations G] [--seed 0]

The run is `eospp.world.loop.run`'s (the same seeds, the planner's own assignment); without
--generations the budget is --seconds of process CPU time. Prints one line: success, steps,
both lower bounds, safety violations, min separation and clearance, median generations, plan
CPU time p50 / p99 / max (ms) and the process's peak RSS (MB, world and record included).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.results.metrics import result_summary
from eospp.scenario import builtin_scenario, load_scenario
from eospp.world.loop import simulate
from eospp.world.registry import make_planner

KEYS = ("success", "steps", "lower_bound_steps", "makespan_lower_bound", "safety_violations",
        "min_separation", "min_clearance")


def cpu_timed(planner) -> list[float]:
    """Time every `planner.plan` call from now on in this process's CPU time: the list
    (s, one a call) the calls append to (the one CPU-time wrapper of the benchmarks)."""
    cpu: list[float] = []
    plan = planner.plan

    def timed(observation):
        started = time.process_time()
        out = plan(observation)
        cpu.append(time.process_time() - started)
        return out

    planner.plan = timed
    return cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="3d-scale-1000", help="a built-in or a .toml")
    parser.add_argument("--planner", default="eospp")
    parser.add_argument("--seconds", type=float, default=0.2)
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    a = parser.parse_args()
    sc = load_scenario(a.scenario) if a.scenario.endswith(".toml") else builtin_scenario(
        a.scenario)
    budget = Budget(generations=a.generations) if a.generations is not None else Budget(
        seconds=a.seconds, cpu_time=True)
    world_ss, planner_ss, fault_ss = np.random.SeedSequence(a.seed).spawn(3)  # as run()
    instance = sc.instantiate(np.random.default_rng(world_ss))
    planner = make_planner(a.planner, sc, np.random.default_rng(planner_ss), budget)
    cpu = cpu_timed(planner)
    result = simulate(instance, planner, rng=np.random.default_rng(fault_ss), seed=a.seed)
    summary = result_summary(result)
    ms = 1000.0 * np.array(cpu)
    p50, p99 = np.quantile(ms, [0.5, 0.99])
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"{sc.name} {result.planner} seed {a.seed}: "
          + ", ".join(f"{k} {summary[k]}" for k in KEYS)
          + f", generations {float(np.median(result.generations)):.0f}, plan CPU ms p50 "
          f"{p50:.1f} p99 {p99:.1f} max {ms.max():.1f}, peak RSS {rss:.0f} MB")


if __name__ == "__main__":
    main()
