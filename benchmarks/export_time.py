"""Time to export a flight: every format of `eospp run --export` and the safety report.

    python benchmarks/export_time.py [--uavs 1000] [--steps 500] [--repeats 1] [--run DIR]
        [--formats csv,skyc,skybrush-csv,crazyflie] [--dir /dev/shm] [--scipy-fit]

Each format is timed through `export_run` (the command line's path: lights compiled, files
written), then the safety report (safety.json, .md and .png). The safety report's distance
check is over the straight motion of every step, in closed form with a k-d-tree broad
phase (`eospp.results.export.closest_approaches`); `distance` is its share of the safety
time.

The flight is synthetic, so that no planner time is measured: a square grid (2 m spacing)
flies to a circle at up to 2 m/s with a jittered heading each step (as the ES's headings
are), then hovers at its target; halfway through, every drone's target changes colour
(red to blue), so each drone's light has a fade. Prints the best of `repeats` wall times
per part (goal for 1,000 drones: ≤ 10 s for the whole export) and the sizes written.

`--scipy-fit` also times the Crazyflie export with the fit's least-squares solve done by
scipy's `make_lsq_spline` (QR of the dense-banded design matrix, what the fit called
before it was compiled) in place of `crazyflie._lsq_spline_errors`, the rest unchanged:
the before and after of the solver side by side in one run.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from eospp.results import crazyflie
from eospp.results.export import (
    EXPORT_FORMATS,
    SKYC_NAME,
    ShowLimits,
    closest_approaches,
    export_run,
    keypoint_steps,
    show_positions,
    write_safety_report,
)

TAU = 0.2  # s
SPEED = 2.0  # m/s
HEADING_JITTER = 0.3  # rad, std of the heading noise per step


class _Run:
    """The few RunResult fields the exports and the safety report read: a flight the
    simulator recorded no collision and no safety violation in (its own distances are the
    report's to find), whose drones fly to target rows 0..N−1 (red) for the first half and
    to rows N..2N−1 (the same points, blue) after."""

    def __init__(self, positions: np.ndarray, tau: float) -> None:
        self.positions, self.tau = positions, tau
        self.scenario, self.planner, self.seed, self.outcome = "synthetic", "none", 0, "success"
        self.collision, self.altitude, self.d_uav, self.d_obs = "", None, 1.5, 1.0
        self.min_separation = self.min_clearance = np.full(len(positions) - 1, np.inf)
        samples, n = positions.shape[:2]
        self.arrival_tolerance = 0.25
        self.holding = None  # no hold (the safety report's hold check finds none)
        self.target_points = np.concatenate([positions[-1], positions[-1]])
        self.assignment = np.tile(np.arange(n), (samples, 1))
        self.assignment[samples // 2:] += n
        self.colors = np.concatenate([np.tile([255.0, 0.0, 0.0], (n, 1)),
                                      np.tile([0.0, 0.0, 255.0], (n, 1))])

    def legs(self) -> np.ndarray:
        """(T,) int: the leg each step flew, 0 then 1 from the colour change on."""
        steps = len(self.positions) - 1
        return (np.arange(steps) >= len(self.positions) // 2).astype(np.int64)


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
    parser.add_argument("--uavs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--formats", default=",".join(EXPORT_FORMATS),
                        help=f"comma-separated, of {', '.join(EXPORT_FORMATS)} (default: "
                             "all)")
    parser.add_argument("--scipy-fit", action="store_true",
                        help="also time the Crazyflie export with scipy's least-squares "
                             "spline in the fit (the solver before it was compiled)")
    parser.add_argument("--dir", type=Path, default=None,
                        help="write under this folder (default: the system's temporary "
                             "folder); every file is fsynced, so a busy disk shows here: "
                             "/dev/shm separates the CPU time from the disk's")
    parser.add_argument("--run", metavar="DIR", type=Path,
                        help="time the export of a saved run (DIR/trajectory.npz, e.g. from "
                             "`eospp run --scenario scale-1000 --planner capt --out DIR`) "
                             "instead of the synthetic flight (its drones lit white)")
    args = parser.parse_args()
    colors = None
    if args.run is not None:
        from eospp.results.storage import load_result

        run = load_result(args.run / "trajectory.npz")
        positions, tau = run.positions, run.tau
        args.uavs, args.steps = positions.shape[1], run.steps
    else:
        positions, tau = synthetic_flight(args.uavs, args.steps, np.random.default_rng(13)), TAU
        run = _Run(positions, tau)
        colors = run.colors
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    print(f"{args.uavs} UAVs x {args.steps} steps (best of {args.repeats}):")
    total = 0.0
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        out = Path(tmp)
        for name in formats:
            wall = best_time(lambda name=name: export_run(run, out, [name], colors=colors),
                             args.repeats)
            total += wall
            print(f"  {name:13s} {wall:6.3f} s   {_size(out, name)}")
        t_safety = best_time(lambda: write_safety_report(run, out, ShowLimits()), args.repeats)
        t_distance = best_time(lambda: closest_approaches(show_positions(positions)),
                               args.repeats)
        safety = json.loads((out / "safety.json").read_text())
        total += t_safety
        worst = safety["checks"]["min_distance"]["value"]
        print(f"  {'safety':13s} {t_safety:6.3f} s   min distance {worst:.3f} m over the "
              f"steps' motion (distance check {t_distance:.3f} s of it), safety.png "
              f"{(out / 'safety.png').stat().st_size / 1e3:.0f} kB")
        if "skyc" in formats:
            with zipfile.ZipFile(out / SKYC_NAME) as zf:
                spec = json.loads(zf.read("show.json"))
            keypoints = sum(len(k) for k in keypoint_steps(show_positions(positions), tau))
            assert keypoints == sum(len(d["settings"]["trajectory"]["points"])
                                    for d in spec["swarm"]["drones"])
            print(f"  show.json: {keypoints} of {positions.shape[0] * positions.shape[1]} "
                  f"points kept")
        if "crazyflie" in formats:
            fit = json.loads((out / "crazyflie" / "fit.json").read_text())
            uploads = max(len(d["uploads"]) for d in fit["drones"])
            print(f"  crazyflie: max fit error {100 * fit['max_error']:.2f} cm, up to "
                  f"{fit['max_pieces']} pieces ({uploads} uploads) a drone")
        if args.scipy_fit:
            compiled = crazyflie._lsq_spline_errors
            crazyflie._lsq_spline_errors = _scipy_lsq_spline_errors
            try:
                wall = best_time(lambda: export_run(run, out, ["crazyflie"], colors=colors),
                                 args.repeats)
            finally:
                crazyflie._lsq_spline_errors = compiled
            fit = json.loads((out / "crazyflie" / "fit.json").read_text())
            print(f"  crazyflie with scipy's make_lsq_spline: {wall:6.3f} s, max fit error "
                  f"{100 * fit['max_error']:.2f} cm, up to {fit['max_pieces']} pieces")
    print(f"  total         {total:6.3f} s   (goal for 1,000 drones: <= 10 s)")


def _scipy_lsq_spline_errors(fit_t, fit_p, knots, first, coef, err) -> bool:
    """`crazyflie._lsq_spline_errors` by scipy's `make_lsq_spline` (the reference)."""
    from scipy.interpolate import make_lsq_spline

    try:
        spline = make_lsq_spline(fit_t, fit_p, knots, k=crazyflie.DEGREE)
    except (ValueError, np.linalg.LinAlgError):
        return False
    coef[:] = spline.c
    err[:] = np.linalg.norm(spline(fit_t[first:first + len(err)])
                            - fit_p[first:first + len(err)], axis=1)
    return True


def _size(out: Path, name: str) -> str:
    if name == "csv":
        files = list((out / "csv").glob("*.csv"))
        return f"{sum(p.stat().st_size for p in files) / 1e6:6.2f} MB in {len(files)} files"
    if name == "crazyflie":
        files = list((out / "crazyflie").glob("*.csv"))
        return f"{sum(p.stat().st_size for p in files) / 1e6:6.2f} MB in {len(files)} files"
    path = out / {"skyc": SKYC_NAME, "skybrush-csv": "skybrush.zip"}[name]
    return f"{path.stat().st_size / 1e6:6.2f} MB zipped"


if __name__ == "__main__":
    main()
