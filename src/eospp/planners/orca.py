"""ORCA peer (van den Berg et al. 2011) through RVO2's Python bindings (`pyrvo`).

Each step builds one RVO2 simulator from the observation and asks it for one step of new
velocities; nothing of RVO2's own integration is used, the eospp simulator executes them.

- Agents: one per UAV, radius d_uav / 2, so two agents touching are exactly d_uav apart.
  ORCA needs each agent's current velocity; positions are all a planner observes (the wind
  is unobserved, as for EOSPP), so the velocity commanded at the previous step stands in.
- Preferred velocity: towards the assigned target at s_max, slowing to arrive in one step
  (|v_pref| = min(s_max, distance / τ)).
- Static obstacles (and hovering dropped-out UAVs): RVO2 polygons, a regular polygon
  circumscribing the disc r_o + clearance − d_uav / 2; RVO2 adds the agent radius back, so
  the UAV's centre keeps at least r_o + clearance from the obstacle's centre (docs/model.md, The
  problem).
- Moving obstacles: RVO2 has no non-reciprocal agents (every agent assumes its neighbour
  takes half the avoidance) and the bindings expose no such switch, so a moving obstacle is
  an ordinary agent of radius r_o + clearance − d_uav / 2 whose current and preferred
  velocity are its observed velocity. ORCA therefore expects it to dodge half; it never does.
- Workspace bounds are not given to RVO2 (targets lie inside; ORCA keeps close to them).
"""

from __future__ import annotations

import math

import numpy as np

from eospp import portable
from eospp.observation import Observation, Plan
from eospp.planners.base import check_dimension
from eospp.planners.velocity import preferred_velocities, velocity_plan

TIME_HORIZON = 3.0  # s: agents closing at 2 s_max react from about 12 m, late enough not to
#                     freeze a 2 m-spaced swarm, early enough to turn at 2 m/s
TIME_HORIZON_OBST = 2.0  # s: a static obstacle is avoided from about 4 m at s_max
MAX_NEIGHBORS = 10  # the whole paper-sized swarm (N − 1 = 8) plus moving obstacles
POLYGON_SIDES = 16  # the circumscribing polygon is at most 2 % larger than the disc
MIN_POLYGON_RADIUS = 0.05  # m, RVO2 needs a non-degenerate polygon
QUANTIZE_HEADINGS = 72  # headings tried per speed level by orca-levels (every 5°)
PERTURBATION = 1.0e-4  # m/s, RVO2's Blocks example value


def _require_pyrvo():
    from eospp.planners.base import require_extra

    return require_extra("pyrvo", "orca")


def neighbor_distance(s_max: float, d_uav: float) -> float:
    """m: far enough to see every agent that can close the gap within the time horizon."""
    return 2.0 * s_max * TIME_HORIZON + d_uav


def disc_polygon(center: np.ndarray, radius: float, sides: int = POLYGON_SIDES
                 ) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of a regular polygon that contains the disc (RVO2 order)."""
    r = max(radius, MIN_POLYGON_RADIUS) / portable.cos(math.pi / sides)
    angles = 2.0 * math.pi * np.arange(sides) / sides
    return [(float(center[0] + r * portable.cos(a)), float(center[1] + r * portable.sin(a)))
            for a in angles]


class ORCAPlanner:
    """ORCA velocities every step; `quantize=True` snaps them to the model's speed levels."""

    dimensions = (2,)  # pyrvo is RVO2, the planar library

    def __init__(self, rng: np.random.Generator, *, quantize: bool = False):
        self._rvo = _require_pyrvo()
        self.rng = rng
        self.quantize = quantize
        self.name = "orca-levels" if quantize else "orca"
        self._last: np.ndarray | None = None  # (N, 2) m/s, commanded at the previous step
        self._sim = None  # RVO2 simulator, kept while the obstacle set stays the same
        self._key: tuple | None = None

    def plan(self, observation: Observation) -> Plan:
        check_dimension(observation, self)
        lim = observation.limits
        pos = observation.positions
        n = len(pos)
        levels = np.asarray(lim.speed_levels, dtype=float)
        s_max, tau = float(levels.max()), lim.tau
        if self._last is None or len(self._last) != n:
            self._last = np.zeros((n, 2))
        pref = preferred_velocities(pos, observation.targets, s_max, tau)
        # as RVO2's own examples do: perturb a little against deadlocks of perfect symmetry
        angle = self.rng.uniform(0.0, 2.0 * np.pi, n)
        pref = pref + PERTURBATION * np.column_stack([portable.cos(angle), portable.sin(angle)])

        sim = self._simulator(observation, n, s_max)
        for i in range(n):
            sim.set_agent_position(i, (float(pos[i, 0]), float(pos[i, 1])))
            sim.set_agent_velocity(i, (float(self._last[i, 0]), float(self._last[i, 1])))
            sim.set_agent_pref_velocity(i, (float(pref[i, 0]), float(pref[i, 1])))
        moving = np.any(observation.obstacle_velocities != 0.0, axis=1)
        for k, (c, v) in enumerate(zip(observation.obstacle_centers[moving],
                                       observation.obstacle_velocities[moving], strict=True)):
            sim.set_agent_position(n + k, (float(c[0]), float(c[1])))
            sim.set_agent_velocity(n + k, (float(v[0]), float(v[1])))
            sim.set_agent_pref_velocity(n + k, (float(v[0]), float(v[1])))
        sim.do_step()
        vel = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)],
                       dtype=float).reshape(n, 2)
        message = "orca"
        if self.quantize:
            vel, kept = _quantize(sim, vel, pref, levels)
            message = f"orca-levels: {kept}/{n} quantised within ORCA's half-planes"
        self._last = vel
        return velocity_plan(vel, observation, message=message)


    def _simulator(self, observation: Observation, n: int, s_max: float):
        """The RVO2 simulator for this step's agents and obstacles, rebuilt only when the
        static obstacle set or the number of agents changes (polygons are costly to add)."""
        lim = observation.limits
        moving = np.any(observation.obstacle_velocities != 0.0, axis=1)
        inflated = (observation.obstacle_radii + observation.obstacle_clearance
                    - lim.d_uav / 2.0)
        key = (n, lim.tau, lim.d_uav, s_max, observation.obstacle_centers[~moving].tobytes(),
               inflated.tobytes(), moving.tobytes(),
               np.linalg.norm(observation.obstacle_velocities, axis=1).tobytes())
        if self._sim is not None and self._key == key:
            return self._sim
        sim = self._rvo.RVOSimulator(lim.tau, neighbor_distance(s_max, lim.d_uav),
                                     MAX_NEIGHBORS, TIME_HORIZON, TIME_HORIZON_OBST,
                                     lim.d_uav / 2.0, s_max)
        for _ in range(n):
            sim.add_agent((0.0, 0.0))
        for r, v in zip(inflated[moving], observation.obstacle_velocities[moving],
                        strict=True):
            k = sim.add_agent((0.0, 0.0))
            sim.set_agent_radius(k, max(float(r), MIN_POLYGON_RADIUS))
            sim.set_agent_max_speed(k, float(np.linalg.norm(v)))
        for c, r in zip(observation.obstacle_centers[~moving], inflated[~moving], strict=True):
            sim.add_obstacle(disc_polygon(c, float(r)))
        sim.process_obstacles()
        self._sim, self._key = sim, key
        return sim


def _quantize(sim, velocities: np.ndarray, preferred: np.ndarray, speed_levels: np.ndarray
              ) -> tuple[np.ndarray, int]:
    """ORCA's own choice over the model's control set: of the velocities with a speed level
    and any of QUANTIZE_HEADINGS headings (ORCA's own heading among them) that satisfy the
    agent's ORCA half-planes, the one closest to the preferred velocity (ORCA's objective);
    if none does, the level closest to ORCA's speed along ORCA's heading. (Keeping ORCA's
    heading and rounding its speed instead froze agents that ORCA slows below 0.75 m/s to
    slide along an obstacle.)
    """
    out = np.empty_like(velocities)
    kept = 0
    grid = 2.0 * np.pi * np.arange(QUANTIZE_HEADINGS) / QUANTIZE_HEADINGS
    for i, v in enumerate(velocities):
        angles = np.append(grid, portable.arctan2(v[1], v[0]))
        unit = np.column_stack([portable.cos(angles), portable.sin(angles)])
        candidates = (speed_levels[:, None, None] * unit[None, :, :]).reshape(-1, 2)
        ok = np.ones(len(candidates), dtype=bool)
        for j in range(sim.get_agent_num_orca_lines(i)):
            direction, point = sim.get_agent_orca_line(i, j)
            d = np.asarray(direction, dtype=float)
            rel = np.asarray(point, dtype=float)[None, :] - candidates
            # RVO2: velocity u violates the line when det(direction, point − u) > 0
            ok &= d[0] * rel[:, 1] - d[1] * rel[:, 0] <= 1e-6
        if ok.any():
            miss = np.linalg.norm(candidates - preferred[i], axis=1)
            out[i] = candidates[np.flatnonzero(ok)[np.argmin(miss[ok])]]
            kept += 1
        else:
            speed = float(np.hypot(*v))
            out[i] = speed_levels[np.argmin(np.abs(speed_levels - speed))] * unit[-1]
    return out, kept
