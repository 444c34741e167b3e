"""How long the command line takes to answer what needs no flight.

    python benchmarks/cli_latency.py [--repeat 5]

Runs each command below in a fresh interpreter (`python -m eospp ...`), `--repeat` times,
and prints the best and the median wall time of each, whether the best is within 0.5 s,
and the numerical packages it imported (numpy, numba, scipy, matplotlib: read from
`python -X importtime`'s report of the command's modules). Run from the repository (or
with eospp installed); the kernel cache warm (run any command once before). Timing
depends on the machine and its load; a measurement, never part of the test run.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = (
    ("eospp --help", ["--help"]),
    ("eospp scenarios", ["scenarios"]),
    ("eospp scenarios show nope", ["scenarios", "show", "nope"]),
    ("eospp run --planner bogus", ["run", "--planner", "bogus"]),
    ("eospp run --planner eospp:horizon=0", ["run", "--planner", "eospp:horizon=0"]),
    ("eospp run --scenario nope", ["run", "--scenario", "nope"]),
    ("eospp run nope.toml", ["run", "nope.toml"]),
    ("eospp run --export bogus --out X", ["run", "--export", "bogus", "--out", "X"]),
    ("eospp run --help", ["run", "--help"]),
    ("eospp compare --planners bogus", ["compare", "--planners", "bogus"]),
    ("eospp compare --scenarios nope", ["compare", "--scenarios", "nope"]),
    ("eospp compare --sizes x", ["compare", "--sizes", "x"]),
    ("eospp compare --runs 0", ["compare", "--runs", "0"]),
    ("eospp planners show bogus", ["planners", "show", "bogus"]),
)
TARGET_S = 0.5  # what a command that needs no flight should answer within
HEAVY = ("numpy", "numba", "scipy", "matplotlib")


def wall_time(argv: list[str]) -> float:
    """Seconds from start to exit of `python -m eospp ARGV` (its output discarded)."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "eospp", *argv], stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def heavy_imports(argv: list[str]) -> list[str]:
    """The numerical packages `eospp ARGV` imports."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "eospp", *argv],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          check=False)
    seen = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines()
            if line.startswith("import time:")}
    return [name for name in HEAVY if name in seen]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per command (default 5)")
    args = parser.parse_args()
    wall_time(["scenarios"])  # warm the file cache
    with tempfile.TemporaryDirectory() as scratch:  # X: an --out folder of no consequence
        print(f"| Command | best of {args.repeat} (s) | median (s) | ≤ {TARGET_S} s | "
              "numerical packages imported |")
        print("|---|---|---|---|---|")
        for label, argv in COMMANDS:
            argv = [str(Path(scratch) / "out") if a == "X" else a for a in argv]
            times = [wall_time(argv) for _ in range(args.repeat)]
            heavy = ", ".join(heavy_imports(argv)) or "none"
            ok = "yes" if min(times) <= TARGET_S else "no"
            print(f"| `{label}` | {min(times):.2f} | {statistics.median(times):.2f} | {ok} | "
                  f"{heavy} |")


if __name__ == "__main__":
    main()
