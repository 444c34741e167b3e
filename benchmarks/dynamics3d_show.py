"""A 3D show under an acceleration limit: show-1000-3d's settings at a fiftieth of its size
(20 drones: a 4 x 5 home grid, the sphere, a 2 x 2 x 5 block, a 4 x 5 carpet, the landing
on the homes), with `[show] max_acceleration` = 2 m/s² (the planner's and the plant's
limit: its levels could change the velocity by 3.8 m/s² a step) and, beside it, the same
show at the built-in's 4 m/s² (no limit binds).

    python benchmarks/dynamics3d_show.py [--generations 2] [--planners eospp,eospp:fast]
        [--show small|show-takeoff-landing]

`--show show-takeoff-landing` flies that built-in (100 drones, τ = 0.5 s, 0.95 m/s: its
levels could change the velocity by 3.8 m/s² a step) the same two ways instead.

Prints per run: success, steps, the show safety report's violations and its largest
acceleration (|Δv|/τ of the flown samples and the touch-down) and speeds, the largest
acceleration read back from the exported CSV (0.1 mm positions), how near its own home
each drone's flight ends and the CSV's last point (after the touch-down) is, the
planning time per step (p50, ms; counted budget, so the flight does not depend on it) and
the steps each leg took (take-off, the formations, the descent to the take-off altitude
above the homes, the way down to them).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

import eospp
from eospp.cli.run import show_limits
from eospp.results.export import export_run, read_csv_dir, show_safety
from eospp.scenario import builtin_scenario
from eospp.scenario.model import show_dynamics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "problem"))
from test_dynamics3d import twenty_drone_show  # the test's show, one copy


def with_limit(sc, max_acceleration: float):
    """The scenario with its [show] max_acceleration set and the acceleration limit it
    implies (`show_dynamics`)."""
    show = dataclasses.replace(sc.show, max_acceleration=max_acceleration)
    return dataclasses.replace(sc, show=show, limits=dataclasses.replace(
        sc.limits, dynamics=show_dynamics(show, sc.limits)))


def read_back(result, sc) -> tuple[float, float]:
    """The exported CSV (with the show's limits, as `eospp run` writes it) read back: its
    largest |Δv|/τ, from and to rest, m/s², and how far its last points are from the
    homes at most, m."""
    tau = sc.limits.tau
    with tempfile.TemporaryDirectory() as tmp:
        export_run(result, tmp, "csv", limits=show_limits(sc))
        xyz = read_csv_dir(Path(tmp) / "csv").positions
    vel = np.diff(xyz, axis=0) / tau
    rest = np.zeros((1, *vel.shape[1:]))
    acc = float((np.linalg.norm(np.diff(np.concatenate([rest, vel, rest]), axis=0), axis=2)
                 / tau).max())
    return acc, float(np.linalg.norm(xyz[-1] - sc.start_positions(), axis=1).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=2)
    parser.add_argument("--planners", default="eospp,eospp:fast")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--show", default="small", choices=("small", "show-takeoff-landing"))
    args = parser.parse_args()
    for accel in (2.0, 4.0):
        sc = twenty_drone_show(accel) if args.show == "small" else with_limit(
            builtin_scenario(args.show), accel)
        dyn = sc.limits.dynamics
        print(f"[show] max_acceleration = {accel:g} m/s²: planner's limit "
              f"{'none' if dyn is None else f'{dyn.max_acceleration:.6f} m/s²'}")
        for planner in args.planners.split(","):
            result = eospp.run(sc, planner, seed=args.seed,
                               budget=eospp.Budget(generations=args.generations))
            report = show_safety(result, show_limits(sc))
            checks = report["checks"]
            homes = sc.start_positions()
            own = float(np.linalg.norm(result.positions[-1] - homes, axis=1).max())
            acc, landed = read_back(result, sc)
            print(f"  {planner:11s} success {result.success}, {result.steps} steps, "
                  f"violations {sum(c['violations'] for c in checks.values())}, "
                  f"max acceleration {checks['max_acceleration']['value']:.4f} m/s² "
                  f"(CSV read back {acc:.4f}), "
                  f"speeds {checks['max_horizontal_speed']['value']:.2f} / "
                  f"{checks['max_vertical_speed']['value']:.2f} m/s, min distance "
                  f"{checks['min_distance']['value']:.3f} m, own home within {own:.3f} m "
                  f"(the CSV's last points: {landed:.4f} m), "
                  f"plan p50 {1000 * float(np.median(result.plan_time)):.0f} ms, steps a leg "
                  f"{np.bincount(result.legs()).tolist()}")


if __name__ == "__main__":
    main()
