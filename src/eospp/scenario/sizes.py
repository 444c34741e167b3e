"""A scenario at another swarm size: the same formations with N UAVs (`eospp compare
--sizes`), for sweeps of how a planner scales.

A grid keeps its spacing and layers and takes the most nearly square shape rows × cols =
N / layers (rows the largest divisor at most its square root: 100 → 10 × 10, 400 → 20 ×
20, 1000 → 25 × 40, as the `scale-N` built-ins); a circle keeps the arc between
neighbours (its radius grows with N), a sphere the area per point, a line its spacing.
The workspace grows about its centre by the largest factor a formation's extent grew by,
so the swarm has the room it had; obstacles stay where they are. Fixed points, a grid
whose layers N does not fill evenly, mixed swarms and show sequences have no size rule:
ScenarioError.
"""

from __future__ import annotations

import math
from dataclasses import replace

from eospp.scenario.errors import ScenarioError
from eospp.scenario.formations import Formation
from eospp.scenario.model import Scenario

MAX_SIZE = 10_000  # UAVs, as a scenario file may have


def grid_shape(n: int) -> tuple[int, int]:
    """(rows, cols) with rows × cols = n, rows the largest divisor of n at most √n."""
    rows = max(d for d in range(1, math.isqrt(n) + 1) if n % d == 0)
    return rows, n // rows


def resized(formation: Formation, n: int, what: str, swarm: int) -> tuple[Formation, float]:
    """The formation with n points and the factor its extent grew by; swarm: the size it
    has now when its own follows the swarm's."""
    size = formation.size() or swarm
    if formation.kind == "grid" and n % formation.layers == 0:
        rows, cols = grid_shape(n // formation.layers)
        old = max(formation.rows, formation.cols) - 1
        return replace(formation, rows=rows, cols=cols), (max(rows, cols) - 1) / max(old, 1)
    if formation.kind == "sphere":
        factor = math.sqrt(n / max(size, 1))  # the same area per point
        return replace(formation, radius=formation.radius * factor,
                       count=n if formation.count is not None else None), factor
    if formation.kind in ("circle", "line"):
        grown = replace(formation, count=n if formation.count is not None else None)
        if formation.kind == "circle":
            factor = n / max(size, 1)
            return replace(grown, radius=formation.radius * factor), factor
        return grown, (n - 1) / max(size - 1, 1)
    if formation.kind == "grid":
        raise ScenarioError(f"--sizes: {n} UAVs do not fill the {what} grid's "
                            f"{formation.layers} layers evenly")
    raise ScenarioError(f"--sizes: the {what} formation of kind {formation.kind!r} has no "
                        "size rule (a grid, circle, line or sphere has)")


def with_size(scenario: Scenario, n: int) -> Scenario:
    """`scenario` with n UAVs, named `<name>@<n>`; ScenarioError when it cannot scale."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SIZE:
        raise ScenarioError(f"--sizes: a size must be an integer in [1, {MAX_SIZE}], got {n!r}")
    if scenario.classes or scenario.waypoints:
        raise ScenarioError(f"--sizes: {scenario.name!r} has "
                            f"{'a mixed swarm' if scenario.classes else 'a show sequence'}, "
                            "which has no size rule")
    swarm = scenario.size
    start, grow_start = resized(scenario.start, n, "start", swarm)
    target, grow_target = resized(scenario.target, n, "target", swarm)
    factor = max(grow_start, grow_target, 1.0)
    bounds = tuple((0.5 * (lo + hi) - 0.5 * factor * (hi - lo),
                    0.5 * (lo + hi) + 0.5 * factor * (hi - lo)) for lo, hi in scenario.bounds)
    sized = replace(scenario, name=f"{scenario.name}@{n}", start=start, target=target,
                    bounds=bounds)
    sized.validate()
    return sized
