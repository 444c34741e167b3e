"""The goal table of docs/decentralised.md from the runs.csv of `eospp compare` sweeps: the
centralised default (planner eospp, from the first sweep) against eospp-dec on each
network, scenario by scenario.

    PYTHONPATH=src python benchmarks/decentralised_goals.py dec-lossy dec-wifi dec-ideal
    PYTHONPATH=src python benchmarks/decentralised_goals.py --central central dec-lossy
    PYTHONPATH=src python benchmarks/decentralised_goals.py --central central --runs 9 \
        before-lossy dec-lossy     # two versions on the same runs: 0-8 of each scenario

Each argument is a sweep directory whose runs.csv holds eospp-dec runs (and, in the first,
or in the `--central` sweep, the eospp runs); its network is the `--comms` of the sweep's
command (manifest.json). The centralised column counts the seeds some decentralised sweep
flew.
Steps: the mean makespan over the successful runs; × centralised: the decentralised steps
over the centralised ones, summed over the seeds where both succeeded. Violations: steps
with separation < d_uav or clearance < d_obs, summed over runs / runs with any.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def _rows(sweep: Path, runs: int | None) -> list[dict[str, str]]:
    """The sweep's runs.csv rows, only runs 0 .. runs - 1 (None: all)."""
    with open(sweep / "runs.csv", newline="") as f:
        return [r for r in csv.DictReader(f) if runs is None or int(r["run"]) < runs]


def _network(sweep: Path) -> str:
    """The --comms preset of the sweep's first session (its directory name without one)."""
    manifest = json.loads((sweep / "manifest.json").read_text())
    words = manifest["sessions"][0]["command"].split()
    return words[words.index("--comms") + 1] if "--comms" in words else sweep.name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path)
    parser.add_argument("--central", type=Path, default=None,
                        help="the sweep holding the eospp runs (default: the first sweep)")
    parser.add_argument("--runs", type=int, default=None,
                        help="only the runs numbered below this in each sweep (default: all)")
    a = parser.parse_args()
    central: dict[tuple[str, str], dict[str, str]] = {
        (r["scenario"], r["seed"]): r for r in _rows(a.central or a.sweeps[0], a.runs)
        if r["planner"] == "eospp"}
    flown = {(r["scenario"], r["seed"]) for sweep in a.sweeps for r in _rows(sweep, a.runs)
             if r["planner"] == "eospp-dec"}
    scenarios = list(dict.fromkeys(s for s, _ in central))
    head = "| scenario | centralised: success, steps |"
    rule = "|---|---|"
    for sweep in a.sweeps:
        net = _network(sweep)
        head += (f" {net}: success | collisions | violation steps / runs | steps |"
                 " × centralised |")
        rule += "---|---|---|---|---|"
    print(head)
    print(rule)
    for name in scenarios:
        mine = [r for key, r in central.items() if key[0] == name and key in flown]
        ok = [r for r in mine if r["success"] == "true"]
        steps = sum(float(r["steps"]) for r in ok) / max(len(ok), 1)
        line = f"| {name} | {len(ok)}/{len(mine)}, {steps:.1f} |"
        for sweep in a.sweeps:
            runs = [r for r in _rows(sweep, a.runs) if r["planner"] == "eospp-dec"
                    and r["scenario"] == name]
            won = [r for r in runs if r["success"] == "true"]
            hits = sum(r["outcome"] == "collision" for r in runs)
            bad = [int(r["safety_violations"]) for r in runs]
            mean = sum(float(r["steps"]) for r in won) / max(len(won), 1)
            pairs = [(float(r["steps"]), float(central[(name, r["seed"])]["steps"]))
                     for r in won if central.get((name, r["seed"]), {}).get("success")
                     == "true"]
            ratio = (sum(d for d, _ in pairs) / sum(c for _, c in pairs)) if pairs else None
            line += (f" {len(won)}/{len(runs)} | {hits} | {sum(bad)} / "
                     f"{sum(b > 0 for b in bad)} | {mean:.1f} | "
                     f"{'n/a' if ratio is None else f'{ratio:.2f}'} |")
        print(line)
    for sweep in a.sweeps:
        runs = [r for r in _rows(sweep, a.runs) if r["planner"] == "eospp-dec"]
        sep = min(float(r["min_separation"]) for r in runs)
        clear = min(float(r["min_clearance"] or "inf") for r in runs)  # empty: no obstacle
        print(f"\n{_network(sweep)}: {len(runs)} runs; least separation {sep:.3f} m, least "
              f"clearance {clear:.3f} m")


if __name__ == "__main__":
    main()
