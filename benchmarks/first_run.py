"""The README's first command on a fresh install: an empty kernel cache, then the same
command again with the cache it left.

    python benchmarks/first_run.py [--tree DIR ...] [--args "run --scenario obstacle-blocking"]

For each source tree (default: this one) it runs `eospp ARGS --out TMP` in a new process
with NUMBA_CACHE_DIR set to a new empty folder, then once more with that folder filled, and
prints wall time, CPU time (user + system: what compiling costs, whatever else the machine
is doing) and peak RSS of each. Trees are interleaved, so a comparison of two trees (before
and after a change) sees the same machine load. Not part of the tests.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN = "import sys; from eospp.cli import main; sys.exit(main(sys.argv[1:]))"


def run_once(tree: Path, args: list[str], cache: Path, out: Path) -> dict[str, float]:
    """One process: wall s, CPU s, peak RSS MB."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg",
               PYTHONPATH=str(tree / "src"))
    t0 = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-c", RUN, *args, "--out", str(out)], env=env,
                             stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)  # this child's own resource use
    wall = time.perf_counter() - t0
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise SystemExit(f"eospp exited with status {child.returncode} in {tree}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
            "peak_rss_mb": usage.ru_maxrss / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", type=Path,
                        help="a source tree (its src/ is imported); repeatable")
    parser.add_argument("--args", default="run --scenario obstacle-blocking",
                        help="the eospp command line")
    opts = parser.parse_args()
    trees = opts.tree or [Path(__file__).resolve().parents[1]]
    args = shlex.split(opts.args)
    print(f"eospp {opts.args}; load {os.getloadavg()[0]:.1f}")
    print("tree | cache | wall s | CPU s | peak RSS MB")
    with tempfile.TemporaryDirectory() as tmp:
        for k, tree in enumerate(trees):
            cache = Path(tmp) / f"cache{k}"
            cache.mkdir()
            for label in ("empty", "filled"):
                r = run_once(tree, args, cache, Path(tmp) / f"out{k}{label}")
                print(f"{tree} | {label} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                      f"{r['peak_rss_mb']:.0f}")


if __name__ == "__main__":
    main()
