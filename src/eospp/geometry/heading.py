"""Headings: angles in [0, 2π), the range every control in eospp is given in (docs/model.md, The
problem)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from eospp import portable

TWO_PI = 2.0 * math.pi


def wrap_heading(headings: np.ndarray | float) -> np.ndarray:
    """Headings (rad, any shape) mapped into [0, 2π).

    numpy's float mod can round a tiny negative angle up to exactly 2π; that edge, and a
    non-finite input, become 0, so a command is always in range. The compiled twin is
    `eospp.kernels.wrap_angle`.
    """
    h = np.mod(headings, TWO_PI)
    return np.where((h >= TWO_PI) | ~np.isfinite(h), 0.0, h)


def wrap_signed(angles: np.ndarray | float) -> np.ndarray:
    """Angles (rad, any shape) mapped into (−π, π], as the angle of exp(i·angle)."""
    return portable.arctan2(portable.sin(angles), portable.cos(angles))


def heading_of(vectors: np.ndarray) -> np.ndarray:
    """(...,) float, rad in [0, 2π): direction of (..., 2) vectors (0 for a zero vector)."""
    return wrap_heading(portable.arctan2(vectors[..., 1], vectors[..., 0]))


def velocity_3d(speeds: np.ndarray, headings: np.ndarray, elevations: np.ndarray
                ) -> np.ndarray:
    """(..., 3) float, m/s: s (cos φ cos ψ, cos φ sin ψ, sin φ) for speeds (...) m/s,
    headings ψ and elevations φ (...) rad (broadcast)."""
    horizontal = speeds * portable.cos(elevations)
    return np.stack(np.broadcast_arrays(horizontal * portable.cos(headings),
                                        horizontal * portable.sin(headings),
                                        speeds * portable.sin(elevations)), axis=-1)


def angles_of(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading ψ in [0, 2π) and elevation φ in [−π/2, π/2] (rad, (...,) each) of (..., 3)
    vectors (0, 0 for a zero vector)."""
    horizontal = np.hypot(vectors[..., 0], vectors[..., 1])
    return heading_of(vectors[..., :2]), portable.arctan2(vectors[..., 2], horizontal)


# One home for the difference between a 2D and a 3D control: its angles. A control in D
# dimensions is a speed and D − 1 angles (the heading ψ, and in 3D the elevation φ); every
# function below takes elevations None in 2D and (...) rad in 3D, so callers keep one path.
class Angle(NamedTuple):
    """One angle of a control: its name (an action's key) and its range, rad."""

    name: str
    low: float
    high: float


HEADING = Angle("heading", 0.0, TWO_PI)
ELEVATION = Angle("elevation", -0.5 * math.pi, 0.5 * math.pi)


def control_angles(dimension: int) -> tuple[Angle, ...]:
    """The angles of a control in `dimension` (2 or 3) dimensions: heading, then elevation."""
    return (HEADING, ELEVATION)[:dimension - 1]


def angles(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Heading ψ in [0, 2π) and, for (..., 3) vectors, elevation φ in [−π/2, π/2] (rad,
    (...,) each) of (..., D) vectors; the elevation is None for (..., 2) vectors."""
    if vectors.shape[-1] == 2:  # a planar vector has no elevation
        return heading_of(vectors), None
    return angles_of(vectors)


def velocity(speeds: np.ndarray, headings: np.ndarray, elevations: np.ndarray | None
             ) -> np.ndarray:
    """(..., D) float, m/s: the velocity of speeds (...) m/s along headings (...) rad and,
    in 3D, elevations (...) rad (broadcast); D = 2 when elevations is None, else 3."""
    if elevations is None:  # planar: (s cos ψ, s sin ψ), without a cos 0 factor
        return np.stack(np.broadcast_arrays(speeds * portable.cos(headings),
                                            speeds * portable.sin(headings)), axis=-1)
    return velocity_3d(speeds, headings, elevations)


def level_elevations(elevations: np.ndarray | None, n: int, dimension: int
                     ) -> np.ndarray | None:
    """Elevations (n,) rad of a `dimension`-D control: None in 2D, the given ones in 3D, or
    level flight (zeros) when a 3D control gives none."""
    if dimension == 2:  # a planar control has no elevation to fill
        return None
    return np.zeros(n) if elevations is None else np.asarray(elevations, dtype=float)
