"""A disturbance observer: the drift the planner cannot see, estimated from what it can.

Eq. (2) moves a UAV by τ (v + v_g) while the planner predicts τ v (eq. 1); the wind v_g is
never observed (paper §III-A). Its effect is: between two observations a UAV moved by
p(t) − p(t−1), having been commanded v(t−1), so

    ŵ(t) = mean_i [ (p_i(t) − p_i(t−1)) / τ − v_i(t−1) ]

over the UAVs observed at both steps is the drift of the last step, m/s. The simulated wind
is uniform in space, so the mean is the wind itself when positions are exact (and averages
position noise down by √N when they are not). It is one step late at a gust.

Ours, not the paper's (`[planner] disturbance_observer`): the fallback of every preset
predicts with it, and the guided preset's steps too (its seeds, horizon and hard
constraints), see docs/decisions.md.
"""

from __future__ import annotations

import numpy as np

from eospp.observation import Observation

NEGLIGIBLE = 1e-6  # m/s: a smaller estimate is rounding (positions of ~1e2 m: ~1e-13 m/s)


class DisturbanceObserver:
    """Remembers the last observation and command; estimates the drift since."""

    def __init__(self) -> None:
        self._last: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None

    def estimate(self, observation: Observation) -> np.ndarray | None:
        """ŵ: (D,) float, m/s, or None when there is no previous step or it is negligible."""
        if self._last is None or self._last[0] != observation.step - 1:
            return None
        _, ids, positions, velocities = self._last
        _, now, before = np.intersect1d(observation.ids(), ids, assume_unique=True,
                                        return_indices=True)
        if len(now) == 0:
            return None
        moved = (observation.positions[now] - positions[before]) / observation.limits.tau
        drift = (moved - velocities[before]).mean(axis=0)
        size = float(np.hypot(*drift)) if len(drift) == 2 else float(np.linalg.norm(drift))
        return drift if size > NEGLIGIBLE else None

    def record(self, observation: Observation, velocities: np.ndarray) -> None:
        """The step's observation and the commanded velocities ((N, D) float, m/s)."""
        self._last = (observation.step, observation.ids().copy(),
                      np.array(observation.positions, dtype=float), np.array(velocities))
