"""Acceleration limits: the one definition of how a commanded velocity is flown.

The `[dynamics]` table turns the plant into a double integrator with limits. At the start of
a step a UAV flying at velocity v (the velocity it executed over the last step, without the
wind) commanded to v_cmd reaches

    v' = v + clip(v_cmd − v, a τ)          (the change as a vector, clipped to length a τ)

and, with `max_turn_rate` ω, the heading of v' is then turned back towards that of v until
the two differ by at most ω τ, keeping |v'| (a smaller angle at the same lengths only
shortens v' − v, so |v' − v| ≤ a τ still holds).

In 3D the change is scaled (not clipped per axis) onto the ellipsoid of horizontal radius
a τ and vertical radius a_z τ (`max_vertical_acceleration`, a_z = a when unset):
|Δv_xy|² / (a τ)² + Δv_z² / (a_z τ)² ≤ 1, and the turn limit acts on the horizontal heading.
Since the change keeps its direction, commanding zero still brakes along v at a constant
rate, c(u) = 1 / √(u_xy² / (a τ)² + u_z² / (a_z τ)²) m/s per step for v's unit u
(`braking_change`): the 2D braking closed forms hold per UAV with its own rate. With
a_z ≤ a, |Δv| ≤ a τ. v' holds over the whole step, so every
motion within a step is still a straight line, eq. (2) adds the wind to it, and the
swept checks of the step problem stay exact. It is conservative (the velocity changes at
once, so no real vehicle can follow a larger change) and it is exactly "|v(t+1) − v(t)| ≤
a τ". |v'| never exceeds max(|v|, |v_cmd|) (v' lies on the segment from v to v_cmd before
the turn, which keeps its length), so the speed limit of the levels holds as well.

`achieved_velocity` is used by the world's plant (`eospp.world.plants`) and by the planner's
prediction (`eospp.problem.step.StepProblem`): one map, so what the planner checks is what
the world executes. Commanding zero is braking at the full rate along the current velocity
(no turn), the manoeuvre the planner keeps available at every step (docs/dynamics.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eospp import portable

SPEED_EPS = 1e-12  # m/s: below this a velocity has no heading (the turn limit is skipped)


@dataclass(frozen=True)
class Dynamics:
    """The `[dynamics]` table: limits of the velocity change per step."""

    max_acceleration: float  # m/s², |v(t+1) − v(t)| ≤ max_acceleration · τ
    max_turn_rate: float | None = None  # deg/s, heading change ≤ max_turn_rate · τ; None: free
    max_vertical_acceleration: float | None = None  # m/s², 3D: the vertical radius of the
    # change's ellipsoid (None: max_acceleration, a ball)

    def __post_init__(self) -> None:
        a = self.max_acceleration
        if not (isinstance(a, int | float) and math.isfinite(a) and a > 0):
            raise ValueError(f"dynamics.max_acceleration: must be a finite number > 0, got {a!r}")
        w = self.max_turn_rate
        if w is not None and not (isinstance(w, int | float) and math.isfinite(w) and w > 0):
            raise ValueError(f"dynamics.max_turn_rate: must be a finite number > 0, got {w!r}")
        z = self.max_vertical_acceleration
        if z is not None and not (isinstance(z, int | float) and math.isfinite(z) and z > 0):
            raise ValueError("dynamics.max_vertical_acceleration: must be a finite number > 0, "
                             f"got {z!r}")

    def change(self, tau: float) -> float:
        """The largest velocity change in one step, a τ: m/s."""
        return self.max_acceleration * tau

    def slowest_change(self, tau: float) -> float:
        """The least speed lost in a step of full braking in any direction: m/s (a τ in 2D,
        min(a, a_z) τ in 3D); it sets the longest stop from a speed."""
        return min(self.change(tau), self.vertical_change(tau))

    def vertical_change(self, tau: float) -> float:
        """The largest vertical velocity change in one step (3D), a_z τ: m/s."""
        z = self.max_acceleration if self.max_vertical_acceleration is None \
            else self.max_vertical_acceleration
        return z * tau


def achieved_velocity(current: np.ndarray, commanded: np.ndarray, dynamics: Dynamics | None,
                      tau: float) -> np.ndarray:
    """The velocity a UAV flies over the step, v', from its current velocity and command.

    current, commanded: (..., D) float, m/s (D = 2 or 3), broadcast against each other.
    Returns their broadcast shape. Without dynamics the command is flown as it is (eq. 1
    and 2).
    """
    commanded = np.asarray(commanded, dtype=float)
    if dynamics is None:
        return np.broadcast_to(commanded, np.broadcast_shapes(np.shape(current),
                                                              commanded.shape)).copy()
    current = np.asarray(current, dtype=float)
    change = commanded - current
    limit = dynamics.change(tau)
    if change.shape[-1] == 3:  # onto the ellipsoid: the change keeps its direction
        reach = np.sqrt((change[..., 0] * change[..., 0] + change[..., 1] * change[..., 1])
                        / (limit * limit) + (change[..., 2] / dynamics.vertical_change(tau)) ** 2)
        scale = np.divide(1.0, reach, out=np.ones_like(reach), where=reach > 1.0)
    else:
        size = np.sqrt(change[..., 0] * change[..., 0] + change[..., 1] * change[..., 1])
        scale = np.divide(limit, size, out=np.ones_like(size), where=size > limit)
    new = current + change * scale[..., None]
    if dynamics.max_turn_rate is None:
        return new
    turn = math.radians(dynamics.max_turn_rate) * tau
    cx, cy = current[..., 0], current[..., 1]
    nx, ny = new[..., 0], new[..., 1]
    angle = portable.arctan2(cx * ny - cy * nx, cx * nx + cy * ny)  # from v to v', in (−π, π]
    speed_new = np.hypot(nx, ny)
    limited = (np.hypot(cx, cy) > SPEED_EPS) & (speed_new > SPEED_EPS) & (np.abs(angle) > turn)
    if not limited.any():
        return new
    heading = portable.arctan2(cy, cx) + np.where(angle >= 0.0, turn, -turn)
    turned = np.concatenate([np.stack([speed_new * portable.cos(heading),
                                       speed_new * portable.sin(heading)], axis=-1),
                             new[..., 2:]], axis=-1)  # the turn is about the vertical
    return np.where(limited[..., None], turned, new)


def braking_change(velocity: np.ndarray, dynamics: Dynamics, tau: float) -> np.ndarray:
    """(...,) float, m/s: the speed a UAV flying `velocity` (..., D) m/s loses per step of
    full braking (a zero command). 2D: a τ; 3D: the ellipsoid's radius along v,
    1 / √(|u_xy|² / (a τ)² + u_z² / (a_z τ)²) for v's unit u (a τ for a UAV at rest)."""
    velocity = np.asarray(velocity, dtype=float)
    limit = dynamics.change(tau)
    if velocity.shape[-1] != 3 or dynamics.max_vertical_acceleration is None \
            or dynamics.max_vertical_acceleration == dynamics.max_acceleration:
        return np.full(velocity.shape[:-1], limit)
    h2 = velocity[..., 0] * velocity[..., 0] + velocity[..., 1] * velocity[..., 1]
    z2 = velocity[..., 2] * velocity[..., 2]
    size2 = h2 + z2
    vertical = dynamics.vertical_change(tau)
    weight = np.divide(h2 / (limit * limit) + z2 / (vertical * vertical), size2,
                       out=np.full(size2.shape, 1.0 / (limit * limit)), where=size2 > 0.0)
    return 1.0 / np.sqrt(weight)


def braking_steps(speed: float, dynamics: Dynamics, tau: float,
                  change: float | None = None) -> int:
    """Steps of full braking from `speed` (m/s) to a stop: ⌈speed / (a τ)⌉ (change: the
    speed lost per step, m/s, when not a τ: `braking_change`)."""
    step = dynamics.change(tau) if change is None else change
    return max(0, math.ceil(speed / step - 1e-12))


def stopping_distance(speed: np.ndarray | float, dynamics: Dynamics, tau: float,
                      change: np.ndarray | float | None = None) -> np.ndarray:
    """Distance flown while braking at full rate from `speed` (m/s) under the plant above:
    τ Σ_{k≥1} max(speed − k a τ, 0) m (at most speed² / (2 a)); any shape. change: the speed
    lost per step, m/s, shaped as speed (3D: `braking_change`; None: a τ)."""
    s = np.asarray(speed, dtype=float)
    step = dynamics.change(tau) if change is None else change
    m = np.floor(s / step)  # whole braking steps with a positive speed after them
    return tau * (m * s - step * m * (m + 1.0) / 2.0)


def min_steps(distance: float, top_speed: float, dynamics: Dynamics | None, tau: float) -> int:
    """Fewest steps to fly `distance` (m) from rest at speeds up to `top_speed` (m/s).

    Without dynamics ⌈distance / (top_speed τ)⌉ (docs/model.md, A run). With them the plant's
    fastest profile: speeds a τ, 2 a τ, … up to top_speed, no braking (arrival asks no stop) — the
    discrete trapezoid's ramp and cruise; it flies further in k steps than the continuous
    ramp a t² / 2 would, so this is the bound for the plant the world executes. In closed
    form: k ramp steps fly a τ² k (k + 1) / 2.
    """
    if distance <= 0.0:
        return 0
    if dynamics is None:
        return math.ceil(distance / (top_speed * tau) - 1e-9)
    step = dynamics.change(tau)
    need = distance - 1e-9
    ramp = max(1, math.ceil(top_speed / step))  # the step that first reaches top_speed

    def flown(k: int) -> float:  # m, in the first k steps (k <= ramp)
        return tau * (step * k * (k - 1) / 2.0 + min(k * step, top_speed))

    # the least k with a τ² k (k + 1) / 2 >= need, from the root, then corrected for its
    # rounding (a step either way at most where k is exact in floating point)
    k = max(1, math.ceil((math.hypot(1.0, math.sqrt(8.0 * max(need, 0.0)) / math.sqrt(
        step * tau)) - 1.0) / 2.0))
    k = min(k, ramp)
    for _ in range(2):
        if k > 1 and flown(k - 1) >= need:
            k -= 1
        elif k < ramp and flown(k) < need:
            k += 1
    if flown(k) >= need:
        return k
    return ramp + math.ceil((distance - flown(ramp)) / (top_speed * tau) - 1e-9)


MAX_BRAKING_STEPS = 10_000  # planning steps: the longest stop from the top speed a scenario
# may ask for. Every step the planner checks the braking manoeuvre to a stop (docs/
# dynamics.md); beyond this the stop from 2 m/s is longer than 2 km at τ = 0.2 s, and at
# 1e-100 m/s² it would never end.


def braking_problem(max_acceleration: float, top_speed: float, tau: float) -> str | None:
    """Why a UAV with these limits cannot be flown (None: it can): braking from its top
    speed (m/s) at max_acceleration (m/s²) must take at most MAX_BRAKING_STEPS steps of τ
    (s). The message names no field; the caller prefixes its own."""
    steps = top_speed / (max_acceleration * tau)
    if steps <= MAX_BRAKING_STEPS:
        return None
    least = top_speed / (MAX_BRAKING_STEPS * tau)
    return (f"braking from the top speed {top_speed:g} m/s at {max_acceleration:g} m/s² takes "
            f"{steps:.3g} steps of {tau:g} s, and at most {MAX_BRAKING_STEPS} are allowed (the "
            f"planner checks the whole stop every step): use at least {least:.3g} m/s²")
