"""Over or around, before and after, side by side: the default planner's plan time on the
first steps of a large 3D city, each source tree run in turn in the same session.

    python -m benchmarks.climb --before /work/main/src --after src --rounds 2

The city: `3d-city`'s swarm (27 UAVs) among 400 random buildings (radius 0.6-1.2 m, 10-35
m high under its 40 m ceiling, x and y uniform in [0, 100] m, drawn by
`numpy.random.default_rng(0)`, each kept 2.5 m off every start and target point), 60 steps,
`eospp run city400.toml --budget-ms 50 --json`. Prints, per tree and round, the outcome and
the plan-time p50 / p99 / max (ms), then each tree's median over the rounds. Plan times are
wall clock: a ratio of the two trees measured in one session, not an absolute figure.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from eospp.scenario.builtins import builtin_scenario, builtin_text

CLI = "import sys; from eospp.cli import main; sys.exit(main(sys.argv[1:]))"


def city400(path: Path) -> Path:
    """Write the 400-building city to `path` and return it."""
    base = builtin_scenario("3d-city")
    instance = base.instantiate(np.random.default_rng(0))
    points = np.vstack([instance.start, instance.targets])[:, :2]  # (2N, 2) m
    rng = np.random.default_rng(0)
    rows: list[str] = []
    while len(rows) < 400:
        x, y = rng.uniform(0.0, 100.0, 2)
        r, top = rng.uniform(0.6, 1.2), rng.uniform(10.0, 35.0)
        if np.hypot(points[:, 0] - x, points[:, 1] - y).min() - r < 2.5:
            continue
        rows.append(f'[[obstacles]]\nkind = "cylinder"\ncenter = [{x:.3f}, {y:.3f}]\n'
                    f"radius = {r:.3f}\nz = [0.0, {top:.3f}]\n")
    text = builtin_text("3d-city")
    head = text[:text.index("[[obstacles]]")].replace("max_steps = 800", "max_steps = 60")
    head = head.replace('name = "3d-city"', 'name = "city400"').replace(
        "a city block of seven buildings", "a city of 400 random buildings")
    path.write_text(head + "\n".join(rows))
    return path


def fly(src: str, scenario: Path, budget_ms: int) -> dict:
    """One `eospp run` of `scenario` with the package in `src`: its --json summary."""
    env = {**os.environ, "PYTHONPATH": str(Path(src).resolve())}
    out = subprocess.run([sys.executable, "-c", CLI, "run", str(scenario), "--budget-ms",
                          str(budget_ms), "--json"], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="the src/ of the tree before")
    parser.add_argument("--after", required=True, help="the src/ of the tree after")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--budget-ms", type=int, default=50)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        city = city400(Path(tmp) / "city400.toml")
        runs: dict[str, list[dict]] = {"before": [], "after": []}
        for k in range(args.rounds):
            for name in ("before", "after") if k % 2 == 0 else ("after", "before"):
                s = fly(getattr(args, name), city, args.budget_ms)
                runs[name].append(s)
                print(f"{name:6} round {k}: {s['outcome']}, {s['steps']} steps, plan time "
                      f"p50 {s['plan_time_ms_p50']:.1f} p99 {s['plan_time_ms_p99']:.1f} max "
                      f"{s['plan_time_ms_max']:.1f} ms, {s['safety_violations']} violations",
                      flush=True)
    for name, rs in runs.items():
        p50 = statistics.median(r["plan_time_ms_p50"] for r in rs)
        p99 = statistics.median(r["plan_time_ms_p99"] for r in rs)
        print(f"{name:6} median over {len(rs)} rounds: p50 {p50:.1f} ms, p99 {p99:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
