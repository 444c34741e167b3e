"""The decentralised planner's per-UAV plan time and the emulator's cost per step at swarm
scale (docs/decentralised.md, "At scale"): the first `--steps` steps of a large built-in
under a `--comms` preset, each UAV's plan() timed by the planner (wall clock: on a shared
machine preemption inflates it), and on the CPU clock of this process (`time.process_time`
around each agent's own plan() call: what the agent computed, not the time it waited for a
core).

    PYTHONPATH=src python benchmarks/decentralised_scale.py --scenario scale-1000 \\
        --comms lossy --steps 5 --generations 10

Prints one line per scenario: UAVs, the outcome and steps flown (a timeout at --steps
means the run was cut there), wall time, per-UAV plan ms p50 / p99, the
rest of the joint plan() (knowledge tables, network, own observations) in ms per UAV and
step, the safety violations, the network's copies per UAV and step, the UAVs on their
targets at the end and the target exchanges made, and the load average at the start and
the end. `--progress K`: also a line every K steps (UAVs within the arrival tolerance of
their targets, the CPU-clock plan p99 so far), so a cut run says how far it got.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.model import comms_preset
from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import simulate


class CPUTimed(DecentralisedPlanner):
    """The decentralised planner with each agent's plan() also timed on the CPU clock,
    and a progress line every `progress` steps (0: none) with `tolerance` (m) arrival."""

    progress = 0
    tolerance = 0.0

    def start(self, observation: Observation) -> None:
        super().start(observation)
        self.cpu: list[float] = []  # s, each agent's plan() on this process's CPU clock
        for agent in self._agents:
            agent.plan = self._timed(agent.plan)  # type: ignore[method-assign,assignment]

    def _timed(self, plan: Callable[[Observation], Plan]) -> Callable[[Observation], Plan]:
        def timed(observation: Observation) -> Plan:
            c0 = time.process_time()
            out = plan(observation)
            self.cpu.append(time.process_time() - c0)
            return out
        return timed

    def plan(self, observation: Observation) -> Plan:
        out = super().plan(observation)
        if self.progress and observation.step % self.progress == 0:
            arrived = int((np.linalg.norm(observation.positions - observation.targets, axis=1)
                           <= self.tolerance).sum())
            p99 = (f"{1000 * np.percentile(self.cpu, 99):.1f} ms" if self.cpu
                   else "none yet (the agreed opening plans nothing)")
            print(f"  step {observation.step}: {arrived} of {len(observation.positions)} on "
                  f"their targets, CPU plan p99 {p99}, load {os.getloadavg()[0]:.1f}",
                  flush=True)
        return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", help="built-in (repeatable; default "
                        "scale-100, scale-400, scale-1000)")
    parser.add_argument("--comms", default="lossy")
    parser.add_argument("--range", type=float, default=None, metavar="M",
                        help="the preset's radio range replaced by this (m)")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--generations", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--progress", type=int, default=0, help="a line every K steps")
    a = parser.parse_args()
    for name in a.scenario or ["scale-100", "scale-400", "scale-1000"]:
        sc = builtin_scenario(name)
        comms = comms_preset(a.comms)
        if a.range is not None:
            comms = replace(comms, range=a.range)
        sc = replace(sc, comms=comms, run=replace(sc.run, max_steps=a.steps))
        world_ss, planner_ss, fault_ss = np.random.SeedSequence(a.seed).spawn(3)
        instance = sc.instantiate(np.random.default_rng(world_ss))
        load = os.getloadavg()[0]
        CPUTimed.progress, CPUTimed.tolerance = a.progress, sc.run.arrival_tolerance
        planner = CPUTimed(sc.planner, Budget(generations=a.generations),
                           np.random.default_rng(planner_ss), sc.comms)
        c0 = time.perf_counter()
        result = simulate(instance, planner, rng=np.random.default_rng(fault_ss), seed=a.seed)
        total = time.perf_counter() - c0
        n = len(instance.start)
        steps = result.steps
        stats = planner.comms_statistics()
        plans = float(result.plan_time.sum())
        rest = (plans - planner.plan_times_total) * 1000.0 / max(n * steps, 1)
        final = result.target_points[result.assignment[-1]]
        arrived = int((np.linalg.norm(result.positions[-1] - final, axis=-1)
                       <= sc.run.arrival_tolerance).sum())
        print(f"{name}: {n} UAVs, {result.outcome} after {steps} steps, {a.comms}"
              f"{'' if a.range is None else f' at {a.range:g} m'}, "
              f"{total:.0f} s; per-UAV plan ms "
              f"p50 {stats['agent_plan_ms_p50']:.0f} p99 {stats['agent_plan_ms_p99']:.0f} "
              f"(CPU clock p50 {1000 * np.percentile(planner.cpu, 50):.1f} p99 "
              f"{1000 * np.percentile(planner.cpu, 99):.1f}); "
              f"the rest of plan() {rest:.2f} ms per UAV-step; violations "
              f"{compute_metrics(result).safety_violations}; copies per UAV-step "
              f"{stats['copies'] / max(n * steps, 1):.1f}; arrived {arrived} of {n}; swaps "
              f"{stats['swaps']}; load {load:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)


if __name__ == "__main__":
    main()
