"""Where a decentralised run's UAV-steps go (docs/decentralised.md, "Where the steps go"):
every plan of every UAV still flying, classed by what it flew, and each UAV's path against
its straight way.

    PYTHONPATH=src python benchmarks/decentralised_steps.py --scenario circle-16 \\
        --comms lossy --seed 0 --generations 10

Classes: `arrived` (within its smallest step of its target), `hold` (a committed hold of
the tie rule), `sidestep` and `evade` (the comms modules' steps), `hover` (no step proven
free), `infeasible flown` (infeasible for an obstacle or a wall only), `feasible hover`,
`slow` (a moving speed level below s_max) and `full`. Prints the run's outcome and steps,
the counts and shares, and per UAV the path over the straight distance and the last step
it moved in. `--trace` prints, per UAV, its class at every step as one letter (`F` full,
`s` slow, `H` hold, `h` hover, `S` sidestep, `E` evade, `i` infeasible flown, `f` feasible
hover, `.` arrived), so one sees when and where a UAV loses its steps. `--windows K`: the
classes per window of K steps (the start, the middle, the end of the flight), beside the
centralised default's UAV-steps on the same seed and budget, classed by the step flown
(full, slower, hover; arrived: within the smallest step of its target).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import numpy as np

from eospp.comms import decentralised
from eospp.comms.model import comms_preset
from eospp.observation import Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.scenario import Scenario, builtin_scenario, load_scenario
from eospp.world.loop import run

LETTERS = {"full": "F", "slow": "s", "hold": "H", "hover": "h", "sidestep": "S",
           "evade": "E", "infeasible flown": "i", "feasible hover": "f", "arrived": "."}


def _kind(planner: decentralised.DecentralisedPlanner, observation: Observation, k: int,
          now: float, plan: Plan, held: bool) -> str:
    if decentralised._settled(observation, k):
        return "arrived"
    if held:
        return "hold"
    for word, kind in (("sidesteps", "sidestep"), ("evades", "evade")):
        if plan.message.startswith(word):
            return kind
    if not plan.feasible:
        return "hover" if plan.speeds[0] == 0.0 else "infeasible flown"
    if plan.speeds[0] == 0.0:
        return "feasible hover"
    return "slow" if plan.speeds[0] < observation.limits.s_max else "full"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="circle-16", help="a built-in's name or a "
                        "TOML file")
    parser.add_argument("--comms", default="lossy")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int, default=10)
    parser.add_argument("--trace", action="store_true", help="every UAV's class per step")
    parser.add_argument("--windows", type=int, default=0, metavar="K",
                        help="the classes per K steps, beside the centralised run's")
    a = parser.parse_args()
    counts: collections.Counter[str] = collections.Counter()
    traces: dict[int, list[str]] = collections.defaultdict(list)
    plan_one = decentralised.DecentralisedPlanner.plan_one

    def counted(self: decentralised.DecentralisedPlanner, observation: Observation, k: int,
                now: float, others: np.ndarray | None = None) -> tuple[Plan, float]:
        held = now < self.hold_end[int(observation.ids()[k])] - 1e-9
        plan, seconds = plan_one(self, observation, k, now, others)
        kind = _kind(self, observation, k, now, plan, held)
        counts[kind] += 1
        traces[int(observation.ids()[k])].append(LETTERS[kind])
        return plan, seconds

    decentralised.DecentralisedPlanner.plan_one = counted  # type: ignore[method-assign]
    scenario = dataclasses.replace(
        load_scenario(a.scenario) if a.scenario.endswith(".toml")
        else builtin_scenario(a.scenario), comms=comms_preset(a.comms))
    result = run(scenario, "eospp-dec", seed=a.seed, budget=Budget(generations=a.generations))
    total = sum(counts.values())
    print(f"{a.scenario} {a.comms} seed {a.seed}: {result.outcome}, {result.steps} steps, "
          f"{total} UAV-steps")
    for kind, n in counts.most_common():
        print(f"  {kind:17s} {n:5d}  {100.0 * n / total:4.1f} %")
    p = result.positions
    path = np.linalg.norm(np.diff(p, axis=0), axis=2).sum(axis=0)
    straight = np.linalg.norm(p[-1] - p[0], axis=1)
    moved = np.linalg.norm(np.diff(p, axis=0), axis=2) > 1e-9
    last = [int(np.flatnonzero(moved[:, i]).max()) + 1 if moved[:, i].any() else 0
            for i in range(p.shape[1])]
    print("  path / straight ", " ".join(f"{x:.2f}" for x in path / np.maximum(straight, 1e-9)))
    print("  last moved      ", " ".join(str(x) for x in last))
    if a.trace:
        for uav in sorted(traces):
            print(f"  {uav:3d} {''.join(traces[uav])}")
    if a.windows:
        _windows(a, scenario, traces, result.steps)
        _outer_to_inner(p[0], traces)


def _outer_to_inner(start: np.ndarray, traces: dict[int, list[str]], groups: int = 5) -> None:
    """The UAVs in `groups` groups by their start's distance from the start formation's
    centre (outermost first): each group's mean hold or hover steps and mean step of its
    first three moving steps in a row (start: (N, D) m, the observed UAVs in id order)."""
    far = np.linalg.norm(start - start.mean(axis=0), axis=1)
    order = np.argsort(-far, kind="stable")
    print(f"  outer to inner, {groups} groups: hold or hover steps per UAV, first moving run")
    for g, members in enumerate(np.array_split(order, groups)):
        held = [sum(c in "Hhf" for c in traces[int(u)]) for u in members]
        runs = []
        for u in members:
            line = "".join(traces[int(u)])
            first = next((i for i in range(len(line)) if all(
                c in "FsSEi" for c in line[i:i + 3]) and len(line[i:i + 3]) == 3), len(line))
            runs.append(first)
        print(f"  group {g} ({len(members)} UAVs, {far[members].min():.1f}-"
              f"{far[members].max():.1f} m out): {np.mean(held):5.1f} {np.mean(runs):5.1f}")


def _windows(a: argparse.Namespace, scenario: Scenario, traces: dict[int, list[str]],
             steps: int) -> None:
    """The UAV-steps of each window of `a.windows` steps by class, decentralised (from the
    traces; a UAV no longer planning counts as arrived) and centralised (from its
    trajectory)."""
    central = run(scenario, "eospp", seed=a.seed, budget=Budget(generations=a.generations))
    lim = scenario.limits
    p = central.positions
    moved = np.linalg.norm(np.diff(p, axis=0), axis=2)  # (T, N) m
    final = central.target_points[central.assignment[-1]]
    smallest = lim.tau * min(v for v in lim.speed_levels if v > 0.0)
    arrived = np.linalg.norm(p[:-1] - final[None], axis=2) <= smallest
    full = lim.s_max * lim.tau - 1e-9
    print(f"  per {a.windows} steps, decentralised (full, slower, sidestep or evade, hold or "
          f"hover, arrived) | centralised, {central.steps} steps (full, slower, hover, "
          "arrived)")
    for lo in range(0, max(steps, central.steps), a.windows):
        hi = lo + a.windows
        row = collections.Counter(c for t in traces.values() for c in t[lo:hi])
        held = sum(row[c] for c in "Hhf")
        done = len(traces) * len(range(lo, min(hi, steps))) - sum(row.values()) + row["."]
        m, r = moved[lo:hi], arrived[lo:hi]
        print(f"  steps {lo:3d}-{hi - 1:3d}: {row['F']:5d} {row['s']:5d} "
              f"{row['S'] + row['E'] + row['i']:5d} {held:5d} {done:5d} | "
              f"{int(((m >= full) & ~r).sum()):5d} "
              f"{int(((m > 1e-9) & (m < full) & ~r).sum()):5d} "
              f"{int(((m <= 1e-9) & ~r).sum()):5d} {int(r.sum()):5d}")


if __name__ == "__main__":
    main()
