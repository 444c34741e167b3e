"""Steps against the makespan bound in two source trees, side by side: the families where
the default planner stalls (zigzag, s-corridor, counterflow, maze; K instances each from
`eospp scenarios generate FAMILY --seed 0`, flown at seed 0) and the built-ins corridor,
doorway, crossing and u-trap (seeds 0-2), all at a counted budget (`--generations`).

Each tree flies every run in its own subprocess, one tree after the other (steps are
counted, not timed, so the machine's load changes nothing). `--cache FILE` keeps every
run's summary by (tree, case, generations) in a JSON-lines file and flies only the runs it
does not hold: a counted run of an unchanged tree is the same run. Prints one row per run:
steps / makespan bound, outcome and safety violations before and after, and the stall and
escalation counts the after tree reports (when it reports them).

    git worktree add /tmp/before <REV>
    python benchmarks/stall_families.py --before /tmp/before/src --after src [--count 3]
        [--first K] [--families zigzag,s-corridor] [--builtins ""] [--seeds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

FAMILIES = ("zigzag", "s-corridor", "counterflow", "maze")
BUILTINS = ("corridor", "doorway", "crossing", "u-trap")

PROGRAM = """
import json, sys
from eospp.optimizers.budget import Budget
from eospp.results.metrics import result_summary
from eospp.scenario import builtin_scenario
from eospp.scenario.families import generate
from eospp.world.loop import run
kind, name, k, seed, generations = sys.argv[1:6]
if kind == "family":
    scenario = list(generate(name, int(k) + 1, 0))[int(k)][1]
else:
    scenario = builtin_scenario(name)
r = run(scenario, "eospp", seed=int(seed), budget=Budget(generations=int(generations)))
s = result_summary(r)
print(json.dumps({key: s.get(key) for key in ("scenario", "outcome", "steps",
      "makespan_lower_bound", "safety_violations", "escalation")}))
"""


def cases(count: int, seeds: int, families: tuple[str, ...] = FAMILIES,
          builtins: tuple[str, ...] = BUILTINS, first: int = 0
          ) -> list[tuple[str, str, int, int]]:
    """(kind, name, instance, seed) of every run: instances first..count-1 of each family,
    seeds 0..seeds-1 of each built-in."""
    out = [("family", f, k, 0) for f in families for k in range(first, count)]
    return out + [("builtin", b, 0, s) for b in builtins for s in range(seeds)]


def names(text: str) -> tuple[str, ...]:
    """A comma-separated list of names ("" for none)."""
    return tuple(n for n in text.split(",") if n)


def fly(source: str, case: tuple[str, str, int, int], generations: int,
        cache: str | None = None) -> dict:
    """One run's summary, eospp from `source`; from `cache` when it holds it (and then
    appended there)."""
    key = [os.path.abspath(source), list(case), generations]
    if cache and os.path.exists(cache):
        with open(cache) as f:
            for line in f:
                entry = json.loads(line)
                if entry["key"] == key:
                    return entry["run"]
    env = {**os.environ, "PYTHONPATH": os.path.abspath(source), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", PROGRAM, *map(str, case), str(generations)],
                         env=env, capture_output=True, text=True, check=True).stdout
    run = json.loads(out.splitlines()[-1])
    if cache:
        with open(cache, "a") as f:
            f.write(json.dumps({"key": key, "run": run}) + "\n")
    return run


def ratio(run: dict) -> str:
    """steps / makespan bound, with the outcome when the run did not arrive."""
    text = f"{run['steps'] / run['makespan_lower_bound']:.2f}"
    return text if run["outcome"] == "success" else f"{text} ({run['outcome']})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ folder of the old tree")
    parser.add_argument("--after", default="src", help="the src/ folder of the new tree")
    parser.add_argument("--count", type=int, default=3, help="instances of each family")
    parser.add_argument("--seeds", type=int, default=3, help="seeds of each built-in")
    parser.add_argument("--first", type=int, default=0, help="the first family instance")
    parser.add_argument("--families", type=names, default=FAMILIES, help="comma-separated")
    parser.add_argument("--builtins", type=names, default=BUILTINS, help="comma-separated")
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--cache", help="JSON lines: runs flown before, and every new one")
    args = parser.parse_args()
    print("| scenario | seed | bound | steps before | after | x bound before | after "
          "| violations before / after | stalls / escalations after |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case in cases(args.count, args.seeds, args.families, args.builtins, args.first):
        before = fly(args.before, case, args.generations, args.cache)
        after = fly(args.after, case, args.generations, args.cache)
        esc = after.get("escalation") or {}
        counts = f"{esc.get('stalls', '-')} / {esc.get('escalations', '-')}"
        print(f"| {after['scenario']} | {case[3]} | {after['makespan_lower_bound']} "
              f"| {before['steps']} | {after['steps']} | {ratio(before)} | {ratio(after)} "
              f"| {before['safety_violations']} / {after['safety_violations']} | {counts} |",
              flush=True)


if __name__ == "__main__":
    main()
