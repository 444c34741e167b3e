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

`--scipy-fit` also times the Crazyflie export with the fit as it was before it was
compiled (`_scipy_fit_pieces`: the knot search in Python around scipy's `make_lsq_spline`,
a QR of the design matrix) in place of `crazyflie.fit_pieces`, the rest of the export
unchanged: the before and after of the fit side by side in one run.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from scipy.interpolate import make_lsq_spline as _make_lsq_spline

from eospp.results import crazyflie as cf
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
                        help="also time the Crazyflie export with the fit before it was "
                             "compiled (scipy's least-squares spline)")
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
            compiled = cf.fit_pieces
            cf.fit_pieces = _scipy_fit_pieces
            try:
                wall = best_time(lambda: export_run(run, out, ["crazyflie"], colors=colors),
                                 args.repeats)
            finally:
                cf.fit_pieces = compiled
            fit = json.loads((out / "crazyflie" / "fit.json").read_text())
            print(f"  crazyflie with scipy's make_lsq_spline: {wall:6.3f} s, max fit error "
                  f"{100 * fit['max_error']:.2f} cm, up to {fit['max_pieces']} pieces")
    print(f"  total         {total:6.3f} s   (goal for 1,000 drones: <= 10 s)")


def _scipy_fit_pieces(t: np.ndarray, xyz: np.ndarray, tolerance: float = cf.FIT_TOLERANCE,
                      breaks: np.ndarray | None = None) -> tuple[cf.Pieces, float]:
    """`crazyflie.fit_pieces` as it was before it was compiled (main, 24 Dec 2026): the same
    knot search in Python around scipy's `make_lsq_spline`; the reference of --scipy-fit.

    t: (K,) float, s, from 0, equally spaced; xyz: (K, 3) float, m; breaks: sample indices
    that must end a piece (a leg's first sample). Returns the pieces and the largest
    distance (m) between them (float32) and the straight segments.
    """
    if len(t) < 2:
        t, xyz = np.array([0.0, 1.0]), np.vstack([xyz, xyz])
    tau = float(t[1] - t[0])
    check_t, check_p = cf._polyline(t, xyz, cf.CHECKS_PER_STEP)
    # the first and the last step's motion carried on for PAD_S before and after the show:
    # the spline's free ends lie in these pads, so the flown part starts and ends without
    # the swing of a free end (14 m/s² at t = 0 on show-sequence without them)
    pad = max(1, round(cf.PAD_S / tau))
    back, ahead = tau * np.arange(pad, 0, -1)[:, None], tau * np.arange(1, pad + 1)[:, None]
    v0, v1 = (xyz[1] - xyz[0]) / tau, (xyz[-1] - xyz[-2]) / tau
    fit_t, fit_p = cf._polyline(
        np.concatenate([t[0] - back[:, 0], t, t[-1] + ahead[:, 0]]),
        np.concatenate([xyz[0] - v0 * back, xyz, xyz[-1] + v1 * ahead]), cf.FIT_POINTS_PER_STEP)
    count = max(1, math.ceil((t[-1] - t[0]) / cf.MAX_PIECE_S - 1e-9))
    # knot -> multiplicity m (the spline is C^(7-m) there); the show's ends are knots
    knot = {float(t[round(k)]): 1 for k in np.linspace(0, len(t) - 1, count + 1)}
    for k in () if breaks is None else breaks:
        if 0 < k < len(t) - 1:
            knot[float(t[k])] = 1
    fitted = None  # the last sound fit: (spline, edges, its largest error)
    while True:
        edges = np.array(sorted(knot))  # the pieces' ends, t[0] ... t[-1]
        knots = np.concatenate([[fit_t[0]] * (cf.DEGREE + 1),
                                [k for k in edges for _ in range(knot[k])],
                                [fit_t[-1]] * (cf.DEGREE + 1)])
        spline = _make_lsq_spline(fit_t, fit_p, knots, k=cf.DEGREE)
        err = np.linalg.norm(spline(check_t) - check_p, axis=1)
        if fitted is not None and not (np.all(np.isfinite(err))
                                       and err.max() <= fitted[2] + tolerance):
            spline, edges = fitted[:2]  # too many knots for the points: the last good fit
            break
        fitted = spline, edges, float(err.max())
        piece = np.clip(np.searchsorted(edges, check_t, side="right") - 1, 0, len(edges) - 2)
        worst = np.zeros(len(edges) - 1)
        np.maximum.at(worst, piece, err)
        changed = False
        for k in np.flatnonzero(worst > tolerance):  # halve it, on a sample time
            mid = float(t[np.argmin(np.abs(t - 0.5 * (edges[k] + edges[k + 1])))])
            if edges[k] < mid < edges[k + 1] and mid not in knot:
                knot[mid] = 1
                changed = True
                continue
            for end in (edges[k], edges[k + 1]):  # one step long: less smooth at its ends
                if knot[end] < cf.MAX_MULTIPLICITY:
                    knot[end] += 1
                    changed = True
        if not changed:
            break
    starts, durations = edges[:-1], np.diff(edges)
    # the spline is one polynomial inside each piece: its Taylor coefficients at the piece's
    # midpoint (inside, so a repeated knot's one-sided derivatives never enter), shifted to
    # the piece's start, c_j = sum over m >= j of a_m C(m, j) (-h)^(m-j), h = duration / 2
    half = durations / 2
    taylor = np.stack([spline(starts + half, nu=m) / math.factorial(m)
                       for m in range(cf.DEGREE + 1)], axis=-1)  # (P, 3, 8)
    coef = np.zeros((len(starts), 4, cf.DEGREE + 1))
    for j in range(cf.DEGREE + 1):
        for m in range(j, cf.DEGREE + 1):
            coef[:, :3, j] += taylor[..., m] * math.comb(m, j) * (-half[:, None]) ** (m - j)
    pieces = cf.Pieces(durations, coef)
    error = float(np.max(np.linalg.norm(
        cf.evaluate(pieces, check_t - t[0], float32=True) - check_p, axis=1)))
    return pieces, error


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
