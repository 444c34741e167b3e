"""Distances between linearly moving points and obstacles over one planning step, in 2D
and 3D.

Every motion in eospp is a straight line travelled at constant velocity during one step
(paper eq. 1 and 2), so the minimum distance between two moving points over the step is the
distance from the origin to a segment in relative coordinates, in any dimension D. Discs and
spheres (balls) reduce to their centres: the distance to a ball's boundary is the centre
distance minus its radius. A finite vertical cylinder (3D buildings and pillars) has no
closed form over a step; its signed distance is convex in the point, so the minimum along
the step's straight motion is found by golden-section search, exact to 1e-12 of the step.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

TINY = np.finfo(float).tiny  # smallest normal float64


def min_distance_xy(
    rx: np.ndarray, ry: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> np.ndarray:
    """Minimum of ``|(rx, ry) + s (dx, dy)|`` over s in [0, 1], by components.

    (rx, ry): relative position at step start, m; (dx, dy): change of the relative position
    over the step, m. Any broadcastable shapes; the component form is the hot path of the
    fitness evaluation (no trailing axis of length 2 to reduce over).
    """
    dd = dx * dx + dy * dy
    s = np.asarray(rx * dx + ry * dy)  # broadcast shape of all four (0-d for scalars)
    # s = clip(-r0·d / |d|², 0, 1). Dividing by max(|d|², TINY) instead of masking |d|² = 0
    # gives the same s wherever |d|² >= TINY and s = 0 where d = 0 (then r0·d = 0 too).
    s /= np.maximum(dd, TINY)
    np.negative(s, out=s)
    np.maximum(s, 0.0, out=s)
    np.minimum(s, 1.0, out=s)
    cx = rx + s * dx
    cy = ry + s * dy
    return np.sqrt(cx * cx + cy * cy)


def min_distance_over_step(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
    """Minimum of ``|rel_start + s * rel_displacement|`` over s in [0, 1].

    rel_start: (..., D) float, m — position of one point relative to the other at step start.
    rel_displacement: (..., D) float, m — change of that relative position over the step.
    Both broadcast against each other; returns the broadcast shape without the last axis.
    D = 2 takes the component form (`min_distance_xy`), any other D `min_distance_nd`.
    """
    if np.shape(rel_start)[-1] == 2 and np.shape(rel_displacement)[-1] == 2:
        return min_distance_xy(rel_start[..., 0], rel_start[..., 1], rel_displacement[..., 0],
                               rel_displacement[..., 1])
    return min_distance_nd(rel_start, rel_displacement)


def min_distance_nd(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
    """`min_distance_over_step` for any dimension D, by a reduction over the last axis.

    The same formula as `min_distance_xy`: s = clip(-r0·d / |d|², 0, 1), |r0 + s d|.
    rel_start, rel_displacement: (..., D) float, m, broadcastable; returns the broadcast
    shape without the last axis.
    """
    return closest_approach(rel_start, rel_displacement)[1]


def closest_approach(rel_start: np.ndarray, rel_displacement: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """When and how close ``|rel_start + s * rel_displacement|`` is smallest over s in [0, 1].

    rel_start, rel_displacement: (..., D) float, m, broadcastable. Returns the fraction of
    the step s (broadcast shape without the last axis, in [0, 1]; 0 for no relative motion)
    and the minimum distance there, m (`min_distance_nd`).
    """
    r0 = np.asarray(rel_start, dtype=float)
    d = np.asarray(rel_displacement, dtype=float)
    dd = np.einsum("...k,...k->...", d, d)
    s = np.asarray(-np.einsum("...k,...k->...", *np.broadcast_arrays(r0, d)))
    s /= np.maximum(dd, TINY)
    np.clip(s, 0.0, 1.0, out=s)
    closest = r0 + s[..., None] * d
    return s, np.sqrt(np.einsum("...k,...k->...", closest, closest))


def segment_min_distance(
    a_start: np.ndarray, a_end: np.ndarray, b_start: np.ndarray, b_end: np.ndarray
) -> np.ndarray:
    """Minimum distance between points moving linearly a_start→a_end and b_start→b_end.

    The two motions share the same time span, so this is the closest approach in time, not
    the distance between the two segments as sets. All arrays (..., 2) float, m.
    """
    rel_start = a_start - b_start
    return min_distance_over_step(rel_start, (a_end - b_end) - rel_start)


def endpoint_distance(rel_start: np.ndarray, rel_displacement: np.ndarray) -> np.ndarray:
    """Distance at the end of the step: ``|rel_start + rel_displacement|`` (the paper's check)."""
    end = rel_start + rel_displacement
    return np.sqrt(np.einsum("...k,...k->...", end, end))


def min_distance_to_ball(rel_start: np.ndarray, rel_displacement: np.ndarray,
                         radius: np.ndarray | float) -> np.ndarray:
    """Minimum over the step of the signed distance from a moving point to a moving disc
    (2D) or sphere (3D): the centre distance minus the radius, negative inside.

    rel_start: (..., D) float, m, the point minus the ball's centre at step start;
    rel_displacement: (..., D) float, m, the point's displacement minus the ball's;
    radius: float or array broadcasting against (...), m.
    """
    return min_distance_over_step(rel_start, rel_displacement) - radius


def cylinder_distance(rel: np.ndarray, radius: np.ndarray | float, bottom: np.ndarray | float,
                      top: np.ndarray | float) -> np.ndarray:
    """Signed distance from points to a solid finite vertical cylinder (side and caps).

    rel: (..., 3) float, m, each point minus (cx, cy, 0), where (cx, cy) is the axis;
    radius, bottom, top: floats or arrays broadcasting against (...), m, with the cylinder
    spanning z in [bottom, top]. Returns (...) float, m: the Euclidean distance to the
    solid outside it, minus the depth (distance to the surface) inside. In the (ρ, z)
    half-plane the cylinder is a rectangle, so this is the box distance there; it is convex
    in the point, as the signed distance to any convex set is.
    """
    rel = np.asarray(rel, dtype=float)
    return _cylinder_xyz(rel[..., 0], rel[..., 1], rel[..., 2], radius, bottom, top)


def cylinder_nearest_points(rel: np.ndarray, radius: np.ndarray | float,
                            bottom: np.ndarray | float, top: np.ndarray | float) -> np.ndarray:
    """The point of a solid finite vertical cylinder nearest to each point outside it.

    rel, radius, bottom, top as `cylinder_distance`. Returns (..., 3) float, m, relative to
    (cx, cy, 0) as rel is: the radial part clipped to the radius, z clipped into
    [bottom, top] (the box projection in the (ρ, z) half-plane), so |rel − nearest| is
    `cylinder_distance` outside the cylinder (a point inside is its own nearest point).
    """
    rel = np.asarray(rel, dtype=float)
    rho = np.hypot(rel[..., 0], rel[..., 1])
    scale = np.minimum(1.0, np.asarray(radius, dtype=float) / np.maximum(rho, TINY))
    return np.stack([rel[..., 0] * scale, rel[..., 1] * scale,
                     np.clip(rel[..., 2], bottom, top)], axis=-1)


def _cylinder_xyz(x: np.ndarray, y: np.ndarray, z: np.ndarray, radius, bottom, top
                  ) -> np.ndarray:
    """`cylinder_distance` by components."""
    radial = np.hypot(x, y) - radius  # > 0: outside the side
    vertical = np.maximum(bottom - z, z - top)  # > 0: below or above
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(vertical, 0.0))
    return outside + np.minimum(np.maximum(radial, vertical), 0.0)


def _cylinder_slope_sign(x, y, z, dx, dy, dz, radius, bottom, top) -> np.ndarray:
    """A positive multiple of the distance's derivative along (dx, dy, dz) at points outside
    the cylinder: the displacement dotted with the vector from the closest point (the
    distance to a convex set is differentiable outside it, with that unit vector as its
    gradient)."""
    rho = np.hypot(x, y)
    excess = np.maximum(rho - radius, 0.0) / np.maximum(rho, TINY)  # 0 over/under the caps
    above = np.where(z > top, z - top, np.where(z < bottom, z - bottom, 0.0))
    return excess * (x * dx + y * dy) + above * dz


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618..., the golden section's shrink factor
SEARCH_TOLERANCE = 1e-12  # width of the final bracket in s
SEARCH_ITERATIONS = math.ceil(math.log(SEARCH_TOLERANCE) / math.log(GOLDEN))  # 58


def min_distance_to_cylinder(rel_start: np.ndarray, rel_displacement: np.ndarray,
                             radius: np.ndarray | float, bottom: np.ndarray | float,
                             top: np.ndarray | float) -> np.ndarray:
    """Minimum over s in [0, 1] of `cylinder_distance(rel_start + s rel_displacement, ...)`.

    rel_start: (..., 3) float, m, the point minus the cylinder's (cx, cy, 0) at step start;
    rel_displacement: (..., 3) float, m, the point's displacement minus the cylinder's (a
    static cylinder: the point's displacement); radius, bottom, top as `cylinder_distance`.
    Returns the broadcast shape without the last axis, m.

    The signed distance is convex in the point and the point is affine in s, so it is convex
    in s. Where the motion starts outside and moving away, the minimum is at s = 0; where
    it ends outside and still approaching, at s = 1 (both exact). Elsewhere a golden-section
    search keeps a minimiser inside its bracket, shrunk to 1e-12 of the step; the distance
    is 1-Lipschitz in the point, so the result is within |rel_displacement| * 1e-12 m above
    the exact minimum.
    """
    r0 = np.asarray(rel_start, dtype=float)
    d = np.asarray(rel_displacement, dtype=float)
    shape = np.broadcast_shapes(r0.shape[:-1], d.shape[:-1], np.shape(radius),
                                np.shape(bottom), np.shape(top))

    def flat(a: np.ndarray) -> np.ndarray:
        return np.broadcast_to(a, shape).ravel()

    x0, y0, z0 = (flat(r0[..., k]) for k in range(3))
    dx, dy, dz = (flat(d[..., k]) for k in range(3))
    rad, lo, hi = (flat(np.asarray(v, dtype=float)) for v in (radius, bottom, top))
    x1, y1, z1 = x0 + dx, y0 + dy, z0 + dz
    f0 = _cylinder_xyz(x0, y0, z0, rad, lo, hi)
    f1 = _cylinder_xyz(x1, y1, z1, rad, lo, hi)
    best = np.minimum(f0, f1)
    leaving = (f0 > 0.0) & (_cylinder_slope_sign(x0, y0, z0, dx, dy, dz, rad, lo, hi) >= 0.0)
    arriving = (f1 > 0.0) & (_cylinder_slope_sign(x1, y1, z1, dx, dy, dz, rad, lo, hi) <= 0.0)
    k = np.flatnonzero(~(leaving | arriving))  # the minimum may lie inside the step
    if k.size:
        cols = [a[k] for a in (x0, y0, z0, dx, dy, dz, rad, lo, hi)]
        best[k] = np.minimum(best[k], _golden_min(
            lambda s: _cylinder_xyz(cols[0] + s * cols[3], cols[1] + s * cols[4],
                                    cols[2] + s * cols[5], *cols[6:]), k.size))
    return best.reshape(shape)


def _golden_min(f: Callable[[np.ndarray], np.ndarray], n: int) -> np.ndarray:
    """Golden-section minimum over s in [0, 1] of n functions convex in s, evaluated
    together: f maps s (n,) to (n,). Returns (n,): the least value evaluated."""
    lo, hi = np.zeros(n), np.ones(n)
    c, e = hi - GOLDEN, lo + GOLDEN  # the two inner points, c < e
    fc, fe = f(c), f(e)
    for _ in range(SEARCH_ITERATIONS):
        left = fc < fe  # a minimiser lies in [lo, e]; on a tie, in [c, hi]
        lo = np.where(left, lo, c)
        hi = np.where(left, e, hi)
        x = np.where(left, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
        fx = f(x)
        c, e, fc, fe = (np.where(left, x, e), np.where(left, c, x),
                        np.where(left, fx, fe), np.where(left, fc, fx))
    return np.minimum(fc, fe)


def pair_differences(points: np.ndarray, i: np.ndarray, j: np.ndarray) -> list[np.ndarray]:
    """points[i] - points[j] by components: D arrays of (K,) float, one an axis, for
    points (N, D) and pair indices i, j (K,) int. numpy gathers (K,) from a column about
    ten times faster than (K, D) rows; the values are those of the row form bit for bit."""
    return [points[:, k][i] - points[:, k][j] for k in range(points.shape[1])]


def norms(vectors: np.ndarray) -> np.ndarray:
    """(K,) float: the lengths of (K, D) vectors. In 2D by np.hypot, which the planar code
    has always measured with (its last bits are in the recorded trajectories); in 3D the
    Euclidean norm."""
    if vectors.shape[1] == 2:
        return np.hypot(vectors[:, 0], vectors[:, 1])
    return np.linalg.norm(vectors, axis=1)
