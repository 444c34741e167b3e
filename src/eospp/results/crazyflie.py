"""Crazyflie trajectories: the flown path as piecewise polynomials of the 7th order.

The Crazyflie's high-level commander flies a trajectory of pieces, each a duration and
four polynomials of degree 7 (x, y, z, yaw; 8 coefficients each, lowest power first, in the
piece's own time from 0 to its duration), stored as float32 in a 4 KB memory: 31 pieces
at most (132 bytes each). The files are the CSV that Crazyswarm2's ``uav_trajectory``
reads (``Trajectory.loadcsv``): header ``Duration,x^0,...,x^7,y^0,...,yaw^7``, a row a
piece.

Fit: one least-squares spline of degree 7 (C⁶ at a simple knot) per drone through the flown
straight segments (FIT_POINTS_PER_STEP points a step), padded with PAD_S of the first
step's motion before and the last's after (the spline's free ends lie there, not in the
show), its knots placed where needed: a knot
interval whose error is above `tolerance` is halved (on a sample time) until every one
keeps it or is one step τ long, and then the knots at its ends are repeated (up to
MAX_MULTIPLICITY times: the path stays C², its acceleration continuous) so that it may
turn there; no piece is longer than MAX_PIECE_S. Each knot interval is
one piece; its coefficients are the spline's, expanded about the piece's start. Yaw is
0. The error is measured after rounding to float32, against the straight segments at
CHECKS_PER_STEP points a step. A drone with more than MAX_PIECES pieces gets several uploads (files
``drone_000_0.csv``, ``drone_000_1.csv``, ...), each to fly right after the one before;
a leg's first sample ends a piece and an upload never spans two legs. ``fit.json`` lists,
per drone, each upload's leg, start time and pieces, the fit's error, and the largest
speed (m/s) and acceleration (m/s²) of the polynomials (CHECKS_PER_STEP points a step): what the
Crazyflie is asked to fly, which smoothing can make larger than the flown path's.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.interpolate import make_lsq_spline

from eospp.results.files import atomic_write_json, atomic_write_text

DEGREE = 7
MAX_PIECES = 31  # pieces of one upload: 4096 B of trajectory memory / 132 B a piece
MAX_MULTIPLICITY = 5  # a knot's, at most: the trajectory stays C² (acceleration continuous)
PAD_S = 1.0  # s, the first and last steps' motion carried on, for the fit's free ends
MAX_PIECE_S = 5.0  # s, longest piece (float32 powers of t up to t⁷ stay well conditioned)
FIT_TOLERANCE = 0.015  # m, the fit aims below this (the goal is 2 cm)
FIT_POINTS_PER_STEP = 8  # points a step of the straight segments the spline is fitted to
CHECKS_PER_STEP = 8  # points a step the error (and the fit.json extremes) are measured at
CRAZYFLIE_FOLDER = "crazyflie"
_UPLOAD = re.compile(r"drone_\d{3,}_\d+\.csv")  # the files `write_crazyflie` names
CRAZYFLIE_HEADER = "Duration," + ",".join(f"{a}^{j}" for a in ("x", "y", "z", "yaw")
                                          for j in range(DEGREE + 1))


class Pieces(NamedTuple):
    """One drone's trajectory: piece durations and coefficients (lowest power first)."""

    durations: np.ndarray  # (P,) float, s
    coefficients: np.ndarray  # (P, 4, 8) float: x, y, z, yaw


def evaluate(pieces: Pieces, t: np.ndarray, *, float32: bool = False,
             derivative: int = 0) -> np.ndarray:
    """(K, 3) float: the trajectory's position (m) at times `t` (K,) s from its start, or
    its `derivative`-th derivative (1: velocity, m/s; 2: acceleration, m/s²), as the
    Crazyflie evaluates it: Horner's rule in the piece's own time (in float32 with
    `float32`). Before 0 it is at its start, after its end at its end."""
    kind = np.float32 if float32 else np.float64
    dur = pieces.durations.astype(kind)
    starts = np.concatenate([[0.0], np.cumsum(dur, dtype=kind)[:-1]]).astype(kind)
    t = np.clip(np.asarray(t, dtype=kind), 0, float(np.sum(dur, dtype=kind)))
    i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(dur) - 1)
    local = np.minimum(t - starts[i], dur[i]).astype(kind)
    c = pieces.coefficients[:, :3, :]
    for _ in range(derivative):  # d/dt of sum c_j t^j: the sum of j c_j t^(j-1)
        c = np.concatenate([c[..., 1:] * np.arange(1, c.shape[-1]), np.zeros_like(c[..., :1])],
                           axis=-1)
    c = c.astype(kind)[i]  # (K, 3, 8)
    out = np.zeros((len(t), 3), dtype=kind)
    for j in range(DEGREE, -1, -1):
        out = out * local[:, None] + c[:, :, j]
    return out.astype(float)


def _polyline(t: np.ndarray, xyz: np.ndarray, per_step: int) -> tuple[np.ndarray, np.ndarray]:
    """Points along the straight segments: `per_step` a step (the samples included)."""
    frac = np.arange(per_step) / per_step
    tt = (t[:-1, None] + frac * np.diff(t)[:, None]).ravel()
    tt = np.append(tt, t[-1])
    return tt, np.column_stack([np.interp(tt, t, xyz[:, a]) for a in range(3)])


def fit_pieces(t: np.ndarray, xyz: np.ndarray, tolerance: float = FIT_TOLERANCE,
               breaks: np.ndarray | None = None) -> tuple[Pieces, float]:
    """Fit one drone's flown path (see the module doc).

    t: (K,) float, s, from 0, equally spaced; xyz: (K, 3) float, m; breaks: sample indices
    that must end a piece (a leg's first sample). Returns the pieces and the largest
    distance (m) between them (float32) and the straight segments.
    """
    if len(t) < 2:
        t, xyz = np.array([0.0, 1.0]), np.vstack([xyz, xyz])
    tau = float(t[1] - t[0])
    check_t, check_p = _polyline(t, xyz, CHECKS_PER_STEP)
    # the first and the last step's motion carried on for PAD_S before and after the show:
    # the spline's free ends lie in these pads, so the flown part starts and ends without
    # the swing of a free end (14 m/s² at t = 0 on show-sequence without them)
    pad = max(1, round(PAD_S / tau))
    back, ahead = tau * np.arange(pad, 0, -1)[:, None], tau * np.arange(1, pad + 1)[:, None]
    v0, v1 = (xyz[1] - xyz[0]) / tau, (xyz[-1] - xyz[-2]) / tau
    fit_t, fit_p = _polyline(
        np.concatenate([t[0] - back[:, 0], t, t[-1] + ahead[:, 0]]),
        np.concatenate([xyz[0] - v0 * back, xyz, xyz[-1] + v1 * ahead]), FIT_POINTS_PER_STEP)
    count = max(1, math.ceil((t[-1] - t[0]) / MAX_PIECE_S - 1e-9))
    # knot -> multiplicity m (the spline is C^(7-m) there); the show's ends are knots
    knot = {float(t[round(k)]): 1 for k in np.linspace(0, len(t) - 1, count + 1)}
    for k in () if breaks is None else breaks:
        if 0 < k < len(t) - 1:
            knot[float(t[k])] = 1
    fitted = None  # the last sound fit: (spline, edges, its largest error)
    while True:
        edges = np.array(sorted(knot))  # the pieces' ends, t[0] ... t[-1]
        knots = np.concatenate([[fit_t[0]] * (DEGREE + 1),
                                [k for k in edges for _ in range(knot[k])],
                                [fit_t[-1]] * (DEGREE + 1)])
        spline = make_lsq_spline(fit_t, fit_p, knots, k=DEGREE)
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
                if knot[end] < MAX_MULTIPLICITY:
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
                       for m in range(DEGREE + 1)], axis=-1)  # (P, 3, 8)
    coef = np.zeros((len(starts), 4, DEGREE + 1))
    for j in range(DEGREE + 1):
        for m in range(j, DEGREE + 1):
            coef[:, :3, j] += taylor[..., m] * math.comb(m, j) * (-half[:, None]) ** (m - j)
    pieces = Pieces(durations, coef)
    error = float(np.max(np.linalg.norm(
        evaluate(pieces, check_t - t[0], float32=True) - check_p, axis=1)))
    return pieces, error


def write_pieces(pieces: Pieces, path: str | Path) -> Path:
    """One upload's CSV (header CRAZYFLIE_HEADER, a row a piece, 9 significant digits)."""
    rows = [",".join(f"{v:.9g}" for v in (d, *c.ravel()))
            for d, c in zip(pieces.durations.tolist(), pieces.coefficients, strict=True)]
    path = Path(path)
    atomic_write_text(path, "\n".join([CRAZYFLIE_HEADER, *rows]) + "\n")
    return path


def read_pieces(path: str | Path) -> Pieces:
    """Read one upload's CSV back (as ``uav_trajectory.Trajectory.loadcsv`` does)."""
    with Path(path).open(encoding="utf-8") as fh:
        header = fh.readline().strip()
        if header != CRAZYFLIE_HEADER:
            raise ValueError(f"{path}: header must be the 33 columns {CRAZYFLIE_HEADER[:20]}…")
        table = np.loadtxt(fh, delimiter=",", ndmin=2)
    if table.shape[1] != 33:
        raise ValueError(f"{path}: expected 33 columns, got {table.shape[1]}")
    return Pieces(table[:, 0], table[:, 1:].reshape(-1, 4, DEGREE + 1))


def write_crazyflie(xyz: np.ndarray, t: np.ndarray, names: list[str], out_dir: str | Path,
                    tolerance: float = FIT_TOLERANCE, legs: np.ndarray | None = None
                    ) -> list[Path]:
    """Fit and write every drone's trajectory into `out_dir` (see the module doc).

    xyz: (K, N, 3) float, m; t: (K,) float, s; names: N file stems; legs: (K − 1,) int,
    the leg each step flew (None: one leg). Each leg's first sample ends a piece, and no
    upload holds pieces of two legs: a leg of P pieces has ceil(P / 31) uploads. The uploads of an
    earlier export there (``drone_NNN_U.csv``) that this one does not write are removed
    once it is written; no other file is touched. Returns the paths written, ``fit.json``
    last.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    drones: list[dict[str, Any]] = []
    step_leg = np.zeros(max(len(t) - 1, 0), dtype=int) if legs is None else np.asarray(legs)
    breaks = np.flatnonzero(np.diff(step_leg)) + 1  # samples where a new leg begins
    for uav, name in enumerate(names):
        pieces, error = fit_pieces(t, xyz[:, uav], tolerance, breaks)
        starts = np.concatenate([[0.0], np.cumsum(pieces.durations)[:-1]]) + t[0]
        # pieces start on sample times: the step a piece starts with gives its leg
        piece_leg = np.zeros(len(starts), dtype=int)
        if len(step_leg):
            first = np.rint((starts - t[0]) / (t[1] - t[0])).astype(int)
            piece_leg = step_leg[np.minimum(first, len(step_leg) - 1)]
        uploads: list[dict[str, Any]] = []
        for leg in dict.fromkeys(piece_leg.tolist()):
            rows = np.flatnonzero(piece_leg == leg)
            for first in range(0, len(rows), MAX_PIECES):
                chunk = rows[first:first + MAX_PIECES]
                part = Pieces(pieces.durations[chunk], pieces.coefficients[chunk])
                u = len(uploads)
                paths.append(write_pieces(part, out / f"{name}_{u}.csv"))
                uploads.append({"file": f"{name}_{u}.csv", "leg": int(leg),
                                "start": float(starts[chunk[0]]),
                                "pieces": len(chunk), "duration": float(part.durations.sum())})
        dense = np.linspace(0.0, float(pieces.durations.sum()),
                            CHECKS_PER_STEP * max(len(t) - 1, 1) + 1)
        speed = np.linalg.norm(evaluate(pieces, dense, derivative=1), axis=1)
        accel = np.linalg.norm(evaluate(pieces, dense, derivative=2), axis=1)
        drones.append({"name": name, "pieces": len(pieces.durations), "max_error": error,
                       "max_speed": float(speed.max()), "max_acceleration": float(accel.max()),
                       "uploads": uploads})
    for stale in out.iterdir():  # an earlier export's uploads; no other file is touched
        if _UPLOAD.fullmatch(stale.name) and stale not in paths and not stale.is_dir():
            stale.unlink()
    summary = {"degree": DEGREE, "max_pieces_per_upload": MAX_PIECES,
               "tolerance": tolerance, "unit": "m",
               "max_error": max((d["max_error"] for d in drones), default=0.0),
               "max_pieces": max((d["pieces"] for d in drones), default=0),
               "max_speed": max((d["max_speed"] for d in drones), default=0.0),
               "max_acceleration": max((d["max_acceleration"] for d in drones), default=0.0),
               "drones": drones}
    atomic_write_json(out / "fit.json", summary)
    paths.append(out / "fit.json")
    return paths
