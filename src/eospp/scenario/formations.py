"""Formations: the start and target point sets of a swarm (docs/model.md, Interfaces `[swarm]`).

A formation is 2D or 3D by its centre (or its points): [x, y] or [x, y, z]. In 3D a grid
with `layers` is a block, one without layers, a circle and a line lie horizontal at the
centre's height, a sphere spreads its points over a Fibonacci sphere, and `rotation` turns
the formation about the vertical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from eospp import portable
from eospp.scenario.errors import ScenarioError

# The keys a formation table of each kind takes (the fields of `Formation` it sets)
FORMATION_KEYS = {
    "grid": ("rows", "cols", "spacing", "center", "rotation"),
    "circle": ("radius", "center", "count", "rotation"),
    "line": ("count", "spacing", "center", "rotation"),
    "points": ("points",),
    "sphere": ("radius", "center", "count", "rotation"),  # 3D only
}
FORMATION_KEYS_3D = {"grid": ("layers",)}  # keys only a 3D workspace allows


@dataclass(frozen=True)
class Formation:
    """A set of points described by a kind and its parameters (docs/model.md, Interfaces
    `[swarm]`)."""

    kind: str  # "grid" | "circle" | "line" | "points" | "sphere" (3D only)
    center: tuple[float, ...] = (30.0, 30.0)  # m, [x, y] or [x, y, z]
    rows: int = 3
    cols: int = 3
    spacing: float = 2.0  # m
    radius: float = 25.0  # m
    count: int | None = None  # None: as many as the swarm (targets) / required (start)
    rotation: float = 0.0  # degrees, counter-clockwise (about the vertical axis in 3D)
    points: tuple[tuple[float, ...], ...] = ()
    layers: int = 1  # a grid's layers along z (3D), `spacing` apart

    @property
    def dimensions(self) -> int:
        """2 or 3: the length of the centre, or of the points for kind = "points"."""
        if self.kind == "points" and self.points:
            return len(self.points[0])
        return len(self.center)

    def size(self) -> int | None:
        """Number of points, or None when it follows the swarm size."""
        if self.kind == "grid":
            return self.rows * self.cols * self.layers
        if self.kind == "points":
            return len(self.points)
        return self.count

    def positions(self, count: int | None = None) -> np.ndarray:
        """The formation's points: (n, D) float, m, D = `dimensions`. `count` fills in an
        unset size."""
        n = self.size() if self.size() is not None else count
        if n is None:
            raise ScenarioError(f"formation '{self.kind}' needs a count")
        if self.dimensions == 3:
            return self._positions_3d(n)
        theta = math.radians(self.rotation)
        c, s = float(portable.cos(theta)), float(portable.sin(theta))
        rot = np.array([[c, -s], [s, c]])
        if self.kind == "points":
            return np.array(self.points, dtype=float).reshape(n, 2)
        if self.kind == "grid":
            xs = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.spacing
            ys = (np.arange(self.rows) - (self.rows - 1) / 2.0) * self.spacing
            gx, gy = np.meshgrid(xs, ys)
            local = np.column_stack([gx.ravel(), gy.ravel()])
        elif self.kind == "line":
            xs = (np.arange(n) - (n - 1) / 2.0) * self.spacing
            local = np.column_stack([xs, np.zeros(n)])
        else:  # circle: angles 2πk/n (docs/model.md, The scenarios), offset by the rotation
            angles = 2.0 * np.pi * np.arange(n) / n
            local = self.radius * np.column_stack([portable.cos(angles), portable.sin(angles)])
        return local @ rot.T + np.asarray(self.center, dtype=float)

    def _positions_3d(self, n: int) -> np.ndarray:
        """(n, 3) float, m: grid layers are z-major, then rows (y), then columns (x)."""
        if self.kind == "points":
            return np.array(self.points, dtype=float).reshape(n, 3)
        if self.kind == "grid":
            xs = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.spacing
            ys = (np.arange(self.rows) - (self.rows - 1) / 2.0) * self.spacing
            zs = (np.arange(self.layers) - (self.layers - 1) / 2.0) * self.spacing
            gz, gy, gx = np.meshgrid(zs, ys, xs, indexing="ij")
            local = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        elif self.kind == "sphere":
            local = self.radius * fibonacci_sphere(n)
        else:  # a line or a circle, horizontal at the centre's height
            flat = replace(self, center=(0.0, 0.0), rotation=0.0).positions(n)
            local = np.column_stack([flat, np.zeros(n)])
        theta = math.radians(self.rotation)
        rot = np.array([[portable.cos(theta), -portable.sin(theta), 0.0],
                        [portable.sin(theta), portable.cos(theta), 0.0], [0.0, 0.0, 1.0]])
        return local @ rot.T + np.asarray(self.center, dtype=float)


def fibonacci_sphere(n: int) -> np.ndarray:
    """n points spread evenly over the unit sphere: (n, 3) float.

    Point k sits at height z_k = 1 - (2k + 1)/n (equal-area bands, no point at a pole) and
    longitude k times the golden angle π(3 - √5), so neighbours are about sqrt(4π/n) apart.
    """
    k = np.arange(n)
    z = 1.0 - (2.0 * k + 1.0) / n
    rho = np.sqrt(1.0 - z * z)
    lon = k * (math.pi * (3.0 - math.sqrt(5.0)))
    return np.column_stack([rho * portable.cos(lon), rho * portable.sin(lon), z])
