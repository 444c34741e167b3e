"""How much a long sweep costs before it runs, and how fast SIGTERM stops it.

    python benchmarks/sweep_sigterm.py [--command compare] [--runs 10000] [--repeat 3]

Starts `eospp COMMAND --runs N --generations 1 --workers 1` (compare: its 7 default
scenarios × 6 planners, so N = 10,000 is 420,000 runs) in a temporary folder, waits for the
first run's JSON, sends SIGTERM, and prints for each repetition: the seconds to that first
run, the main process's peak resident memory then and during the clean-up (VmHWM, Linux),
the seconds from SIGTERM to exit and the exit status (143 expected). Timing depends on the
machine and its load; a measurement, never part of the test run.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def peak_kb(pid: int) -> int:
    """The process's peak resident memory so far (kB), 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def once(command: str, runs: int, limit: float) -> dict:
    out = Path(tempfile.mkdtemp(prefix="sweep-sigterm-")) / "out"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "eospp", command, "--runs", str(runs),
                             "--generations", "1", "--workers", "1", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    first = None
    while proc.poll() is None and time.monotonic() - t0 < limit:
        if (out / "runs").is_dir() and any((out / "runs").glob("*.json")):
            first = time.monotonic() - t0
            break
        time.sleep(0.02)
    before = peak_kb(proc.pid)
    t1 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    during = before
    while proc.poll() is None and time.monotonic() - t1 < limit:
        during = max(during, peak_kb(proc.pid))
        time.sleep(0.02)
    stop = time.monotonic() - t1
    if proc.poll() is None:
        proc.kill()
    proc.communicate()
    return {"first_run_s": first, "peak_mb": before / 1000, "cleanup_peak_mb": during / 1000,
            "exit_s": stop, "status": proc.returncode}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--command", choices=("compare", "reproduce"), default="compare")
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--limit", type=float, default=300.0,
                        help="seconds to wait for the first run, and for the exit")
    args = parser.parse_args()
    print(f"eospp {args.command} --runs {args.runs} --generations 1 --workers 1; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("| first run (s) | peak memory then (MB) | peak during clean-up (MB) | "
          "SIGTERM to exit (s) | status |")
    print("|---|---|---|---|---|")
    for _ in range(args.repeat):
        r = once(args.command, args.runs, args.limit)
        first = "–" if r["first_run_s"] is None else f"{r['first_run_s']:.1f}"
        print(f"| {first} | {r['peak_mb']:.0f} | {r['cleanup_peak_mb']:.0f} | "
              f"{r['exit_s']:.2f} | {r['status']} |", flush=True)


if __name__ == "__main__":
    main()
