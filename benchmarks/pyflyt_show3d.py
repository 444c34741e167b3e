"""A 3D show on PyFlyt quadrotors: tests/problem/test_dynamics3d.py's show (a 3 x 3 take-off
grid, a 3 x 3 square at 15 m held 2 s, the landing on the homes, `[show] max_acceleration`
= 2 m/s², τ = 1 s) on `--plant pyflyt`, with the square's spacing as given (7 m, the
test's) or wider, seed 0, `--generations 2`.

    PYTHONPATH=src python benchmarks/pyflyt_show3d.py [--spacing 7,8] [--max-steps 400]
        [--twin]

`--twin` flies the kinematic plant instead, with the limits the planner plans with on
PyFlyt (`world.plants.planning_limits`: d_uav and d_obs + 0.25 m).

Prints per spacing: outcome, steps, steps a leg, each drone's distance to its nearest
square point at the end of the square's leg (if it ended, else at step 100 or the last),
the holds' drift and speed (the safety report's `holds`), and the safety report's
failures.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

import eospp
from eospp.cli.run import show_limits
from eospp.results.export import show_safety
from eospp.scenario import PlantKind, parse_scenario
from eospp.world.plants import planning_limits

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "problem"))
from test_dynamics3d import SHOW  # the test's scenario, one copy

SQUARE = "spacing = 7.0\ncenter = [30.0, 30.0, 15.0]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing", default="7,8")
    parser.add_argument("--max-steps", type=int, default=400)
    parser.add_argument("--twin", action="store_true")
    args = parser.parse_args()
    assert SQUARE in SHOW
    for spacing in map(float, args.spacing.split(",")):
        sc = parse_scenario(SHOW.replace(SQUARE, SQUARE.replace("7.0", f"{spacing:.1f}")))
        sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, kind=PlantKind.PYFLYT),
                                 run=dataclasses.replace(sc.run, max_steps=args.max_steps))
        if args.twin:
            sc = dataclasses.replace(sc, plant=dataclasses.replace(
                sc.plant, kind=PlantKind.KINEMATIC), limits=planning_limits(sc.limits, sc.plant))
        r = eospp.run(sc, "eospp", seed=0, budget=eospp.Budget(generations=2))
        report = show_safety(r, show_limits(sc))
        square = sc.leg_positions()[1]
        legs = r.legs()
        flown = np.flatnonzero(legs == 1)  # the square's steps
        at = int(flown[-1]) + 1 if len(flown) and (legs > 1).any() else min(100, r.steps)
        off = np.linalg.norm(r.positions[at][:, None] - square[None], axis=2).min(axis=1)
        holds = [(h["leg"], round(h["max_drift"], 4), round(h["max_speed"], 4))
                 for h in report["holds"]["holds"]]
        print(f"spacing {spacing:g} m: {r.outcome} after {r.steps} steps, steps a leg "
              f"{np.bincount(r.legs()).tolist()}, off the square at step {at} "
              f"{np.round(off, 3).tolist()} m, holds (leg, drift m, speed m/s) {holds}, "
              f"failures {report['failures']}", flush=True)


if __name__ == "__main__":
    main()
