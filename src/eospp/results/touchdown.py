"""A landed show's touch-down: the last centimetres from where the flight ended to the
ground.

A show's landing leg ends when every drone is within the arrival tolerance of its landing
point on the ground (up to `arrival_tolerance` above or beside it). What a show tool
flies, and what the safety report checks, ends on the ground: `touchdown` gives the
samples that carry each drone from its last flown position to its landing point exactly,
at one constant velocity over the fewest steps of τ with which that velocity keeps the
show's speed limits and neither its change from the last flown velocity nor the stop at
the end exceeds the show's acceleration limit (less the exports' rounding margin,
`scenario.model.show_acceleration_margin`) or the run's own (`[dynamics]`), whichever is
lower (a drone whose last flown velocity already needs more to stop is allowed that
much). `show_flight` is the flight every export and
the safety report use: the flown positions followed by the touch-down.

A run lands when it succeeded in 3D and every flying drone's last target lies on the
workspace's floor (`[show] landing`'s last leg); any other run gets no touch-down.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from eospp.results.show_files import ShowLimits, run_altitude, show_positions
from eospp.scenario.model import show_acceleration_margin
from eospp.world.record import RunResult

MAX_TOUCHDOWN_STEPS = 40  # the most steps a touch-down takes (0.1 m at 4 m/s², τ = 0.5 s: 1)


class ShowFlight(NamedTuple):
    """What a show flies: the flown positions and the touch-down after them."""

    positions: np.ndarray  # (K, N, 3) float, m, K = T + 1 + the touch-down's steps
    legs: np.ndarray  # (K − 1,) int, the leg of each step (the touch-down's: the last leg)
    touchdown: int  # the touch-down's steps (0: the run does not land)


def touchdown(result: RunResult, limits: ShowLimits | None = None) -> np.ndarray:
    """(k, N, D) float, m: the samples after the run's last one that put every flying drone
    of a landed show on its landing point (the module doc); k = 0 when the run does not
    land or every drone is already on its point. A drone that dropped out stays where it
    is."""
    p = np.asarray(result.positions, dtype=float)
    n, dims = p.shape[1:]
    none = np.zeros((0, n, dims))
    active = np.asarray(result.active[-1], dtype=bool)
    if not result.success or dims != 3 or result.steps == 0 or not active.any():
        return none
    bounds = np.asarray(result.bounds, dtype=float)
    targets = np.asarray(result.target_points, dtype=float)[
        np.maximum(np.asarray(result.assignment[-1]), 0)]
    if not np.all(targets[active, 2] == bounds[2, 0]):
        return none
    last = p[-1]
    gap = np.where(active[:, None], targets - last, 0.0)  # (N, 3) m
    if not np.any(gap):
        return none
    limits = limits or ShowLimits()
    tau = float(result.tau)
    a = limits.max_acceleration - show_acceleration_margin(limits.max_acceleration, tau)
    if result.max_acceleration is not None:  # the plant's own limit, when lower
        a = min(a, float(result.max_acceleration))
    v = (last - p[-2]) / tau  # (N, 3) m/s, the last flown velocity
    allowed = np.maximum(a * tau, np.linalg.norm(v, axis=1))  # (N,) m/s, a change's most
    steps = MAX_TOUCHDOWN_STEPS
    for k in range(1, MAX_TOUCHDOWN_STEPS + 1):
        u = gap / (k * tau)  # (N, 3) m/s
        fits = (np.all(np.hypot(u[:, 0], u[:, 1]) <= limits.max_horizontal_speed)
                and np.all(np.abs(u[:, 2]) <= limits.max_vertical_speed)
                and np.all(np.linalg.norm(u - v, axis=1) <= allowed)
                and np.all(np.linalg.norm(u, axis=1) <= a * tau))
        if fits:
            steps = k
            break
    frames = last[None] + gap[None] * (np.arange(1, steps + 1) / steps)[:, None, None]
    frames[-1, active] = targets[active]  # on the point exactly
    return frames


def show_flight(result: RunResult, limits: ShowLimits | None = None,
                altitude: float | None = None) -> ShowFlight:
    """The flight a show's files and its safety report hold: the run's positions in 3-D
    (a 2-D run at `altitude`, default its own, `run_altitude`) followed by its touch-down
    (`touchdown`), with the leg of every step."""
    down = touchdown(result, limits)
    xyz = show_positions(np.concatenate([np.asarray(result.positions, dtype=float), down]),
                         run_altitude(result, altitude))
    legs = np.asarray(result.legs())
    tail = np.full(len(down), legs[-1] if len(legs) else 0, dtype=legs.dtype)
    return ShowFlight(xyz, np.concatenate([legs, tail]), len(down))
