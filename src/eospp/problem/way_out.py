"""A way out after the step: the hard constraint that keeps a UAV out of a closing pocket.

The step problem's constraints hold over one step, swept against each obstacle's linear
motion. In a static world that is enough for the closed loop: from any end state that keeps
every margin, hovering keeps it too. Among moving obstacles it is not: two discs closing
from either side leave a UAV a feasible step now and none the step after (no command keeps
both margins), however well the next step is searched.

`WayOut` adds to each candidate's violation, per UAV with a moving obstacle within reach, the
least shortfall over a fixed set of escapes flown from its end point for `steps` more steps:
hovering, or flying straight at its top speed along one of HEADINGS evenly spaced headings
(in 3D also straight up and down, no faster than the UAV may climb or sink), every
obstacle moving on at its velocity. A UAV with some
escape that keeps every obstacle's clearance (r_o + its clearance) and stays in the workspace
adds nothing, so the candidate's verdict is the step's own. The shortfall is summed over the
obstacles the escape comes too close to (m) and weighed by WEIGHT below the step's own
violations, so that a search in a pocket prefers the candidate with the best way out among
those that keep the step's margins. Other UAVs are left out: they re-plan every step.

Under acceleration limits (`[dynamics]`) an escape is the same command held for `steps`
steps from the UAV's velocity at the step's end, flown through the plant's own map
(`achieved_velocity`), each step's motion swept: hovering is then the braking manoeuvre
carried on while the obstacles move on, which the step problem's braking check alone does
not ask (it stops once the swarm stands still).

Straight escapes are a sufficient family, not all of them: a candidate whose only way out
bends is judged to have none. Without a moving obstacle near any UAV there is no `WayOut`
at all and the problem is the step's own, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eospp import portable
from eospp.geometry.distance import min_distance_over_step
from eospp.problem.dynamics import Dynamics, achieved_velocity

HEADINGS = 16  # straight escapes, every 22.5°, besides hovering (3D: and up, and down)
WEIGHT = 0.01  # the escape shortfall (m) counts this much of a metre of the step's violation
MOVING = 1e-9  # m/s: an obstacle slower than this is static


@dataclass(frozen=True, eq=False)
class WayOut:
    """The way-out check of one step problem: which obstacle each escaping UAV must keep clear
    of and how it may flee.

    uavs: (U,) int, the UAVs with a moving obstacle within reach; pair_uav: (K,) int,
    sorted, the row of `uavs` of each UAV/obstacle pair term (starts: (U,) int, each row's
    first; every row has one); pair_start: (K, D) m, the obstacle's centre at the step's end;
    pair_velocity: (K, D) m/s, its velocity; need: (K,) m, r_o + its clearance; flee:
    (U, Q, D) m, UAV u's displacement along each escape over `steps` steps (row 0:
    hovering); bounds (D, 2) m, the workspace; duration: s, steps · τ; dynamics: the
    acceleration limits the escapes are flown under (None: eq. 1); tau: s.
    """

    uavs: np.ndarray
    pair_uav: np.ndarray
    starts: np.ndarray
    pair_start: np.ndarray
    pair_velocity: np.ndarray
    need: np.ndarray
    flee: np.ndarray
    bounds: np.ndarray
    duration: float
    dynamics: Dynamics | None = None
    tau: float = 0.0

    @classmethod
    def of(cls, positions: np.ndarray, top_speeds: np.ndarray, tau: float, steps: int,
           bounds: np.ndarray, centers: np.ndarray, radii: np.ndarray,
           velocities: np.ndarray, clearance: np.ndarray, dynamics: Dynamics | None = None,
           climb: float | np.ndarray | None = None) -> WayOut | None:
        """The check for UAVs at positions (N, D) m with top speeds (N,) m/s, escaping for
        `steps` steps of τ s among obstacles (M, D) m of radii (M,) m moving at velocities
        (M, D) m/s, each kept its clearance (M,) m, flown under dynamics (None: eq. 1);
        climb: 3D, m/s, the fastest a UAV climbs or sinks (float, or (N,) each UAV's; None:
        its top speed), which the escapes up and down fly at. None when no moving obstacle
        can be reached during the step and the escape (then the check adds nothing
        anywhere). In a drifting frame (3D in a wind) static obstacles move at −drift,
        which is how a hovering UAV meets them."""
        speed = np.linalg.norm(velocities, axis=1)
        if steps < 1 or not len(positions) or not (speed > MOVING).any():
            return None
        duration = steps * tau
        reach = float(top_speeds.max()) * (tau + duration)
        gap = np.linalg.norm(positions[:, None, :] - centers[None, :, :], axis=2)
        near = gap < (radii + clearance + reach + speed * (tau + duration))[None, :]
        uavs = np.flatnonzero((near & (speed > MOVING)[None, :]).any(axis=1))
        if not len(uavs):
            return None
        rows, obstacles = np.nonzero(near[uavs])
        dim = positions.shape[1]
        angle = np.arange(HEADINGS) * (2.0 * np.pi / HEADINGS)
        units = np.column_stack([portable.cos(angle), portable.sin(angle),
                                 np.zeros((HEADINGS, dim - 2))])
        directions = np.vstack([np.zeros((1, dim)), units])  # (Q, D), hovering first
        if dim == 3:
            directions = np.vstack([directions, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
        pace = np.repeat(top_speeds[uavs, None], len(directions), axis=1)  # (U, Q) m/s
        if dim == 3 and climb is not None:  # the escapes up and down (the last two)
            pace[:, -2:] = np.minimum(pace[:, -2:], np.broadcast_to(
                np.asarray(climb, dtype=float), top_speeds.shape)[uavs, None])
        flee = (pace[:, :, None] * duration) * directions[None, :, :]
        return cls(uavs=uavs, pair_uav=rows, starts=np.searchsorted(rows, np.arange(len(uavs))),
                   pair_start=centers[obstacles] + tau * velocities[obstacles],
                   pair_velocity=velocities[obstacles],
                   need=(radii + clearance)[obstacles], flee=flee,
                   bounds=np.asarray(bounds, dtype=float), duration=duration,
                   dynamics=dynamics, tau=float(tau))

    def shortfall(self, ends: np.ndarray, velocities: np.ndarray | None = None
                  ) -> np.ndarray:
        """(P,) float, m, weighed by WEIGHT: per candidate, the sum over the escaping UAVs
        of the least shortfall of any escape from its end point ends (P, N, D) m; with
        dynamics, from its velocity there, velocities (P, N, D) m/s."""
        start = ends[:, self.uavs]  # (P, U, D)
        rel = start[:, self.pair_uav, None, :] - self.pair_start[None, :, None, :]  # (P,K,1,D)
        if self.dynamics is None or velocities is None:
            moved = self.flee[self.pair_uav] - self.duration * self.pair_velocity[:, None, :]
            closest = min_distance_over_step(rel, moved[None])  # (P, K, Q)
            goal = start[:, :, None, :] + self.flee[None]  # (P, U, Q, D): each escape's end
        else:
            closest, goal = self._flown(start, rel, velocities[:, self.uavs])
        lack = np.maximum(self.need[None, :, None] - closest, 0.0)
        per_uav = np.add.reduceat(lack, self.starts, axis=1)  # (P, U, Q): over its pairs
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        per_uav += (np.maximum(low - goal, 0.0) + np.maximum(goal - high, 0.0)).sum(axis=-1)
        return WEIGHT * per_uav.min(axis=2).sum(axis=1)

    def _flown(self, start: np.ndarray, rel: np.ndarray, velocity: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Under dynamics: the closest approach (P, K, Q) m of each pair over each escape,
        flown step by step through the plant's map from the end points start (P, U, D) m
        (rel: (P, K, 1, D) m, each pair's relative position there) and velocities (P, U, D)
        m/s, and where each escape ends (P, U, Q, D) m."""
        steps = round(self.duration / self.tau)
        command = self.flee / self.duration  # (U, Q, D) m/s
        v = np.broadcast_to(velocity[:, :, None, :], start.shape[:2] + command.shape[1:])
        at = np.broadcast_to(start[:, :, None, :], v.shape)
        gap = np.broadcast_to(rel, (*rel.shape[:2], command.shape[1], rel.shape[3]))
        closest = np.full(gap.shape[:3], np.inf)
        for _ in range(steps):
            v = achieved_velocity(v, command[None], self.dynamics, self.tau)
            moved = self.tau * v
            step = moved[:, self.pair_uav] - self.tau * self.pair_velocity[None, :, None, :]
            closest = np.minimum(closest, min_distance_over_step(gap, step))
            gap = gap + step
            at = at + moved
        return closest, at
