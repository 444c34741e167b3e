"""The filling threshold (docs/decisions.md, "Filling tight target formations"): steps of the
default planner on scenarios whose target gap is exactly 2 d_uav, with the filling's MARGIN
as given, on seeds 0-2 at a counted budget.

    python benchmarks/filling_margin.py 0.0 narrow-gap,forest
    python benchmarks/filling_margin.py 0.5 narrow-gap,forest
"""

from __future__ import annotations

import argparse

import eospp.planners.filling as filling
from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("margin", type=float, help="m, filling.MARGIN for this run")
    parser.add_argument("scenarios", help="comma-separated built-in names")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--generations", type=int, default=60)
    args = parser.parse_args()
    filling.MARGIN = args.margin
    for name in args.scenarios.split(","):
        steps = []
        for seed in range(args.seeds):
            m = compute_metrics(run(builtin_scenario(name), "eospp", seed=seed,
                                    budget=Budget(generations=args.generations)))
            steps.append(m.steps if m.success else str(m.outcome))
        print(f"MARGIN {args.margin}: {name} {steps}", flush=True)


if __name__ == "__main__":
    main()
