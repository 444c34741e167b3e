"""Whether a 3D braking check's verdict depends on the batch it is evaluated in: the fast
preset on 3d-city under `[dynamics] max_acceleration = 1.5, max_vertical_acceleration =
1.0` in the scenario's wind (docs/dynamics.md, "In a wind there is no guarantee"), seed 0,
`--generations 2`. At every step the fallback is asked for (the ES found nothing
feasible), the fallback's candidates (the ES's answer, then `fallback.fixed_set`: hover,
towards and away at each level) are evaluated on the step's problem the first 1, 2, ...
of them at a time, and the violations of the first four printed: equal rows mean a
verdict that does not depend on the batch.

    PYTHONPATH=src python benchmarks/braking_batch.py [--steps 41]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import eospp
from eospp.planners import eospp as paper
from eospp.planners import fallback
from eospp.problem.dynamics import Dynamics
from eospp.scenario import builtin_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=41)
    args = parser.parse_args()
    sc = builtin_scenario("3d-city")
    sc = dataclasses.replace(sc, limits=dataclasses.replace(sc.limits, dynamics=Dynamics(
        1.5, max_vertical_acceleration=1.0)), run=dataclasses.replace(sc.run,
                                                                      max_steps=args.steps))
    choose = fallback.choose

    def showing(problem, levels, headings, deadline=None, elevations=None):
        if deadline is None:  # the warm-up's call
            return choose(problem, levels, headings)
        (towards, up), (away, out) = (fallback.direction_to_targets(problem),
                                      fallback.direction_away_from_threat(problem))
        movable = fallback._movable(problem)
        fl, fh, _ = fallback.fixed_set(problem, towards, away, movable)
        fe = fallback.fixed_set_elevations(problem, up, out, movable)
        cl, ch = np.vstack([levels[None], fl]), np.vstack([headings[None], fh])
        ce = np.vstack([elevations[None], fe])
        for m in (1, 2, 4, 5, len(cl)):
            v = problem.evaluate(cl[:m], ch[:m], ce[:m]).violation
            print(f"  {m:2d} at a time: es, hover, towards 0.75, towards 1.5 -> "
                  f"{np.round(v[:4], 4).tolist()}")
        picked = choose(problem, levels, headings, deadline, elevations)
        print(f"  fallback: {picked.source}, feasible {picked.feasible}")
        return picked

    paper.safe.choose = showing
    try:
        r = eospp.run(sc, "eospp:fast", seed=0, budget=eospp.Budget(generations=2))
    finally:
        paper.safe.choose = choose
    print(f"{r.outcome} after {r.steps} steps; infeasible steps "
          f"{np.flatnonzero(~r.feasible).tolist()}")


if __name__ == "__main__":
    main()
