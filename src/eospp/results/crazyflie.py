"""Crazyflie trajectories: the flown path as piecewise polynomials of the 7th order.

The Crazyflie's high-level commander flies a trajectory of pieces, each a duration and
four polynomials of degree 7 (x, y, z, yaw; 8 coefficients each, lowest power first, in the
piece's own time from 0 to its duration), stored as float32 in a 4 KB memory: 31 pieces
at most (132 bytes each). The files are the CSV that Crazyswarm2's ``uav_trajectory``
reads (``Trajectory.loadcsv``): header ``Duration,x^0,...,x^7,y^0,...,yaw^7``, a row a
piece.

Fit: one least-squares spline of degree 7 (C⁶ at a simple knot) per drone through the flown
straight segments (CHECKS_PER_STEP points a step), its knots placed where needed: a knot
interval whose error is above `tolerance` is halved (on a sample time) until every one
keeps it or is one step τ long, and then the knots at its ends are repeated (up to
MAX_MULTIPLICITY times: the path stays C², its acceleration continuous) so that it may
turn there; no piece is longer than MAX_PIECE_S. Each knot interval is
one piece; its coefficients are the spline's Taylor coefficients at the piece start. Yaw is
0. The error is measured after rounding to float32, against the straight segments at four
points a step. A drone with more than MAX_PIECES pieces gets several uploads (files
``drone_000_0.csv``, ``drone_000_1.csv``, ...), each to fly right after the one before;
a leg's first sample ends a piece and an upload never spans two legs. ``fit.json`` lists,
per drone, each upload's leg, start time and pieces, and the fit's error.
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
MAX_PIECE_S = 5.0  # s, longest piece (float32 powers of t up to t⁷ stay well conditioned)
FIT_TOLERANCE = 0.015  # m, the fit aims below this (the goal is 2 cm)
CHECKS_PER_STEP = 4  # points a step the error is measured at
CRAZYFLIE_FOLDER = "crazyflie"
_UPLOAD = re.compile(r"drone_\d{3,}_\d+\.csv")  # the files `write_crazyflie` names
CRAZYFLIE_HEADER = "Duration," + ",".join(f"{a}^{j}" for a in ("x", "y", "z", "yaw")
                                          for j in range(DEGREE + 1))


class Pieces(NamedTuple):
    """One drone's trajectory: piece durations and coefficients (lowest power first)."""

    durations: np.ndarray  # (P,) float, s
    coefficients: np.ndarray  # (P, 4, 8) float: x, y, z, yaw


def evaluate(pieces: Pieces, t: np.ndarray, *, float32: bool = False) -> np.ndarray:
    """(K, 3) float, m: the trajectory's position at times `t` (K,) s from its start (as
    the Crazyflie evaluates it: Horner's rule in the piece's own time; in float32 with
    `float32`). Before 0 it is at its start, after its end at its end."""
    kind = np.float32 if float32 else np.float64
    dur = pieces.durations.astype(kind)
    starts = np.concatenate([[0.0], np.cumsum(dur, dtype=kind)[:-1]]).astype(kind)
    t = np.clip(np.asarray(t, dtype=kind), 0, float(np.sum(dur, dtype=kind)))
    i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(dur) - 1)
    local = np.minimum(t - starts[i], dur[i]).astype(kind)
    c = pieces.coefficients.astype(kind)[i, :3, :]  # (K, 3, 8)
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
    check_t, check_p = _polyline(t, xyz, CHECKS_PER_STEP)
    count = max(1, math.ceil((t[-1] - t[0]) / MAX_PIECE_S - 1e-9))
    # interior knot -> multiplicity m (the spline is C^(7-m) there)
    knot = {float(t[round(k)]): 1 for k in np.linspace(0, len(t) - 1, count + 1)[1:-1]}
    for k in () if breaks is None else breaks:
        if 0 < k < len(t) - 1:
            knot[float(t[k])] = 1
    fitted = None  # the last fit whose every value is finite: (spline, edges, knots)
    while True:
        interior = sorted(knot)
        edges = np.concatenate([[t[0]], interior, [t[-1]]])
        knots = np.concatenate([[t[0]] * (DEGREE + 1),
                                [k for k in interior for _ in range(knot[k])],
                                [t[-1]] * (DEGREE + 1)])
        spline = make_lsq_spline(check_t, check_p, knots, k=DEGREE)
        err = np.linalg.norm(spline(check_t) - check_p, axis=1)
        if not np.all(np.isfinite(err)) and fitted is not None:
            spline, edges, knot = fitted  # too many knots for the points: the last good fit
            break
        fitted = spline, edges, dict(knot)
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
                if end in knot and knot[end] < MAX_MULTIPLICITY:
                    knot[end] += 1
                    changed = True
        if not changed:
            break
    starts, durations = edges[:-1], np.diff(edges)
    coef = np.zeros((len(starts), 4, DEGREE + 1))
    for j in range(DEGREE + 1):
        coef[:, :3, j] = spline(starts, nu=j) / math.factorial(j)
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
        uploads = []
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
        drones.append({"name": name, "pieces": len(pieces.durations), "max_error": error,
                       "uploads": uploads})
    for stale in out.iterdir():  # an earlier export's uploads; no other file is touched
        if _UPLOAD.fullmatch(stale.name) and stale not in paths and not stale.is_dir():
            stale.unlink()
    summary = {"degree": DEGREE, "max_pieces_per_upload": MAX_PIECES,
               "tolerance": tolerance, "unit": "m",
               "max_error": max((d["max_error"] for d in drones), default=0.0),
               "max_pieces": max((d["pieces"] for d in drones), default=0),
               "drones": drones}
    atomic_write_json(out / "fit.json", summary)
    paths.append(out / "fit.json")
    return paths
