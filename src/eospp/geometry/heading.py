"""Headings: angles in [0, 2π), the range every control in eospp is given in (docs/model.md, The
problem)."""

from __future__ import annotations

import math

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
