"""The exact squared-distance assignment (the world's first assignment, the set-up of a
record-size run) of two source trees side by side: seconds, CPU seconds and the sum.

    python benchmarks/assignment_record.py --trees /tmp/before-assign/src,src \\
        --cases grid:2000,grid:5000,grid:10000,show:16000 --repeat 3

Each measurement runs in a fresh process with PYTHONPATH set to one tree, the trees taking
turns within each repeat (so both see the same load); the instance is the one
`benchmarks/scale_record.py` flies (`grid`: a 2D grid at 2 m expanding into a 4 m grid
rotated 30 degrees; `show`: a 3D block at 3 m to a sphere, `benchmarks/record_show.py`).
Before the timed call each process assigns a 600-UAV case on the sparse path, so that
numba's cached machine code is loaded and not counted. `--sparse` forces the sparse path
at every size (`dense_up_to=0`; by default 2,000 UAVs is dense: `DENSE_UP_TO`). The table
gives the median of the repeats, the sums (equal when both are exact optima), and the load
average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, time
sys.path.insert(0, {here!r})
import numpy as np
from eospp.problem.assignment import assign_targets
from scale_record import _scenario

rng = np.random.default_rng(0)
assign_targets(rng.uniform(0, 50, (600, 2)), rng.uniform(0, 50, (600, 2)), squared=True,
               dense_up_to=0)
scenario = _scenario({n}, {kind!r}, 1)
start, targets = scenario.start_positions(), scenario.leg_positions()[0]
kwargs = {{"dense_up_to": 0}} if {sparse} else {{}}
wall, cpu = time.perf_counter(), time.process_time()
a = assign_targets(start, targets, squared=True, **kwargs)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
d = start - targets[a]
print(json.dumps({{"wall_s": wall, "cpu_s": cpu, "sum": float(np.einsum("ij,ij->", d, d)),
                  "permutation": bool(len(np.unique(a)) == len(a))}}))
"""


def measure(tree: str, kind: str, n: int, sparse: bool) -> dict:
    env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve())}
    code = CHILD.format(here=str(HERE), n=n, kind=kind, sparse=sparse)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", default="src", help="source trees, comma-separated")
    parser.add_argument("--cases", default="grid:2000,grid:5000,grid:10000,show:16000")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sparse", action="store_true")
    parser.add_argument("--out", help="write the measurements as JSON here")
    args = parser.parse_args()
    trees = args.trees.split(",")
    cases = [(c.split(":")[0], int(c.split(":")[1])) for c in args.cases.split(",")]
    load = [os.getloadavg()[0]]
    rows = []
    for kind, n in cases:
        runs: dict[str, list[dict]] = {t: [] for t in trees}
        for _ in range(args.repeat):
            for tree in trees:
                runs[tree].append(measure(tree, kind, n, args.sparse))
        load.append(os.getloadavg()[0])
        rows.append({"kind": kind, "n": n, "runs": runs})
    print(f"load average {' -> '.join(f'{x:.1f}' for x in load)}, {os.cpu_count()} CPUs, "
          f"median of {args.repeat}")
    print("\n| case | " + " | ".join(f"{t}: s (CPU s)" for t in trees) + " | sums |")
    print("|---" * (len(trees) + 2) + "|")
    for row in rows:
        cells = []
        sums = set()
        for tree in trees:
            r = row["runs"][tree]
            cells.append(f"{statistics.median(x['wall_s'] for x in r):.2f} "
                         f"({statistics.median(x['cpu_s'] for x in r):.2f})")
            sums.update(f"{x['sum']:.6f}" for x in r)
        same = "equal" if len(sums) == 1 else "differ: " + ", ".join(sorted(sums))
        print(f"| {row['kind']} {row['n']:,} | " + " | ".join(cells) + f" | {same} |")
    if args.out:
        Path(args.out).write_text(json.dumps({"load": load, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
