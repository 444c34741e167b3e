"""The decentralised planner's per-agent knowledge work at swarm scale (docs/decentralised.md,
"At scale"): each agent's reads of the N × N tables of what it heard (its neighbours' discs,
the neighbours it is jammed by, its roundabout peers), without the planning itself.

    PYTHONPATH=src python benchmarks/decentralised_tables.py --scenario scale-1000 --seconds 3

The swarm stands in its start formation and broadcasts under `--comms` for `--seconds` s of
flight (every word heard as the network delivers it), so the words of UAVs beyond radio
range grow older than `forget`; then every agent's `neighbour_discs`, `_jammed_by` and
`peers` are timed `--repeat` times (CPU clock of this process). Prints the UAVs, the
neighbours posed per agent (mean), and the ms per agent of each call and of the three
together (the best of the repeats). Run it on two source trees side by side
(PYTHONPATH=/tmp/before/src and PYTHONPATH=src) to compare them.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from eospp.comms.decentralised import DecentralisedPlanner
from eospp.comms.model import comms_preset
from eospp.observation import Observation
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scale-1000")
    parser.add_argument("--comms", default="lossy")
    parser.add_argument("--seconds", type=float, default=3.0, help="flight before timing")
    parser.add_argument("--repeat", type=int, default=3)
    a = parser.parse_args()
    sc = builtin_scenario(a.scenario)
    sc = replace(sc, comms=comms_preset(a.comms))
    instance = sc.instantiate(np.random.default_rng(0))
    lim = sc.limits
    n = len(instance.start)
    planner = DecentralisedPlanner(sc.planner, Budget(generations=1),
                                   np.random.default_rng(0), sc.comms)
    steps = round(a.seconds / lim.tau)
    obs = Observation(step=0, positions=instance.start, targets=instance.start,
                      obstacle_centers=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
                      obstacle_velocities=np.zeros((0, 2)), obstacle_clearance=np.zeros(0),
                      limits=lim, bounds=np.asarray(sc.bounds, dtype=float),
                      velocities=np.zeros((n, 2)))
    planner.start(obs)
    for step in range(steps + 1):
        obs = replace(obs, step=step)
        planner.hear(step * lim.tau)
        planner.broadcast(obs, step * lim.tau, np.zeros((n, 2)))
    now = steps * lim.tau
    calls = {"neighbour_discs": lambda k: planner.neighbour_discs(obs, k, now),
             "_jammed_by": lambda k: planner._jammed_by(obs, k, now, None),
             "peers": lambda k: planner.peers(obs, k, now)}
    best = {name: np.inf for name in calls}
    for _ in range(a.repeat):
        for name, call in calls.items():
            c0 = time.process_time()
            for k in range(n):
                call(k)
            best[name] = min(best[name], (time.process_time() - c0) * 1000.0 / n)
    posed = np.mean([len(planner.neighbour_discs(obs, k, now)[0]) for k in range(n)])
    print(f"{a.scenario}: {n} UAVs, {a.comms}, after {now:g} s; posed per agent {posed:.1f}; "
          "ms per agent (CPU clock) " + ", ".join(f"{k} {v:.3f}" for k, v in best.items())
          + f", together {sum(best.values()):.3f}; load {os.getloadavg()[0]:.1f}", flush=True)


if __name__ == "__main__":
    main()
