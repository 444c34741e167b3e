"""A lower bound from one instant: the UAVs that must all be in one thin strip then cannot
keep their separation across its free width (two groups meeting head-on in a corridor).

The argument, for a fixed assignment (UAV u from a_u to q_u), UAVs kept d apart at every
step's end and keeping clearance R = r + d_obs (less CLEARANCE_SLACK) from every static
obstacle's centre there, moving at most s τ a step (s: the most ground speed), inside the
workspace, all within the arrival tolerance of their targets at step T:

1. **Lenses.** At step k, UAV u is within k s τ of a_u and within (T − k) s τ + tol of q_u:
   in the lens where those two discs meet. A lens is thin across the way when T is close
   to the least steps the straight line needs.
2. **A strip.** Take a direction e (each UAV's way from start to target, up to sign) and a
   group G of UAVs whose lenses' extents along e all lie in an interval of width w < d.
   At step k any two of them are at most w apart along e and at least d apart, so at least
   √(d² − w²) apart across it: sorted across, they span at least (|G| − 1) √(d² − w²).
   They all lie across e within the union of their lenses' extents, and within the free
   part of the strip (the interval along e swept across): an extent across is left out
   only where a single keep-out disc holds the strip's whole width there (a disc is
   convex: it then holds every point of it). If the span needed is more than the room,
   no schedule arrives by step T.
3. **The bound.** A schedule arriving by step T also arrives by T + 1 (hovering), so T is
   raised from the straight lines' steps while some step k and group G rule it out; the
   bound is the first T not ruled out.

Only a fixed assignment (a free one has no lens per UAV), 2D, static obstacles, at most
MAX_UAVS UAVs and MAX_EXTRA steps above the straight lines. Ruling out fewer T only
weakens the bound; a run with safety or workspace violations may beat it.
"""

from __future__ import annotations

import math

import numpy as np

MAX_UAVS = 48  # UAVs up to which the snapshot is tried (above: 0)
MAX_EXTRA = 40  # steps above the straight lines' the bound may rise


def _extent(a: np.ndarray, r1: float, q: np.ndarray, r2: np.ndarray, v: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """The least and most v · p (N,) m over the lens of each row: the discs of radius r1 m
    round a (N, 2) m and r2 (N,) m round q (N, 2) m, both non-empty and meeting. The
    extremes are the discs' own extreme points that lie in the other disc, or the points
    where the two circles cross."""
    out = []
    for sign in (1.0, -1.0):
        w = sign * v
        cands = []
        for c, r, other, r_other in ((a, r1, q, r2), (q, r2, a, np.full(len(a), r1))):
            p = c + np.asarray(r)[..., None] * w
            ok = np.linalg.norm(p - other, axis=1) <= r_other + 1e-9
            cands.append(np.where(ok, p @ w, -np.inf))
        gap = q - a
        dist = np.maximum(np.linalg.norm(gap, axis=1), 1e-12)
        u = gap / dist[:, None]
        x = (dist ** 2 + r1 ** 2 - r2 ** 2) / (2.0 * dist)
        h2 = r1 ** 2 - x ** 2
        h = np.sqrt(np.maximum(h2, 0.0))
        perp = np.column_stack([-u[:, 1], u[:, 0]])
        for k in (1.0, -1.0):
            p = a + x[:, None] * u + k * h[:, None] * perp
            cands.append(np.where(h2 >= 0.0, p @ w, -np.inf))
        out.append(sign * np.max(cands, axis=0))
    return out[1], out[0]


def _lenses(starts: np.ndarray, ends: np.ndarray, near: float, far: np.ndarray,
            e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Each lens's extent along e and across it, (N,) m each (lo, hi along; lo, hi
    across), the discs of radius near m round starts (N, 2) m and far (N,) m round ends
    (N, 2) m; None when some lens is empty (the straight line alone rules T out)."""
    dist = np.linalg.norm(ends - starts, axis=1)
    if np.any(dist > near + far + 1e-12):
        return None
    lo, hi = _extent(starts, near, ends, far, e)
    alo, ahi = _extent(starts, near, ends, far, np.array([-e[1], e[0]]))
    return lo, hi, alo, ahi


def _room(lo: float, hi: float, across_lo: float, across_hi: float, e: np.ndarray,
          centers: np.ndarray, keep: np.ndarray) -> float:
    """m: the room across e, within [across_lo, across_hi], from the first to the last
    across coordinate at which no single keep-out disc (centres (M, 2) m, radii keep (M,) m)
    holds the strip's whole width lo..hi along e. A disc centred c_e along, c_s across,
    radius R, holds it where |p − c_s| < √(R² − m²), m = max(|lo − c_e|, |hi − c_e|)."""
    side = np.array([-e[1], e[0]])
    along, across = centers @ e, centers @ side
    m = np.maximum(np.abs(lo - along), np.abs(hi - along))
    h = np.sqrt(np.maximum(keep * keep - m * m, 0.0))
    held = m < keep
    a_lo, a_hi = (across - h)[held], (across + h)[held]
    first, last = across_lo, across_hi
    for _ in range(len(a_lo) + 1):  # open intervals: step over each one the point is in
        inside = (a_lo < first) & (first < a_hi)
        if not inside.any():
            break
        first = float(a_hi[inside].max())
    for _ in range(len(a_lo) + 1):
        inside = (a_lo < last) & (last < a_hi)
        if not inside.any():
            break
        last = float(a_lo[inside].min())
    return max(last - first, 0.0)


def _ruled_out(starts: np.ndarray, ends: np.ndarray, steps: int, d: float, reach: float,
               tolerance: float, centers: np.ndarray, keep: np.ndarray, bounds: np.ndarray,
               directions: list[np.ndarray]) -> bool:
    """Whether no schedule arrives by step `steps` (module docstring, 1-2); reach: m, the
    most a step moves a UAV."""
    for k in range(1, steps):
        near, far = k * reach, np.full(len(starts), (steps - k) * reach + tolerance)
        for e in directions:
            lens = _lenses(starts, ends, near, far, e)
            if lens is None:
                return True
            lo, hi, alo, ahi = lens
            thin = hi - lo < d  # only these fit in a strip narrower than d
            if thin.sum() < 2:
                continue
            lo, hi, alo, ahi = lo[thin], hi[thin], alo[thin], ahi[thin]
            corners = np.array([[x, y] for x in bounds[0] for y in bounds[1]]) @ np.array(
                [-e[1], e[0]])  # the workspace across e (a superset of any strip's)
            alo, ahi = np.maximum(alo, corners.min()), np.minimum(ahi, corners.max())
            # groups: every UAV whose extent along e lies in [lo_i, hi_j], over i and j
            inside = (lo[None, None, :] >= lo[:, None, None]) & (
                hi[None, None, :] <= hi[None, :, None])  # (i, j, member)
            width = hi[None, :] - lo[:, None]  # (i, j) m
            count = inside.sum(axis=2)
            need = (count - 1) * np.sqrt(np.maximum(d * d - width * width, 0.0))  # m
            low = np.where(inside, alo[None, None, :], np.inf).min(axis=2)
            high = np.where(inside, ahi[None, None, :], -np.inf).max(axis=2)
            if np.any((width < d) & (count >= 2) & (need > high - low + 1e-9)):
                return True
            for i, j in zip(*np.nonzero((width < d) & (count >= 2)), strict=True):
                room = _room(float(lo[i]), float(hi[j]), float(low[i, j]), float(high[i, j]),
                             e, centers, keep)
                if need[i, j] > room + 1e-9:
                    return True
    return False


def snapshot_bound(starts: np.ndarray, ends: np.ndarray, d: float, speed: float, tau: float,
                   tolerance: float, centers: np.ndarray, keep: np.ndarray,
                   bounds: np.ndarray) -> int:
    """Steps no run keeping the hard constraints can beat because a group of UAVs must be in
    one thin strip at once (module docstring): starts and ends (N, 2) m, each UAV's start
    and target under a fixed assignment; d m, the least separation; speed m/s, the most
    ground speed; static keep-out discs at centers (M, 2) m of radii keep (M,) m; bounds
    (2, 2) m, the workspace; 0 above MAX_UAVS UAVs or when no step is ruled out."""
    if len(starts) > MAX_UAVS or len(starts) < 2:
        return 0
    reach = speed * tau
    way = np.linalg.norm(ends - starts, axis=1)
    straight = max(math.ceil((float(way.max()) - tolerance) / reach - 1e-9), 0)
    directions: list[np.ndarray] = []
    for g in (ends - starts)[way > 0.0] / way[way > 0.0, None]:
        g = g if (g[0], g[1]) >= (0.0, 0.0) else -g
        if not any(abs(float(g @ h)) > 1.0 - 1e-9 for h in directions):
            directions.append(g)
    steps = straight
    while steps < straight + MAX_EXTRA and _ruled_out(
            starts, ends, steps, d, reach, tolerance, centers, keep, bounds, directions):
        steps += 1
    return steps if steps > straight else 0
