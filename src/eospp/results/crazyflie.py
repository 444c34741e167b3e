"""Crazyflie trajectories: the flown path as piecewise polynomials of the 7th order.

The Crazyflie's high-level commander flies a trajectory of pieces, each a duration and
four polynomials of degree 7 (x, y, z, yaw; 8 coefficients each, lowest power first, in the
piece's own time from 0 to its duration), stored as float32 in a 4 KB memory: 31 pieces
at most (132 bytes each). The files are the CSV that Crazyswarm2's ``uav_trajectory``
reads (``Trajectory.loadcsv``): header ``Duration,x^0,...,x^7,y^0,...,yaw^7``, a row a
piece.

Fit: one least-squares spline of degree 7 (C⁶ at a simple knot) per drone through the flown
straight segments (FIT_POINTS_PER_STEP points a step; compiled: the banded normal equations
of the B-spline basis and their Cholesky factor, `_lsq_spline_errors`), padded with PAD_S
of the first step's motion before and the last's after (the spline's free ends lie there,
not in the show), its knots placed where needed: a knot interval whose error is above
`tolerance` is halved (on a sample time) until every one keeps it or is one step τ long,
and then the knots at its ends are repeated (up to MAX_MULTIPLICITY times: the path stays
C², its acceleration continuous) so that it may turn there (the search compiled:
`_knot_search`); no piece is longer than MAX_PIECE_S. Each knot interval is one piece; its
coefficients are the spline's, expanded about the piece's start. Yaw is 0. The error is
measured after rounding to float32, against the straight segments at CHECKS_PER_STEP points
a step. A drone with more than MAX_PIECES pieces gets several uploads (files
``drone_000_0.csv``, ``drone_000_1.csv``, ...), each to fly right after the one before; a
leg's first sample ends a piece and an upload never spans two legs. ``fit.json`` lists, per
drone, each upload's leg, start time and pieces, the fit's error, and the largest speed
(m/s) and acceleration (m/s²) of the polynomials (CHECKS_PER_STEP points a step): what the
Crazyflie is asked to fly, which smoothing can make larger than the flown path's.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.interpolate import BSpline

from eospp.kernels import compiled
from eospp.results.files import atomic_write_json, atomic_write_text

DEGREE = 7
MAX_PIECES = 31  # pieces of one upload: 4096 B of trajectory memory / 132 B a piece
MAX_MULTIPLICITY = 5  # a knot's, at most: the trajectory stays C² (acceleration continuous)
PAD_S = 1.0  # s, the first and last steps' motion carried on, for the fit's free ends
MAX_PIECE_S = 5.0  # s, longest piece (float32 powers of t up to t⁷ stay well conditioned)
FIT_TOLERANCE = 0.015  # m, the fit aims below this (the goal is 2 cm)
FIT_POINTS_PER_STEP = 8  # points a step of the straight segments the spline is fitted to
CHECKS_PER_STEP = FIT_POINTS_PER_STEP  # points a step the error (and the fit.json
# extremes) are measured at: the fit points within the show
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
    out = np.empty((len(t), 3), dtype=kind)
    _horner(np.ascontiguousarray(c, dtype=kind), i.astype(np.int64), local, out)
    return out.astype(float)


@compiled
def _horner(c, piece, local, out):
    """out[m] = Σ_j c[piece[m], :, j] local[m]^j by Horner's rule from the highest power,
    in the arrays' own precision (float32 as the Crazyflie): c (P, 3, 8), piece (K,) int,
    local (K,), out (K, 3)."""
    degree = c.shape[2] - 1
    for m in range(local.size):
        x = local[m]
        p = piece[m]
        for a in range(3):
            v = c[p, a, degree]
            for j in range(degree - 1, -1, -1):
                v = v * x + c[p, a, j]
            out[m, a] = v


@compiled
def _reciprocals(knots, span, k, out):
    """The reciprocals of the knot differences `_basis` divides by in interval `span`
    (out[j, r] = 1 / (knots[span + r + 1] − knots[span + 1 − j + r])), computed once an
    interval: its points share them."""
    for j in range(1, k + 1):
        for r in range(j):
            out[j, r] = 1.0 / (knots[span + r + 1] - knots[span + 1 - j + r])


@compiled
def _basis(knots, span, x, k, inverse, out, left, right):
    """The k + 1 B-spline basis functions of degree k non-zero at x in knot interval
    `span` (knots[span] <= x < knots[span + 1], a non-empty one), into out: the
    Cox-de Boor recursion (Piegl & Tiller, The NURBS Book, A2.2), with the interval's
    `_reciprocals`."""
    out[0] = 1.0
    for j in range(1, k + 1):
        left[j] = x - knots[span + 1 - j]
        right[j] = knots[span + j] - x
        saved = 0.0
        for r in range(j):
            temp = out[r] * inverse[j, r]
            out[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        out[j] = saved


@compiled
def _span(knots, count, span, x):
    """The knot interval holding x, searched forward from `span` (x sorted ascending):
    the last non-empty one with knots[span] <= x (count basis functions)."""
    while span < count - 1 and x >= knots[span + 1]:
        span += 1
    return span


@compiled
def _lsq_spline_errors(fit_t, fit_p, knots, first, coef, err):
    """The least-squares spline of degree DEGREE through points (fit_t (M,) sorted,
    fit_p (M, 3)) on `knots`, by its banded normal equations and their Cholesky factor,
    into coef (nb, 3); and its distance from the points first, first + 1, … (as many as
    err has) into err (C,). Returns False when the equations are singular (a knot
    interval without the points to fix its coefficients), and then leaves err undefined.
    The data are taken relative to their first point, so the squares stay well scaled."""
    k = 7
    nb = knots.size - k - 1
    band = np.zeros((nb, k + 1))  # band[i, i - j] = (BᵀB)[i, j], j <= i
    rhs = np.zeros((nb, 3))
    spans = np.empty(fit_t.size, dtype=np.int64)
    values = np.empty((fit_t.size, k + 1))  # each point's non-zero basis functions
    left = np.empty(k + 1)
    right = np.empty(k + 1)
    inverse = np.empty((k + 1, k))
    o0, o1, o2 = fit_p[0, 0], fit_p[0, 1], fit_p[0, 2]
    span = k
    last = -1
    for m in range(fit_t.size):
        span = _span(knots, nb, span, fit_t[m])
        if span != last:
            _reciprocals(knots, span, k, inverse)
            last = span
        spans[m] = span
        basis = values[m]
        _basis(knots, span, fit_t[m], k, inverse, basis, left, right)
        y0, y1, y2 = fit_p[m, 0] - o0, fit_p[m, 1] - o1, fit_p[m, 2] - o2
        for a in range(k + 1):
            i = span - k + a
            ba = basis[a]
            rhs[i, 0] += ba * y0
            rhs[i, 1] += ba * y1
            rhs[i, 2] += ba * y2
            for b in range(a + 1):
                band[i, a - b] += ba * basis[b]
    scale = 0.0
    for i in range(nb):
        scale = max(scale, band[i, 0])
    for i in range(nb):  # band Cholesky in place: band[i, i - j] = L[i, j]
        for j in range(max(0, i - k), i + 1):
            acc = band[i, i - j]
            for q in range(max(0, i - k), j):
                acc -= band[i, i - q] * band[j, j - q]
            if i == j:
                if not acc > 1e-13 * scale:
                    return False
                band[i, 0] = math.sqrt(acc)
            else:
                band[i, i - j] = acc / band[j, 0]
    for d in range(3):  # L z = rhs, then Lᵀ c = z
        for i in range(nb):
            acc = rhs[i, d]
            for q in range(max(0, i - k), i):
                acc -= band[i, i - q] * coef[q, d]
            coef[i, d] = acc / band[i, 0]
        for i in range(nb - 1, -1, -1):
            acc = coef[i, d]
            for q in range(i + 1, min(nb, i + k + 1)):
                acc -= band[q, q - i] * coef[q, d]
            coef[i, d] = acc / band[i, 0]
    for i in range(nb):
        coef[i, 0] += o0
        coef[i, 1] += o1
        coef[i, 2] += o2
    for e in range(err.size):
        m = first + e
        span = spans[m]
        v0 = v1 = v2 = 0.0
        for a in range(k + 1):
            c = span - k + a
            v0 += values[m, a] * coef[c, 0]
            v1 += values[m, a] * coef[c, 1]
            v2 += values[m, a] * coef[c, 2]
        d0, d1, d2 = v0 - fit_p[m, 0], v1 - fit_p[m, 1], v2 - fit_p[m, 2]
        err[e] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return True


@compiled
def _knot_search(t, fit_t, fit_p, first, checks, tolerance, most, multiplicity, knots,
                 coef):
    """The knot search of `fit_pieces` (module docstring), compiled: fit, then halve every
    piece whose largest error at the check points (fit points first, first + 1, … as many
    as `checks`, CHECKS_PER_STEP a step from the show's start) is above `tolerance`, on a
    sample (the earlier of two equally near its middle), or, one step long, repeat the
    knots at its ends (up to `most` times), until no piece changes or a fit gets worse by
    more than the tolerance (the last sound fit is kept). multiplicity: (K,) int, each
    sample's knot multiplicity, in (the start) and out (the fit's); knots, coef: room
    for the fit's knot vector and coefficients (nb, 3), written. Returns the length of the
    knot vector written (its first len − DEGREE − 1 rows of coef), or −1 when the first
    fit is singular."""
    k = 7
    per_step = (checks - 1) // (t.size - 1)
    err = np.empty(checks)
    kept = -1.0  # the last sound fit's largest error
    saved = multiplicity.copy()
    saved_knots = np.empty(knots.size)
    saved_coef = np.empty(coef.shape)
    saved_used = 0
    while True:
        used = 0
        for _ in range(k + 1):
            knots[used] = fit_t[0]
            used += 1
        for s in range(t.size):
            for _ in range(multiplicity[s]):
                knots[used] = t[s]
                used += 1
        for _ in range(k + 1):
            knots[used] = fit_t[fit_t.size - 1]
            used += 1
        nb = used - k - 1
        sound = _lsq_spline_errors(fit_t, fit_p, knots[:used], first, coef[:nb], err)
        worst_all = 0.0
        finite = True
        for e in range(checks):
            if not math.isfinite(err[e]):
                finite = False
            worst_all = max(worst_all, err[e])
        if kept >= 0.0 and not (sound and finite and worst_all <= kept + tolerance):
            multiplicity[:] = saved  # too many knots for the points: the last good fit
            knots[:saved_used] = saved_knots[:saved_used]
            coef[:saved_used - k - 1] = saved_coef[:saved_used - k - 1]
            return saved_used
        if not sound:
            return -1
        kept = worst_all
        saved[:] = multiplicity
        saved_knots[:used] = knots[:used]
        saved_coef[:nb] = coef[:nb]
        saved_used = used
        changed = False
        a = 0  # the piece from sample a to the next knot b
        while a < t.size - 1:
            b = a + 1
            while multiplicity[b] == 0:
                b += 1
            stop = b * per_step + (1 if b == t.size - 1 else 0)
            worst = 0.0
            for e in range(a * per_step, stop):
                worst = max(worst, err[e])
            if worst > tolerance:
                mid = (a + b) // 2
                if a < mid < b and saved[mid] == 0 and multiplicity[mid] == 0:
                    multiplicity[mid] = 1
                    changed = True
                else:
                    for end in (a, b):
                        if multiplicity[end] < most:
                            multiplicity[end] += 1
                            changed = True
            a = b
        if not changed:
            return used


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
    first = pad * FIT_POINTS_PER_STEP  # the fit point at the show's start: from there on
    # the fit points are the check points (CHECKS_PER_STEP == FIT_POINTS_PER_STEP)
    count = max(1, math.ceil((t[-1] - t[0]) / MAX_PIECE_S - 1e-9))
    # each sample's knot multiplicity m (0: none; the spline is C^(7-m) there); the show's
    # ends are knots, and every leg's first sample
    multiplicity = np.zeros(len(t), dtype=np.int64)
    multiplicity[[round(k) for k in np.linspace(0, len(t) - 1, count + 1)]] = 1
    for k in () if breaks is None else breaks:
        if 0 < k < len(t) - 1:
            multiplicity[k] = 1
    coef = np.empty((len(fit_t) + 3 * (DEGREE + 1) + MAX_MULTIPLICITY * len(t), 3))  # room
    knots = np.empty(len(fit_t) + 3 * (DEGREE + 1) + MAX_MULTIPLICITY * len(t))
    used = _knot_search(t, fit_t, fit_p, first, len(check_t), tolerance, MAX_MULTIPLICITY,
                        multiplicity, knots, coef)
    if used < 0:  # the first fit: too few points for even the fewest pieces
        raise ValueError("crazyflie fit: too few points for a spline of degree 7")
    knots = knots[:used]
    spline = BSpline.construct_fast(knots, coef[:used - DEGREE - 1].copy(), DEGREE)
    edges = t[np.flatnonzero(multiplicity)]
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
    table = np.column_stack([pieces.durations, pieces.coefficients.reshape(
        len(pieces.durations), -1)])
    row = ",".join(["%.9g"] * table.shape[1]) + "\n"  # as f"{v:.9g}", one call a file
    path = Path(path)
    atomic_write_text(path, f"{CRAZYFLIE_HEADER}\n" + (row * len(table)) % tuple(
        table.ravel().tolist()))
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
    written = {p.name for p in paths}
    for stale in out.iterdir():  # an earlier export's uploads; no other file is touched
        if _UPLOAD.fullmatch(stale.name) and stale.name not in written and not stale.is_dir():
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
