"""Paper ES throughput of two source trees, interleaved: a before/after of a change.

Each round runs, in a fresh subprocess per tree, the paper ES on the paper's first planning
step for G generations and reads its generations per CPU second; rounds alternate the trees,
so the machine's load falls on both alike. Prints the best of the rounds for each and the
ratio after / before.

    git worktree add /tmp/before <REV>
    python benchmarks/es_before_after.py --before /tmp/before/src --after src [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

PROGRAM = """
import numpy as np
from eospp.bench.common import clock, paper_problem
from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig, MixedIntegerES
problem = paper_problem()
es = MixedIntegerES(ESConfig(), n_levels=len(problem.speed_levels))
es.minimize(problem, Budget(generations=50), np.random.default_rng(0))  # compile / load
t = clock()
result = es.minimize(problem, Budget(generations={generations}), np.random.default_rng(0))
print(result.nit / (clock() - t))
"""


def rate(source: str, generations: int) -> float:
    """Generations per CPU second of the paper ES with eospp imported from `source`."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(source)}
    out = subprocess.run([sys.executable, "-c", PROGRAM.format(generations=generations)],
                         env=env, capture_output=True, text=True, check=True).stdout
    return float(out.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ folder of the old tree")
    parser.add_argument("--after", default="src", help="the src/ folder of the new tree")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--generations", type=int, default=3000)
    args = parser.parse_args()
    best = {"before": 0.0, "after": 0.0}
    for _ in range(args.rounds):
        for key in ("before", "after"):
            best[key] = max(best[key], rate(getattr(args, key), args.generations))
    print(f"paper ES, generations per CPU second (best of {args.rounds} interleaved rounds)")
    print(f"  before ({args.before}): {best['before']:,.0f}")
    print(f"  after  ({args.after}): {best['after']:,.0f}")
    print(f"  ratio after / before: {best['after'] / best['before']:.3f}")


if __name__ == "__main__":
    main()
