"""Fly planners on procedurally generated scenario families and write a table per family.

For each family (`eospp scenarios generate --list`) it writes K instances
(`eospp scenarios generate FAMILY --count K --seed S`), flies every planner on each through
`eospp compare` (one run an instance, the same seeds for every planner), and prints a
Markdown table: per family and planner, success (of K), runs with safety violations,
mean steps of the successful runs, their mean ratio to the makespan bound, the mean
congestion bound over the instances flown (a flow cut, `eospp.results.bounds`) and the
successful runs' mean ratio to the larger of the two bounds. A run recorded before the
congestion bound existed (a resumed sweep) has it computed from its trajectory file.

    python benchmarks/families.py [--families all] [--count 20] [--seed 0]
        [--planners eospp,orca,cbf,nav-hrvo] [--generations G | --budget-ms MS]
        [--workers 2] [--out out/families] [--rebound]

A planner that does not fly a family (2D-only peers on the 3D families) is n/a there.
With --rebound the makespan bound is this tree's (`makespan_lower_bound` of each run's
trajectory file), not the one the flying tree recorded: runs flown by another tree, resumed
with --out at its directory, judged by today's bound.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
from pathlib import Path

from eospp.results.bounds import congestion_lower_bound
from eospp.results.makespan import makespan_lower_bound
from eospp.results.storage import load_result
from eospp.scenario.families import FAMILIES


def eospp(*args: str) -> None:
    subprocess.run([sys.executable, "-c", "import sys; from eospp.cli import main; "
                    "sys.exit(main(sys.argv[1:]))", *args], check=True)


def bounds(row: dict[str, str], runs: Path, rebound: bool = False) -> tuple[int, int]:
    """The run's makespan and congestion bounds (steps), the latter from its trajectory
    file when runs.csv lacks it; rebound: the makespan bound from the trajectory file too
    (this tree's)."""
    name = f"{row['scenario']}__{row['planner']}__{int(row['run']):03d}-{row['seed']}.npz"
    makespan = makespan_lower_bound(load_result(runs / name)) if rebound \
        else int(row["makespan_lower_bound"])
    if row.get("congestion_lower_bound"):
        return makespan, int(row["congestion_lower_bound"])
    return makespan, congestion_lower_bound(load_result(runs / name))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="all")
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planners", default="eospp,orca,cbf,nav-hrvo")
    parser.add_argument("--generations", type=int)
    parser.add_argument("--budget-ms", type=float)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="out/families")
    parser.add_argument("--dynamics", action="store_true")
    parser.add_argument("--wind", action="store_true")
    parser.add_argument("--rebound", action="store_true",
                        help="the makespan bound of this tree, from each trajectory file")
    args = parser.parse_args()
    families = list(FAMILIES) if args.families == "all" else args.families.split(",")
    out = Path(args.out)
    budget = (["--generations", str(args.generations)] if args.generations is not None else
              ["--budget-ms", str(args.budget_ms)] if args.budget_ms is not None else [])
    variant = (["--dynamics"] if args.dynamics else []) + (["--wind"] if args.wind else [])
    rows = []
    for family in families:
        files = out / "scenarios" / family
        eospp("scenarios", "generate", family, "--count", str(args.count), "--seed",
              str(args.seed), "--out", str(files), *variant)
        sweep = out / "runs" / family
        eospp("compare", "--planners", args.planners, "--scenarios",
              ",".join(str(p) for p in sorted(files.glob("*.toml"))), "--runs", "1",
              "--workers", str(args.workers), "--out", str(sweep), "--resume", *budget)
        records = list(csv.DictReader((sweep / "runs.csv").open()))
        for planner in args.planners.split(","):
            mine = [r for r in records if r["planner"] == planner]
            if not mine:
                rows.append((family, planner, "n/a", "", "", "", "", ""))
                continue
            won = [r for r in mine if r["success"] == "true"]
            unsafe = sum(int(r["safety_violations"] or 0) > 0 for r in mine)
            steps = statistics.mean(int(r["steps"]) for r in won) if won else None
            both = [(int(r["steps"]), *bounds(r, sweep / "runs", args.rebound)) for r in won]
            ratio = statistics.mean(s / m for s, m, _ in both if m) if both else None
            flown = [bounds(r, sweep / "runs")[1] for r in mine if r["outcome"] != "error"]
            congestion = statistics.mean(flown) if flown else None
            larger = statistics.mean(s / max(m, c) for s, m, c in both if max(m, c)) \
                if both else None
            rows.append((family, planner, f"{len(won)}/{len(mine)}", str(unsafe),
                         f"{steps:.1f}" if steps is not None else "–",
                         f"{ratio:.2f}" if ratio is not None else "–",
                         f"{congestion:.1f}" if congestion is not None else "–",
                         f"{larger:.2f}" if larger is not None else "–"))
    print("| family | planner | success | runs with violations | mean steps | steps / "
          "makespan bound | congestion bound | steps / larger bound |\n"
          "|---|---|---|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
