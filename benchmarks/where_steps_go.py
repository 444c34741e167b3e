"""Where a run's steps above the makespan bound go: one generated family instance (or with
`--builtin`, a built-in scenario at `--seed`) flown by the default planner at a counted
budget, then per UAV (the last arrivers first) its arrival step, its path against its
geodesic way (both in top-speed steps s_max τ), the steps it flew below top speed and
hovered, and how long it took from two steps out to arrival; the filling's phases (in
order, expand, contract, formed) with the step each began; with `--cross y=30` the steps
at which the UAVs first crossed that line (a door's), in order; with `--no-filling` the
same run with the filling switched off (what it costs or saves).

    PYTHONPATH=src python benchmarks/where_steps_go.py FAMILY K [--generations 20]
        [--planner eospp] [--last 4]
    PYTHONPATH=src python benchmarks/where_steps_go.py doorway --builtin --cross y=30
"""

from __future__ import annotations

import argparse

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners import filling
from eospp.results.makespan import _static_field
from eospp.results.metrics import result_summary
from eospp.scenario import builtin_scenario
from eospp.scenario.families import generate
from eospp.world.loop import run

PHASES = {filling.EXPAND: "expand", filling.CONTRACT: "contract", filling.FORMED: "formed",
          getattr(filling, "ORDERED", -1): "in order"}  # (a tree from before the in-order
# filling has no ORDERED)


def traced_phases() -> list[tuple[int, ...]]:
    """Wrap `Filling.step` in this process so that each call appends its clusters' phases
    (an empty tuple: no cluster) to the list returned."""
    trace: list[tuple[int, ...]] = []
    step = filling.Filling.step

    def traced(self, problem, state, deadline=None, shift=None):
        out = step(self, problem, state, deadline, shift)
        trace.append(tuple(c.phase for c in out[2].clusters))
        return out

    filling.Filling.step = traced
    return trace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("family")
    parser.add_argument("k", type=int, nargs="?", default=0,
                        help="the instance (eospp scenarios generate --seed 0)")
    parser.add_argument("--builtin", action="store_true", help="FAMILY names a built-in")
    parser.add_argument("--seed", type=int, default=0, help="the run's seed")
    parser.add_argument("--cross", help="AXIS=VALUE, e.g. y=30: when each UAV first crosses")
    parser.add_argument("--no-filling", action="store_true", help="the filling switched off")
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--planner", default="eospp")
    parser.add_argument("--last", type=int, default=4, help="UAVs listed, last arrivers first")
    args = parser.parse_args()
    trace = traced_phases()
    if args.no_filling:
        filling.tight_clusters = lambda problem: []
    scenario = builtin_scenario(args.family) if args.builtin else list(
        generate(args.family, args.k + 1, 0))[args.k][1]
    r = run(scenario, args.planner, seed=args.seed, budget=Budget(generations=args.generations))
    s = result_summary(r)
    print(f"{s['scenario']}: {s['outcome']} in {s['steps']} steps, makespan bound "
          f"{s['makespan_lower_bound']}, congestion bound {s['congestion_lower_bound']}, "
          f"{s['safety_violations']} safety violations")
    p = r.positions  # (T + 1, N, 2) m
    goal = r.assignment[-1]
    start = p[0]
    field = _static_field(r, start) if r.dimension == 2 else None
    geodesic = (field.cost_to_go_one(start, goal) if field is not None
                else np.linalg.norm(r.target_points[goal] - start, axis=1))  # (N,) m
    gap = np.linalg.norm(p - r.target_points[goal][None], axis=2)  # (T + 1, N) m
    top = r.s_max * r.tau  # m a step
    moves = np.linalg.norm(np.diff(p, axis=0), axis=2)  # (T, N) m

    def last_step_above(limit: float, i: int) -> int:
        above = np.flatnonzero(gap[:, i] > limit)
        return int(above.max()) + 1 if len(above) else 0

    arrive = np.array([last_step_above(r.arrival_tolerance, i) for i in range(p.shape[1])])
    for i in np.argsort(-arrive, kind="stable")[:args.last]:
        a = arrive[i]
        print(f"  UAV {i}: arrives at step {a}; geodesic {geodesic[i] / top:.1f} steps, path "
              f"{moves[:a, i].sum() / top:.1f}; below top speed {(moves[:a, i] < 0.99 * top).sum()}"
              f", hovering {(moves[:a, i] < 1e-9).sum()}; the last two steps' way in "
              f"{a - last_step_above(2.0 * top, i)} steps")
    print(f"  mean arrival step {arrive.mean():.1f}")
    begun, last = [], None
    for t, phases in enumerate(trace):
        if phases and phases != last:
            begun.append(f"step {t}: " + ", ".join(PHASES[q] for q in phases))
        last = phases
    print("  filling: " + ("; ".join(begun) if begun else "no tight cluster"))
    if args.cross:
        axis, value = args.cross.split("=")
        c = p[:, :, "xyz".index(axis)]  # (T + 1, N) m
        side = np.sign(c - float(value))
        crossed = side != side[:1]
        when = np.where(crossed.any(axis=0), np.argmax(crossed, axis=0), -1)
        print(f"  crossing {args.cross} at steps: " + " ".join(map(str, np.sort(when))))


if __name__ == "__main__":
    main()
