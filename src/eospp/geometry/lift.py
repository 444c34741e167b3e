"""Positions of either dimension in three: a planar run flies at one height, its z."""

from __future__ import annotations

import numpy as np


def lifted(positions: np.ndarray, altitude: float) -> np.ndarray:
    """(..., 3) float, m: positions (..., D) float, m, D = 2 or 3, in 3D; a planar one's
    z is `altitude` (m), a 3D one's is its own (returned as it is, not copied: a show's
    record may be large)."""
    p = np.asarray(positions, dtype=float)
    missing = 3 - p.shape[-1]  # the axes a planar position lacks
    if missing == 0:
        return p
    return np.concatenate([p, np.full((*p.shape[:-1], missing), float(altitude))], axis=-1)


def heights(positions: np.ndarray) -> np.ndarray | None:
    """(...,) float, m: the z of positions (..., D) float, m; None for planar ones (D = 2),
    which have no height of their own (as `heading.angles` gives them no elevation)."""
    p = np.asarray(positions)
    if p.shape[-1] == 2:  # a planar position has no z
        return None
    return p[..., 2]
