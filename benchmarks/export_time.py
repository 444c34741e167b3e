"""Time to export a 100-UAV, 500-step flight: CSV + Skybrush show + safety report.

    python benchmarks/export_time.py [--uavs 100] [--steps 500] [--repeats 3] [--run DIR]

The safety report's distance check is over the straight motion of every step, in closed
form with a k-d-tree broad phase (`eospp.results.export.closest_approaches`); `distance`
is its share of the safety time.

The flight is synthetic, so that no planner time is measured: a 10×10 grid (2 m spacing)
flies to a circle at up to 2 m/s with a jittered heading each step (as the ES's headings
are), then hovers at its target. Prints the best of `repeats` wall times per part (goal:
< 5 s for all three) and the sizes of the files written.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from eospp.results.export import (
    SKYC_NAME,
    ShowLimits,
    closest_approaches,
    keypoint_steps,
    show_positions,
    write_csv,
    write_safety_report,
    write_skyc,
)

TAU = 0.2  # s
SPEED = 2.0  # m/s
HEADING_JITTER = 0.3  # rad, std of the heading noise per step


class _Run:
    """The few RunResult fields the safety report reads: a flight the simulator recorded
    no collision and no safety violation in (its own distances are the report's to find)."""

    def __init__(self, positions: np.ndarray, tau: float) -> None:
        self.positions, self.tau = positions, tau
        self.scenario, self.planner, self.seed, self.outcome = "synthetic", "none", 0, "success"
        self.collision, self.altitude, self.d_uav, self.d_obs = "", None, 1.5, 1.0
        self.min_separation = self.min_clearance = np.full(len(positions) - 1, np.inf)


def synthetic_flight(uavs: int, steps: int, rng: np.random.Generator) -> np.ndarray:
    """(steps+1, uavs, 2) float, m: grid to circle, straight-ish with heading jitter."""
    side = int(np.ceil(np.sqrt(uavs)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:uavs]
    start = 2.0 * grid - (side - 1) + 100.0
    angles = 2 * np.pi * np.arange(uavs) / uavs
    target = 100.0 + 60.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    pos = np.empty((steps + 1, uavs, 2))
    pos[0] = start
    for k in range(steps):
        gap = target - pos[k]
        dist = np.linalg.norm(gap, axis=1)
        heading = np.arctan2(gap[:, 1], gap[:, 0]) + rng.normal(0, HEADING_JITTER, uavs)
        step = np.minimum(SPEED * TAU, dist)
        pos[k + 1] = pos[k] + step[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    return pos


def best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=100)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--run", metavar="DIR", type=Path,
                        help="time the export of a saved run (DIR/trajectory.npz, e.g. from "
                             "`eospp run --scenario scale-1000 --planner capt --out DIR`) "
                             "instead of the synthetic flight")
    args = parser.parse_args()
    if args.run is not None:
        from eospp.results.storage import load_result

        run = load_result(args.run / "trajectory.npz")
        positions, tau = run.positions, run.tau
        args.uavs, args.steps = positions.shape[1], run.steps
    else:
        positions, tau = synthetic_flight(args.uavs, args.steps, np.random.default_rng(13)), TAU
        run = _Run(positions, tau)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t_csv = best_time(lambda: write_csv(positions, tau, out / "csv"), args.repeats)
        t_skyc = best_time(lambda: write_skyc(positions, tau, out / SKYC_NAME), args.repeats)
        t_safety = best_time(lambda: write_safety_report(run, out, ShowLimits()), args.repeats)
        t_distance = best_time(lambda: closest_approaches(show_positions(positions)),
                               args.repeats)
        csv_bytes = sum(p.stat().st_size for p in (out / "csv").glob("*.csv"))
        skyc_bytes = (out / SKYC_NAME).stat().st_size
        with zipfile.ZipFile(out / SKYC_NAME) as zf:
            json_bytes = zf.getinfo("show.json").file_size
            spec = json.loads(zf.read("show.json"))
        safety = json.loads((out / "safety.json").read_text())
    keypoints = sum(len(k) for k in keypoint_steps(show_positions(positions), tau))
    samples = positions.shape[0] * positions.shape[1]
    assert keypoints == sum(len(d["settings"]["trajectory"]["points"])
                            for d in spec["swarm"]["drones"])
    print(f"{args.uavs} UAVs x {args.steps} steps (best of {args.repeats}):")
    print(f"  csv     {t_csv:6.3f} s   {csv_bytes / 1e6:6.2f} MB in {args.uavs} files")
    print(f"  skyc    {t_skyc:6.3f} s   {skyc_bytes / 1e6:6.2f} MB zipped, show.json "
          f"{json_bytes / 1e6:.2f} MB, {keypoints} of {samples} points kept")
    worst = safety["checks"]["min_distance"]["value"]
    print(f"  safety  {t_safety:6.3f} s   min distance {worst:.3f} m over the steps' motion "
          f"(distance check {t_distance:.3f} s of it)")
    print(f"  total   {t_csv + t_skyc + t_safety:6.3f} s   (goal < 5 s)")


if __name__ == "__main__":
    main()
