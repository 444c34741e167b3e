"""`BoxActions`: `SwarmEnv` with one normalised continuous `Box` action and a flat
observation, the spaces the usual RL libraries take (Stable-Baselines3's `MlpPolicy`).

Action: (N · C,) float32 in [−1, 1], C numbers per UAV (UAV i's at [i·C, (i+1)·C)), by
`control`:

- `Control.SPEED_HEADING` ("speed-heading", the default): speed u (−1: hover, +1: the UAV's
  top speed, linear between), heading h (ψ = π·h, so −1 and +1 both point along −x) and, in
  3D, elevation e (φ = e·π/2);
- `Control.VELOCITY` ("velocity"): the velocity (vx, vy[, vz]) as fractions of the UAV's top
  speed; its norm is capped at the top speed.

Either is flown as the world's control (docs/model.md, The problem): the speed becomes the
UAV's nearest speed level (its class's levels in a mixed swarm), the heading and elevation
those of the command. `box_from_action` maps an environment action (a planner's, say)
back to a Box action of the same control, for imitation learning.

Observation: the (N, F) rows of `eospp.env.observe` flattened to (N · F,) float32; with
`normalize=True` each number is standardised by a running mean and variance over the
observations seen (updated while `update` is True), then clipped to ±`clip`. `rows` keeps
the last observation as the environment gave it, (N, F), before flattening and
normalising: what `eospp.env.Expert` labels (`box_from_action(expert(wrapper.rows))`).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers.utils import RunningMeanStd

from eospp.env.spaces import action_keys
from eospp.geometry.heading import angles, velocity, wrap_heading
from eospp.observation import MAX_MAGNITUDE


class Control(StrEnum):
    SPEED_HEADING = "speed-heading"  # speed, heading (and elevation in 3D) per UAV
    VELOCITY = "velocity"  # velocity as fractions of the top speed per UAV


class BoxActions(gymnasium.Wrapper):
    """`env` (a `SwarmEnv`) with a Box action in [−1, 1] and flat observations (module
    docstring). control: a `Control` or its value; normalize: standardise observations by
    running statistics; clip: bound of a normalised observation (> 0)."""

    def __init__(self, env: gymnasium.Env, control: Control | str = Control.SPEED_HEADING,
                 *, normalize: bool = False, clip: float = 10.0) -> None:
        super().__init__(env)
        core = getattr(env.unwrapped, "core", None)
        if core is None or not hasattr(env.unwrapped, "action_from_plan"):
            raise ValueError(f"env: must be an eospp SwarmEnv, got {type(env.unwrapped).__name__}")
        try:
            self.control = Control(control)
        except ValueError:
            raise ValueError(f"control: must be one of {', '.join(c.value for c in Control)}, "
                             f"got {control!r}") from None
        if not (isinstance(clip, int | float) and np.isfinite(clip) and clip > 0):
            raise ValueError(f"clip: must be a finite number > 0, got {clip!r}")
        self.core = core
        self.size, self.dimension = core.size, core.dimension
        self.table = core.speed_table  # (N, L) m/s
        self.top = self.table.max(axis=1)  # (N,) m/s
        self.width = self.dimension  # C: speed, heading (+ elevation), or D components
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.size * self.width,),
                                       dtype=np.float32)
        features = self.size * core.layout.size
        self.normalize, self.clip, self.update = bool(normalize), float(clip), True
        bound = self.clip if self.normalize else MAX_MAGNITUDE
        self.observation_space = spaces.Box(-bound, bound, shape=(features,), dtype=np.float32)
        self.statistics = RunningMeanStd(shape=(features,))
        self.rows: np.ndarray | None = None  # (N, F) float32, the last observation as given

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        rows, info = self.env.reset(seed=seed, options=options)
        return self._observation(rows), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        rows, reward, terminated, truncated, info = self.env.step(self.action(action))
        return self._observation(rows), float(reward), terminated, truncated, info

    def action(self, box: np.ndarray) -> dict[str, np.ndarray]:
        """The environment action of a Box action (N · C,) in [−1, 1] (values outside are
        clipped; NaN is refused with a ValueError)."""
        u = np.asarray(box, dtype=float)
        if u.shape != self.action_space.shape:
            raise ValueError(f"action: must have shape {self.action_space.shape}, got {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("action: must be finite")
        u = np.clip(u, -1.0, 1.0).reshape(self.size, self.width)
        if self.control == Control.SPEED_HEADING:
            speed = 0.5 * (u[:, 0] + 1.0) * self.top
            # ψ = π·h, and φ = e·π/2 from the columns after it (none in 2D)
            turned = [wrap_heading(np.pi * u[:, 1]), *(0.5 * np.pi * u[:, 2:]).T]
        else:
            v = u * self.top[:, None]
            norm = np.linalg.norm(v, axis=1)
            speed = np.minimum(norm, self.top)
            turned = [a for a in angles(v) if a is not None]
        level = np.argmin(np.abs(self.table - speed[:, None]), axis=1).astype(np.int64)
        names = action_keys(self.dimension)[1:]
        return {"level": level, **dict(zip(names, turned, strict=True))}

    def box_from_action(self, action: dict[str, np.ndarray]) -> np.ndarray:
        """(N · C,) float32 in [−1, 1]: the Box action this wrapper flies as `action` (an
        environment action: levels, headings[, elevations]), level for level."""
        speed = self.table[np.arange(self.size), np.asarray(action["level"], dtype=np.int64)]
        heading = np.asarray(action["heading"], dtype=float)
        # the elevations, when the world's controls have them (none in 2D)
        elevations = [np.asarray(action[k], dtype=float) for k in action_keys(self.dimension)[2:]]
        if self.control == Control.SPEED_HEADING:
            box = np.column_stack([2.0 * speed / np.where(self.top > 0, self.top, 1.0) - 1.0,
                                   (wrap_heading(heading + np.pi) - np.pi) / np.pi,
                                   *(e / (0.5 * np.pi) for e in elevations)])
        else:
            fraction = speed / np.where(self.top > 0, self.top, 1.0)
            box = velocity(fraction, heading, elevations[0] if elevations else None)
        return np.clip(box, -1.0, 1.0).reshape(-1).astype(np.float32)

    def _observation(self, rows: np.ndarray) -> np.ndarray:
        self.rows = np.asarray(rows, dtype=np.float32)
        flat = self.rows.reshape(-1)
        if not self.normalize:
            return flat
        if self.update:
            self.statistics.update(flat[None, :].astype(np.float64))
        scaled = (flat - self.statistics.mean) / np.sqrt(self.statistics.var + 1e-8)
        return np.clip(scaled, -self.clip, self.clip).astype(np.float32)
