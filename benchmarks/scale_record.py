"""Record-size swarms planned offline: what each part of a run costs against N, and how it
grows (docs/performance.md, "Record-size swarms").

    PYTHONPATH=src python benchmarks/scale_record.py                  # 1,000 and 2,000, full
    PYTHONPATH=src python benchmarks/scale_record.py --sizes 1000,2000,5000,10000,16000 \\
        --max-steps 12 --out scale-record.json                       # the full table
    PYTHONPATH=src python benchmarks/scale_record.py --kind show --sizes 16000 --max-steps 5
    PYTHONPATH=src python benchmarks/scale_record.py --sizes 10000 --max-steps 3 --profile P
    PYTHONPATH=src python benchmarks/scale_record.py --straight --kind show --sizes 16000

Each size flies in a fresh process (its own peak RSS), offline (`[run] offline`: the
preset's counted stopping rule, no clock), seed 0, default planner. `--kind grid` (default):
a 2D grid at 2 m expanding into a 4 m grid rotated 30 degrees (scale-1000's layout at any
N); `--kind show`: a 3D block at 3 m to a sphere at 3 m spacing (`benchmarks/record_show.py`).
Columns: set-up (the world's first assignment), plan time per step p50 / p99 / max, total
offline wall time (set-up, every step, the metrics), steps / makespan bound (of the steps
flown: with --max-steps a run stops early, "timeout"), the share of UAVs home, peak RSS; then
each part's seconds per step (set-up and metrics: per run) and its growth exponent, the slope
of log time against log N (least squares over the sizes run, and over those from
FIT_FROM = 2,000 on): 1 is linear, 2 quadratic. The
parts: `reassign` (the planner's assignment re-solve and swaps), `problem` (the step problem,
its pair list), `straight` (the straight stage: which UAVs fly provable straight lines;
"searched UAVs a step" is the mean of the others, the JSON's `straight_uavs` each step's
count), `filling`, `guide` (guidance fields and anchors), `give_way` (the cheap
layer's conflicts), `coevolution` (the search), `world` (the executed-motion checks), and
`metrics` with its `bounds` (the lower bounds). --profile DIR writes a cProfile of each
size's run there (`python -m pstats DIR/N.prof`). --straight flies nothing: it counts the
UAVs whose synchronised straight lines after CAPT's assignment conflict (the ones a
straight stage leaves to the search at its first step, `eospp.problem.straight`) and times
it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

PARTS = ("setup", "reassign", "problem", "straight", "filling", "guide", "give_way",
         "coevolution", "world", "metrics", "bounds")
PER_RUN = ("setup", "metrics", "bounds")  # the other parts are per step
FIT_FROM = 2000  # UAVs: the second exponent fits only the sizes from here


def grid_scenario(n: int, max_steps: int):
    """scale-1000's layout for n UAVs: a rows x cols grid at 2 m (rows x cols = n, as
    square as n allows) to the same grid at 4 m rotated 30 degrees."""
    from eospp.scenario.reader import scenario_from_dict

    rows = max(r for r in range(1, math.isqrt(n) + 1) if n % r == 0)
    cols = n // rows
    side = 4.0 * max(rows, cols) * 1.5 + 100.0
    c = [side / 2.0, side / 2.0]
    grid = {"kind": "grid", "rows": rows, "cols": cols, "center": c}
    return scenario_from_dict({
        "name": f"grid-{n}", "workspace": {"bounds": [[0.0, side], [0.0, side]]},
        "swarm": {"start": {**grid, "spacing": 2.0},
                  "target": {**grid, "spacing": 4.0, "rotation": 30.0}},
        "limits": {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, 2.0], "d_uav": 1.5,
                   "d_obs": 1.0},
        "run": {"max_steps": max_steps, "offline": True}})


def straight_layer(n: int, kind: str) -> dict:
    """How many UAVs need the search: the synchronised straight lines of the world's first
    assignment (CAPT's squared distances) checked pair by pair (`eospp.problem.straight`)."""
    from eospp.problem.assignment import assign_targets
    from eospp.problem.straight import needs_search

    scenario = _scenario(n, kind, 1)
    start, targets = scenario.start_positions(), scenario.leg_positions()[0]
    t0 = time.perf_counter()
    goal = targets[assign_targets(start, targets, squared=True)]
    t1 = time.perf_counter()
    search = needs_search(start, goal, scenario.limits.d_uav)
    t2 = time.perf_counter()
    return {"n": n, "kind": kind, "assign_s": t1 - t0, "check_s": t2 - t1,
            "need_search": int(search.sum()), "share": float(search.mean())}


def _scenario(n: int, kind: str, max_steps: int):
    if kind == "show":
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from record_show import show_scenario

        return show_scenario(n, max_steps)
    return grid_scenario(n, max_steps)


def child(n: int, kind: str, max_steps: int, profile: str | None) -> dict:
    """One offline run of n UAVs in this process, every part timed."""
    import resource

    import numpy as np

    from eospp.optimizers import coevolution
    from eospp.planners import eospp as eospp_planner
    from eospp.planners import fallback, filling, guided
    from eospp.planners.stages import straight
    from eospp.results import metrics
    from eospp.world import loop

    spent = dict.fromkeys(PARTS, 0.0)

    def timed(owner, name, part):
        inner = getattr(owner, name)

        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                spent[part] += time.perf_counter() - t0
        setattr(owner, name, wrapper)

    timed(loop.World, "__init__", "setup")
    timed(loop.World, "step", "world")
    timed(guided.GuidedStages, "reassign", "reassign")
    timed(eospp_planner.EOSPPPlanner, "problem", "problem")
    timed(filling.Filling, "step", "filling")
    timed(straight.Straight, "step", "straight")
    flying: list[int] = []  # each step's straight-liners
    split = straight.Straight.step

    def counted(self, *args, **kwargs):
        lines, state = split(self, *args, **kwargs)
        flying.append(0 if lines is None else lines.count)
        return lines, state
    straight.Straight.step = counted
    timed(guided.GuidedStages, "guide", "guide")
    timed(fallback, "give_way", "give_way")
    timed(coevolution.CoevolutionOptimizer, "minimize", "coevolution")
    timed(metrics, "lower_bounds", "bounds")
    timed(metrics, "makespan_lower_bound", "bounds")
    scenario = _scenario(n, kind, max_steps)
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    t0 = time.perf_counter()
    result = loop.run(scenario, "eospp", seed=0)
    t1 = time.perf_counter()
    m = metrics.compute_metrics(result)
    spent["metrics"] = time.perf_counter() - t1
    total = time.perf_counter() - t0
    if prof is not None:
        prof.disable()
        Path(profile).mkdir(parents=True, exist_ok=True)
        prof.dump_stats(str(Path(profile) / f"{kind}-{n}.prof"))
    plan = np.asarray(result.plan_time) * 1000.0
    way = result.positions[-1] - result.target_points[result.assignment[-1]]
    home = float(np.mean(np.linalg.norm(way, axis=1) <= result.arrival_tolerance))
    steps = max(result.steps, 1)
    return {"n": n, "kind": kind, "outcome": str(result.outcome), "steps": result.steps,
            "makespan_lower_bound": m.makespan_lower_bound, "home": home,
            "safety_violations": m.safety_violations,
            "generations": float(np.mean(result.generations)) if result.steps else 0.0,
            "straight_uavs": flying, "searched_uavs_mean": float(
                n - np.mean(flying)) if flying else float(n),
            "setup_s": spent["setup"], "plan_ms_p50": float(np.percentile(plan, 50)),
            "plan_ms_p99": float(np.percentile(plan, 99)), "plan_ms_max": float(plan.max()),
            "plan_s": float(plan.sum() / 1000.0), "total_s": total,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "parts": {p: (spent[p] if p in PER_RUN else spent[p] / steps) for p in PARTS}}


def growth(rows: list[dict], key) -> float | None:
    """Slope of log(key(row)) against log(n), least squares; None with fewer than two
    sizes or a zero time."""
    pts = [(math.log(r["n"]), math.log(key(r))) for r in rows if key(r) > 0.0]
    if len(pts) < 2 or len({x for x, _ in pts}) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    return (sum((x - mx) * (y - my) for x, y in pts)
            / sum((x - mx) ** 2 for x, _ in pts))


def table(rows: list[dict]) -> str:
    out = ["| N | outcome | steps / makespan bound | home | violations | generations a step "
           "| searched UAVs a step | set-up (s) | plan p50 / p99 / max (ms) "
           "| total offline wall (s) | peak RSS (MB) |", "|---" * 11 + "|"]
    for r in rows:
        searched = r.get("searched_uavs_mean")
        out.append(f"| {r['n']:,} | {r['outcome']} | {r['steps']} / "
                   f"{r['makespan_lower_bound']} | {100 * r['home']:.0f} % | "
                   f"{r['safety_violations']} | {r['generations']:.1f} | "
                   f"{'–' if searched is None else f'{searched:,.0f}'} | "
                   f"{r['setup_s']:.1f} | {r['plan_ms_p50']:,.0f} / {r['plan_ms_p99']:,.0f} / "
                   f"{r['plan_ms_max']:,.0f} | {r['total_s']:,.1f} | {r['peak_rss_mb']:,.0f} |")
    upper = [r for r in rows if r["n"] >= FIT_FROM]

    def exponents(key) -> str:
        return " | ".join("–" if e is None else f"{e:.2f}"
                          for e in (growth(rows, key), growth(upper, key)))

    out += ["", "| part | " + " | ".join(f"{r['n']:,}" for r in rows)
            + f" | growth exponent | from {FIT_FROM:,} |", "|---" * (len(rows) + 3) + "|"]
    for p in PARTS:
        unit = "s a run" if p in PER_RUN else "ms a step"
        scale = 1.0 if p in PER_RUN else 1000.0
        out.append(f"| {p} ({unit}) | " + " | ".join(
            f"{scale * r['parts'].get(p, 0.0):,.{2 if p in PER_RUN else 0}f}" for r in rows)
            + f" | {exponents(lambda r, p=p: r['parts'].get(p, 0.0))} |")
    for label, key in (("plan p50 (ms a step)", lambda r: r["plan_ms_p50"]),
                       ("peak RSS (MB)", lambda r: r["peak_rss_mb"])):
        out.append(f"| {label} | " + " | ".join(f"{key(r):,.0f}" for r in rows)
                   + f" | {exponents(key)} |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,2000",
                        help="comma-separated swarm sizes (default 1000,2000)")
    parser.add_argument("--kind", choices=("grid", "show"), default="grid")
    parser.add_argument("--max-steps", type=int, default=500,
                        help="steps each run may fly (default 500: to the end)")
    parser.add_argument("--profile", metavar="DIR", help="write a cProfile of each run")
    parser.add_argument("--out", metavar="FILE.json")
    parser.add_argument("--table", metavar="FILE.json",
                        help="print the tables of an earlier --out file, running nothing")
    parser.add_argument("--straight", action="store_true",
                        help="fly nothing: how many UAVs of each size need the search "
                             "(their synchronised straight lines conflict), and its cost")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    a = parser.parse_args()
    if a.child is not None:
        print(json.dumps(straight_layer(a.child, a.kind) if a.straight
                         else child(a.child, a.kind, a.max_steps, a.profile)))
        return
    if a.table:
        saved = json.loads(Path(a.table).read_text())
        print(f"{saved['kind']}, offline, max {saved['max_steps']} steps, load average "
              f"{' -> '.join(f'{x:.1f}' for x in saved['load'])}\n")
        print(table(saved["rows"]))
        return
    sizes = [int(s) for s in a.sizes.split(",")]
    rows = []
    load = [os.getloadavg()[0]]
    for n in sizes:
        argv = [sys.executable, __file__, "--child", str(n), "--kind", a.kind,
                "--max-steps", str(a.max_steps)] + (["--profile", a.profile] if a.profile
                                                    else []) + (["--straight"] if a.straight
                                                                else [])
        done = subprocess.run(argv, capture_output=True, text=True, check=True)
        rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
        load.append(os.getloadavg()[0])
        if a.straight:
            r = rows[-1]
            print(f"| {n:,} | {r['need_search']:,} ({100 * r['share']:.1f} %) | "
                  f"{r['assign_s']:.1f} | {r['check_s']:.2f} |", flush=True)
            continue
        print(f"N = {n:,}: {rows[-1]['total_s']:.1f} s", file=sys.stderr, flush=True)
    if a.straight:
        print(f"({a.kind}; columns: N, UAVs needing the search, assignment s, check s; load "
              f"{' -> '.join(f'{x:.1f}' for x in load)})")
        return
    print(f"{a.kind}, offline, max {a.max_steps} steps, load average "
          f"{' -> '.join(f'{x:.1f}' for x in load)}, {os.cpu_count()} CPUs\n")
    print(table(rows))
    if a.out:
        Path(a.out).write_text(json.dumps({"kind": a.kind, "max_steps": a.max_steps,
                                           "load": load, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
