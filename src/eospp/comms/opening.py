"""The agreed opening: the first steps every UAV flies blind, known to all at the start.

At the start a decentralised UAV knows its neighbours only as the agreed start formation,
and until their words arrive (0.1-0.3 s late on the lossy network, some lost) each is a
disc growing at s_max about its start point: a swarm 2 m apart hovers and creeps for its
first steps (the lossy `obstacle` runs' last UAV lost 6.9 steps by step 14, against the
centralised run at full speed throughout). What is agreed before the flight (the start
formation, the assignment, the obstacles) fixes more than that: every UAV can fly straight
at its top speed towards its target for a few steps, if no two such lines come within
d_uav of each other and none comes near an obstacle or a wall, and every UAV can compute
every other's lines. Where no two UAVs start near enough to hold each other back
(`CROWDED_STEPS`) there is no opening. Else `opening` finds those lines: each UAV flies
min(`STEPS`, the whole top-speed steps short of its target) steps, then hovers until the
opening's end; where two lines (or a line and a hovering UAV) would come within d_uav
(plus `SLACK`), the one of higher id flies a step fewer, and so on until none do (it
terminates: each round takes a step from some UAV); where that cuts more than `CUT` of the
steps, there is no opening. Every UAV's motion during the opening is then known exactly to
all, whatever the network delivers (`DecentralisedPlanner` poses it as each neighbour's
word), and at its end every UAV plans as before, from a known place.

Flown blind, the opening needs a world that does what was agreed: no moving obstacle
(none is opened then), eq. (1) (no acceleration limits: eospp-dec flies none) and a
single speed class. A uniform wind moves every UAV alike, so the lines keep their
distances; against the static obstacles and the walls a line keeps `MARGIN` m more than
its clearance, which a drift of up to `MARGIN` / (`STEPS` τ) (1 m/s at τ = 0.2 s) cannot
use up (a stronger one can: the planner cannot see the wind). Where the world changes
from the one agreed (a UAV drops out and stops where it is, an obstacle comes into
sensing range), the opening ends for every UAV (`Opening.holds`), each word cut back to
where it puts its UAV then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp import portable
from eospp.geometry.distance import min_distance_over_step
from eospp.geometry.heading import heading_of
from eospp.observation import Observation

STEPS = 10  # steps of the opening at most (2 s at τ = 0.2 s)
MARGIN = 2.0  # m a line keeps beyond its clearance from static obstacles and the walls
SLACK = 0.1  # m two lines keep beyond d_uav: the start they are computed from is an
# observation (0.05 m of position noise on each UAV of `benchmarks/faults.py`)
CUT = 0.1  # a swarm opens only where the cut lines lose at most this share of its steps:
# a UAV cut short hovers the rest of the opening (scale-100's lines, a quarter cut, flew
# seeds 0-7 in 69.0 steps against 64.1 without an opening)
CROWDED_STEPS = 2  # a swarm opens only where some UAV starts within d_uav plus this many
# steps of both closing at top speed of another (where the discs growing about the start
# hold it back); a ring 7.8 m apart flies off at full speed anyway, and opened it came
# into its centre all at once (lossy circle-16, 30 runs: 135.4 -> 146.3 steps)


@dataclass(frozen=True)
class Opening:
    """The agreed opening: UAV k (by id) flies `velocity[k]` ((N, D) m/s; top speed level
    `level` at `heading[k]` rad) for `steps[k]` steps from `start[k]` ((N, D) m), then
    hovers until `end` s (the opening's; the flight starts at 0 s); it was agreed for
    the UAVs `flying` ((F,) int ids) among the static obstacles `obstacles` (centres
    (M, D) m, radii (M,) m, each with its clearance)."""

    start: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    steps: np.ndarray
    level: int
    tau: float
    end: float
    flying: np.ndarray
    obstacles: tuple[np.ndarray, np.ndarray]

    def holds(self, flying: np.ndarray, observation: Observation) -> bool:
        """Whether the world is still the one it was agreed for: the same UAVs `flying`
        ((F,) int ids, sorted) and the same obstacles in `observation` (a UAV that drops
        out stops where it is, an obstacle comes into sensing range: the lines were not
        checked against either)."""
        centers, radii = self.obstacles
        return (np.array_equal(flying, self.flying)
                and np.array_equal(observation.obstacle_centers, centers)
                and np.array_equal(observation.obstacle_radii
                                   + observation.obstacle_clearance, radii))

    def word(self, senders: np.ndarray, now: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the opening says of `senders` ((J,) int) at `now` (< `end`), as a word:
        `next` (J, D) m, the place at `until`; velocity (J, D) m/s, flown until then;
        `until` (J,) s: the end of its straight line while it flies it, then the opening's
        end, hovering."""
        flying = self._flying(senders, now)
        last = self.start[senders] + (self.steps[senders] * self.tau)[:, None] \
            * self.velocity[senders]
        velocity = np.where(flying[:, None], self.velocity[senders], 0.0)
        until = np.where(flying, self.steps[senders] * self.tau, self.end)
        return last, velocity, until

    def place(self, uav: int, now: float) -> np.ndarray:
        """(D,) m: where UAV `uav` is at `now` as agreed."""
        flown = min(now, float(self.steps[uav]) * self.tau)
        return self.start[uav] + flown * self.velocity[uav]

    def flies(self, uav: int, now: float) -> bool:
        """Whether UAV `uav` flies its line in the step from `now` (else it hovers)."""
        return bool(self._flying(np.array([uav]), now)[0])

    def _flying(self, uavs: np.ndarray, now: float) -> np.ndarray:
        """(J,) bool: whether each of `uavs` ((J,) int) flies its line in the step from
        `now`."""
        return now + self.tau <= self.steps[uavs] * self.tau + 1e-9


def opening(observation: Observation, steps: int = STEPS, cut: float = CUT
            ) -> Opening | None:
    """The agreed opening of the swarm at its start (the observation of step 0, every
    UAV's id its row), or None where there is none: a moving obstacle, a mixed swarm, 3D,
    no two UAVs that start within `CROWDED_STEPS` of each other, lines cut by more than
    `cut` of their steps, or no UAV that may fly a step."""
    lim = observation.limits
    if (observation.dimension != 2 or observation.mixed
            or np.any(observation.obstacle_velocities != 0.0)):
        return None
    n = int(observation.ids().max()) + 1
    start = np.zeros((n, 2))
    targets = np.zeros((n, 2))
    start[observation.ids()] = observation.positions
    targets[observation.ids()] = observation.targets
    flying = np.zeros(n, dtype=bool)
    flying[observation.ids()] = True
    levels = np.asarray(lim.speed_levels, dtype=float)
    level = int(np.argmax(levels))
    top, tau = float(levels[level]), float(lim.tau)
    way = targets - start
    heading = heading_of(way)
    velocity = top * np.stack([portable.cos(heading), portable.sin(heading)], axis=1)
    reach = np.floor(np.linalg.norm(way, axis=1) / (top * tau) + 1e-9).astype(np.int64)
    k = full = np.where(flying, np.minimum(steps, reach), 0)
    crowded = lim.d_uav + 2.0 * CROWDED_STEPS * top * tau  # m
    near = cKDTree(start).query_pairs(max(2.0 * top * tau * steps + lim.d_uav, crowded),
                                      output_type="ndarray").reshape(-1, 2)
    near = near[flying[near].all(axis=1)]  # pairs that could meet, or hold each other back
    if not np.any(np.linalg.norm(start[near[:, 0]] - start[near[:, 1]], axis=1)
                  <= crowded):
        return None  # nobody is held back at the start
    while k.any():
        short = _blocked(start, velocity, k, tau, observation) | _crossing(
            start, velocity, k, tau, near, lim.d_uav)
        if not short.any():
            break
        k = np.where(short, k - 1, k)
    if not k.any() or (full - k).sum() > cut * full.sum():
        return None
    return Opening(start=start, velocity=velocity, heading=heading, steps=k, level=level,
                   tau=tau, end=float(k.max()) * tau, flying=np.sort(observation.ids()),
                   obstacles=(observation.obstacle_centers.copy(),
                              observation.obstacle_radii + observation.obstacle_clearance))


def _blocked(start: np.ndarray, velocity: np.ndarray, k: np.ndarray, tau: float,
             observation: Observation) -> np.ndarray:
    """(N,) bool: the UAVs whose line of k steps comes within its clearance plus MARGIN
    of a static obstacle, or ends within MARGIN of a wall."""
    moving = k > 0
    line = (k * tau)[:, None] * velocity  # (N, 2) m
    out = np.zeros(len(k), dtype=bool)
    if len(observation.obstacle_radii):
        rel = start[:, None, :] - observation.obstacle_centers[None]  # (N, M, 2)
        need = observation.obstacle_radii + observation.obstacle_clearance + MARGIN
        out |= (min_distance_over_step(rel, line[:, None, :]) < need).any(axis=1)
    end = start + line
    bounds = np.asarray(observation.bounds, dtype=float)
    out |= ((end < bounds[:, 0] + MARGIN) | (end > bounds[:, 1] - MARGIN)).any(axis=1)
    return out & moving


def _crossing(start: np.ndarray, velocity: np.ndarray, k: np.ndarray, tau: float,
              pairs: np.ndarray, d_uav: float) -> np.ndarray:
    """(N,) bool: for each pair (P, 2) of UAVs (i < j) that would come within d_uav
    (plus SLACK) over the opening, the one of higher id that still flies (else the
    other)."""
    if len(pairs) == 0:
        return np.zeros(len(k), dtype=bool)
    i, j = pairs[:, 0], pairs[:, 1]
    ti, tj = k[i] * tau, k[j] * tau
    first = np.minimum(ti, tj)[:, None]  # s, both fly until then
    rel = start[i] - start[j]
    gap_a = min_distance_over_step(rel, (velocity[i] - velocity[j]) * first)
    at = rel + (velocity[i] - velocity[j]) * first  # relative place when one stops
    on = np.where((ti > tj)[:, None], velocity[i], -velocity[j])  # the one still flying
    gap_b = min_distance_over_step(at, on * (np.maximum(ti, tj)[:, None] - first))
    close = np.minimum(gap_a, gap_b) < d_uav + SLACK
    still = (k[i] == 0) & (k[j] == 0)  # where they start: not the opening's
    close &= ~still
    out = np.zeros(len(k), dtype=bool)
    cut = np.where(k[j] > 0, j, i)[close]
    out[cut] = True
    return out
