"""Mixed swarm runs: success, steps and the swept minimum separation per pair class against
what each class pair needs (docs/three-dimensions.md, "Mixed swarms").

    python benchmarks/mixed_swarm.py [--preset guided] [--generations G] [--seeds 5]

Flies the `mixed` built-in (6 small fast UAVs, 6 large slow ones, a blocking obstacle) with
EOSPP; without --generations the budget is the default wall clock (τ), so steps may vary
with the machine's load. Prints one line per seed.
"""

from __future__ import annotations

import argparse

import numpy as np

from eospp.geometry.distance import min_distance_over_step
from eospp.observation import required_separation
from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import run

CLASS_PAIRS = ((0, 0, "small-small"), (0, 1, "small-large"), (1, 1, "large-large"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="guided", choices=("paper", "fast", "guided"))
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    sc = builtin_scenario("mixed").with_planner(preset=args.preset)
    budget = None if args.generations is None else Budget(generations=args.generations)
    radii, cls = sc.uav_radii(), sc.class_index()
    i, j = np.triu_indices(sc.size, k=1)
    need = required_separation(radii[i], radii[j])
    for seed in range(args.seeds):
        result = run(sc, "eospp", seed=seed, budget=budget)
        m = compute_metrics(result)
        rel = result.positions[:, i] - result.positions[:, j]  # (T + 1, K, 2) m
        swept = min_distance_over_step(rel[:-1], rel[1:] - rel[:-1]).min(axis=0)
        pairs = []
        for a, b, name in CLASS_PAIRS:
            mask = ((cls[i] == a) & (cls[j] == b)) | ((cls[i] == b) & (cls[j] == a))
            pairs.append(f"{name} {swept[mask].min():.3f} m (needs {need[mask][0]:.1f})")
        speed = np.linalg.norm(np.diff(result.positions, axis=0), axis=2) / result.tau
        print(f"seed {seed}: {result.outcome}, {result.steps} steps (bound "
              f"{m.lower_bound_steps}), {m.safety_violations} violations, clearance "
              f"{m.min_clearance:.2f} m; " + "; ".join(pairs)
              + f"; top speed flown: fast {speed[:, cls == 0].max():.2f}, slow "
              f"{speed[:, cls == 1].max():.2f} m/s; plan p99 {m.plan_time_ms_p99:.0f} ms",
              flush=True)


if __name__ == "__main__":
    main()
