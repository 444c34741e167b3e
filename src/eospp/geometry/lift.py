"""Positions of either dimension in three: a planar run flies at one height, its z."""

from __future__ import annotations

import numpy as np


def lifted(positions: np.ndarray, altitude: float) -> np.ndarray:
    """(..., 3) float, m: positions (..., D) float, m, D = 2 or 3, in 3D; a planar one's
    z is `altitude` (m), a 3D one's is its own (the columns appended: 3 − D)."""
    p = np.asarray(positions, dtype=float)
    return np.concatenate([p, np.full((*p.shape[:-1], 3 - p.shape[-1]), float(altitude))],
                          axis=-1)
