"""navground's obstacle-avoidance behaviours as peers (Guzzi et al., IDSIA; `navground.core`).

One planner, the behaviour chosen by name (`BEHAVIOURS`): `nav-hl` (Guzzi's human-like
heuristic), `nav-hrvo` (hybrid reciprocal velocity obstacles), `nav-sf` (Helbing's social
force) and `nav-orca` (navground's own ORCA, a cross-check of the RVO2 peer `orca`). Each
step every UAV's behaviour is given its state, target and surroundings and asked for one
command (`Behavior.compute_cmd(τ)`); nothing of navground's own simulation is used, the
eospp simulator executes the velocities (`planners.velocity.velocity_plan`).

- Agents: one behaviour per UAV, omnidirectional kinematics at s_max, radius d_uav / 2, so
  two agents touching are d_uav apart; a safety margin of SAFETY_MARGIN on top absorbs the
  discrete step (the behaviours reason in continuous time; the world holds a command for τ).
  Their current velocity: the one commanded at the previous step (positions are all a
  planner observes; the wind is unobserved, as for EOSPP), kept per UAV id across dropouts.
- Neighbours: as for `orca` (RVO2's defaults there), the MAX_NEIGHBORS nearest other UAVs
  within the horizon `orca.neighbor_distance` (13.5 m at s_max = 2 m/s), with their last
  commanded velocity (all UAVs within it made HRVO and social force take 15-25 s a step at
  1,000 UAVs); moving obstacles as neighbours of radius r_o + clearance − d_uav / 2 with
  their observed velocity. The reciprocal behaviours (HRVO, ORCA) then expect an obstacle to
  take its share of the avoidance; it never does (as for `orca`).
- Static obstacles (and hovering dropped-out UAVs): navground discs of radius
  r_o + clearance − d_uav / 2; the behaviour adds the agent radius back, so the UAV's centre
  keeps r_o + clearance from the obstacle's centre (docs/model.md, The problem). The workspace: four
  line obstacles d_uav / 2 outside its edges, so the centre may reach but not cross them.
- Target: the assigned target point, tolerance ARRIVAL_TOLERANCE. Commands never overshoot
  it: the component towards it is capped at distance / τ (HL and social force otherwise
  oscillate round it at s_max). Speeds are clipped to s_max (navground works in float32).
- Parameters: navground's defaults, except ORCA's time horizons, set to the `orca` peer's
  so that the two ORCAs can be compared.
"""

from __future__ import annotations

import importlib

import numpy as np

from eospp.observation import Observation, Plan
from eospp.planners.base import check_dimension
from eospp.planners.orca import MAX_NEIGHBORS, TIME_HORIZON, TIME_HORIZON_OBST, neighbor_distance
from eospp.planners.velocity import velocity_plan

#: planner name -> navground behaviour type
BEHAVIOURS = {"nav-hl": "HL", "nav-hrvo": "HRVO", "nav-sf": "SocialForce", "nav-orca": "ORCA"}
SAFETY_MARGIN = 0.1  # m, added to d_uav and to every clearance by the behaviours
ARRIVAL_TOLERANCE = 0.05  # m, navground's target tolerance (the world's is 0.25 m)
MAX_ANGULAR_SPEED = 10.0  # rad/s, irrelevant to an omnidirectional agent but must be set


def _require_navground(name: str):
    from eospp.planners.base import require_extra

    require_extra("navground", name)
    return importlib.import_module("navground.core")


class NavgroundPlanner:
    """A navground behaviour for every UAV, asked once per step for its velocity."""

    dimensions = (2,)  # navground's behaviours are planar: not applicable to a 3D scenario

    def __init__(self, name: str):
        if name not in BEHAVIOURS:
            raise ValueError(f"unknown navground planner {name!r} (choose from "
                             f"{', '.join(BEHAVIOURS)})")
        self._core = _require_navground(name)
        self.name = name
        self.behaviour = BEHAVIOURS[name]
        self._agents: dict[int, object] = {}  # UAV id -> its navground Behavior
        self._last: dict[int, np.ndarray] = {}  # UAV id -> (2,) m/s, commanded last step
        self._static_key: tuple | None = None
        self._static: list = []

    def plan(self, observation: Observation) -> Plan:
        check_dimension(observation, self)
        core = self._core
        lim = observation.limits
        pos = observation.positions
        ids = observation.ids()
        n = len(pos)
        s_max, tau = lim.s_max, lim.tau
        radius = lim.d_uav / 2.0
        last = np.array([self._last.get(int(i), np.zeros(2)) for i in ids]).reshape(n, 2)
        moving = np.any(observation.obstacle_velocities != 0.0, axis=1)
        keep = observation.obstacle_radii + observation.obstacle_clearance - radius
        static = self._static_obstacles(observation, keep, moving)
        walls = self._walls(observation.bounds, radius)
        obstacles = [core.Neighbor(c, max(float(r), 0.0), v, -1 - k) for k, (c, r, v) in
                     enumerate(zip(observation.obstacle_centers[moving], keep[moving],
                                   observation.obstacle_velocities[moving], strict=True))]
        horizon = neighbor_distance(s_max, lim.d_uav)
        near = _neighbours(pos, horizon)
        velocity = np.empty((n, 2))
        for i in range(n):
            agent = self._agent(int(ids[i]), s_max, radius, horizon)
            agent.position = pos[i]
            agent.velocity = last[i]
            agent.target = core.Target.Point(observation.targets[i], ARRIVAL_TOLERANCE)
            state = agent.environment_state
            state.neighbors = [core.Neighbor(pos[j], radius, last[j], int(ids[j]))
                               for j in near[i]] + obstacles
            state.static_obstacles = static
            state.line_obstacles = walls
            velocity[i] = agent.compute_cmd(tau).velocity
        velocity = _no_overshoot(velocity, pos, observation.targets, tau)
        speed = np.linalg.norm(velocity, axis=1)
        velocity *= np.minimum(1.0, s_max / np.maximum(speed, 1e-300))[:, None]
        self._last = {int(i): v for i, v in zip(ids, velocity, strict=True)}
        return velocity_plan(velocity, observation, message=f"{self.name}: {self.behaviour}")

    def _agent(self, uav: int, s_max: float, radius: float, horizon: float):
        """UAV `uav`'s behaviour, made on first need."""
        agent = self._agents.get(uav)
        if agent is None:
            core = self._core
            agent = core.Behavior.make_type(self.behaviour)
            agent.kinematics = core.kinematics.OmnidirectionalKinematics(s_max,
                                                                         MAX_ANGULAR_SPEED)
            agent.radius = radius
            agent.optimal_speed = s_max
            agent.safety_margin = SAFETY_MARGIN
            agent.horizon = horizon
            if self.behaviour == "ORCA":
                agent.set("time_horizon", TIME_HORIZON)
                agent.set("static_time_horizon", TIME_HORIZON_OBST)
            agent.prepare()
            self._agents[uav] = agent
        return agent

    def _static_obstacles(self, observation: Observation, keep: np.ndarray,
                          moving: np.ndarray) -> list:
        """navground discs for the static obstacles, rebuilt only when they change."""
        centers = observation.obstacle_centers[~moving]
        radii = np.maximum(keep[~moving], 0.0)
        key = (centers.tobytes(), radii.tobytes())
        if key != self._static_key:
            self._static = [self._core.Disc(c, float(r)) for c, r in
                            zip(centers, radii, strict=True)]
            self._static_key = key
        return self._static

    def _walls(self, bounds: np.ndarray, radius: float) -> list:
        (x0, x1), (y0, y1) = bounds - np.array([[radius, -radius], [radius, -radius]])
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        return [self._core.LineSegment(corners[k], corners[(k + 1) % 4]) for k in range(4)]


def _neighbours(positions: np.ndarray, reach: float) -> list[np.ndarray]:
    """For each UAV, its MAX_NEIGHBORS nearest other UAVs within `reach` m."""
    from scipy.spatial import cKDTree

    k = min(MAX_NEIGHBORS + 1, len(positions))
    dist, idx = cKDTree(positions).query(positions, k=k, distance_upper_bound=reach)
    dist, idx = np.reshape(dist, (len(positions), k)), np.reshape(idx, (len(positions), k))
    return [idx[i][(idx[i] != i) & np.isfinite(dist[i])] for i in range(len(positions))]


def _no_overshoot(velocity: np.ndarray, positions: np.ndarray, targets: np.ndarray,
                  tau: float) -> np.ndarray:
    """(N, 2) m/s: each command with its component towards the target capped at
    distance / τ, so that one step never carries a UAV past its target."""
    gap = targets - positions
    dist = np.linalg.norm(gap, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(dist[:, None] > 0.0, gap / dist[:, None], 0.0)
    along = np.einsum("ij,ij->i", velocity, unit)
    excess = np.maximum(along - dist / tau, 0.0)
    return velocity - excess[:, None] * unit


__all__ = ["BEHAVIOURS", "NavgroundPlanner"]
