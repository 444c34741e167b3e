"""Witness schedules: hand-built plans flown through the world on corridor, doorway and
crossing.

Each is a real successful run with no safety violation, so its steps are an upper bound on
the best makespan any planner can reach there: every valid lower bound is at most that
many steps (and the bounds the records report are). The plans are simple, not optimal: each
UAV flies a polyline (start, into its lane, along it, out to its target; on crossing, one
via-point chosen among several) at the top speed level, after a wait at its start chosen
greedily so that it keeps SEPARATION from the UAVs planned before it, and CLEARANCE beyond
a moving disc's keep-out, on every step's swept motion.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from eospp.geometry.distance import min_distance_over_step
from eospp.observation import Observation, Plan
from eospp.results.metrics import compute_metrics
from eospp.scenario import builtin_scenario
from eospp.world.loop import simulate

SEPARATION = 1.6  # m, kept by the plan (d_uav 1.5 and a margin)
CLEARANCE = 0.1  # m, kept by the plan beyond a moving disc's keep-out
MAX_WAIT = 120  # steps a UAV may wait at its start


def _walk(way: np.ndarray, step: float, tolerance: float) -> np.ndarray:
    """(S + 1, 2) m: positions along the polyline way (W, 2) m, each step exactly `step` m
    towards the way's point that far ahead, the last one landing within `tolerance` of its
    end with the speed level (a multiple of step / 4: 0.75, 1.5 or 2 m/s × τ) nearest."""
    p, seg, out = way[0].copy(), 1, [way[0].copy()]
    while np.linalg.norm(way[-1] - p) > tolerance:
        if np.linalg.norm(way[-1] - p) <= step:
            r = float(np.linalg.norm(way[-1] - p))
            lengths = np.array([0.375, 0.75, 1.0]) * step
            move = lengths[np.argmin(np.abs(r - lengths))]
            p = p + move * (way[-1] - p) / r
            out.append(p.copy())
            break
        while seg < len(way) - 1 and np.linalg.norm(way[seg] - p) < step:
            seg += 1
        a, b = (way[seg - 1], way[seg]) if np.linalg.norm(way[seg] - p) >= step else (
            way[seg], way[seg])
        # the point of segment a-b at distance `step` from p, the farther root
        d = b - a
        f = a - p
        qa, qb, qc = float(d @ d), 2.0 * float(f @ d), float(f @ f) - step * step
        u = 1.0 if qa == 0.0 else (-qb + np.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
        aim = a + min(max(u, 0.0), 1.0) * d
        p = p + step * (aim - p) / np.linalg.norm(aim - p)
        out.append(p.copy())
    return np.array(out)


def _schedule(ways: list[list[np.ndarray]], order: list[int], step: float, tolerance: float,
              discs: Discs | None = None) -> np.ndarray:
    """(T + 1, N, 2) m: every UAV's positions. In `order`, each UAV takes, of its candidate
    ways, the one and the wait at its start that arrive soonest while keeping SEPARATION
    (swept) from the UAVs before it and CLEARANCE beyond each disc's keep-out."""
    walks = [[_walk(w, step, tolerance) for w in options] for options in ways]
    placed: dict[int, np.ndarray] = {}
    horizon = max(len(w) for options in walks for w in options) + MAX_WAIT + 1
    for i in order:
        best: np.ndarray | None = None
        for walk in sorted(walks[i], key=len):
            for wait in range(MAX_WAIT):
                if best is not None and wait + len(walk) >= _arrival(best):
                    break
                track = np.vstack([np.repeat(walk[:1], wait, axis=0), walk])
                track = np.vstack([track, np.repeat(track[-1:], horizon - len(track), axis=0)])
                if all(_clear(track, other) for other in placed.values()) and (
                        discs is None or discs.clear(track)):
                    best = track
                    break
        if best is None:
            raise AssertionError(f"UAV {i} finds no wait")
        placed[i] = best
    tracks = np.stack([placed[i] for i in range(len(ways))], axis=1)
    moving = np.flatnonzero(np.any(np.diff(tracks, axis=0) != 0.0, axis=(1, 2)))
    return tracks[: moving[-1] + 2]


def _arrival(track: np.ndarray) -> int:
    """The step from which a padded track (T + 1, 2) m stays where it ends."""
    still = np.all(track == track[-1], axis=1)
    return int(len(track) - np.argmin(still[::-1]))


@dataclasses.dataclass(frozen=True)
class Discs:
    """Moving keep-out discs: centres (M, 2) m at t = 0, velocities (M, 2) m/s, keep-out radii
    (M,) m (r + d_obs), tau s."""

    centers: np.ndarray
    velocities: np.ndarray
    keep: np.ndarray
    tau: float

    def clear(self, track: np.ndarray) -> bool:
        """Whether track (T + 1, 2) m keeps CLEARANCE beyond every keep-out on every step."""
        k = np.arange(len(track))[:, None, None] * self.tau
        rel = track[:, None, :] - (self.centers[None] + k * self.velocities[None])
        gap = min_distance_over_step(rel[:-1], np.diff(rel, axis=0))  # (T, M)
        return bool(np.all(gap >= self.keep + CLEARANCE))


def _clear(a: np.ndarray, b: np.ndarray) -> bool:
    rel = a - b
    return bool(np.all(min_distance_over_step(rel[:-1], np.diff(rel, axis=0)) >= SEPARATION))


@dataclasses.dataclass
class ScriptedPlanner:
    """Flies precomputed positions: at step k each UAV's level and heading move it from
    row k to row k + 1 of the tracks `build(first observation)` returns ((T + 1, N, 2) m),
    with the assignment it returns (None: the world's) taken over at the first step."""

    build: Callable[[Observation], tuple[np.ndarray, np.ndarray | None]]
    name: str = "witness"
    tracks: np.ndarray | None = None

    def plan(self, obs: Observation) -> Plan:
        assignment = None
        if self.tracks is None:
            self.tracks, assignment = self.build(obs)
        k = min(obs.step, len(self.tracks) - 2)
        move = self.tracks[k + 1] - obs.positions if obs.step < len(self.tracks) - 1 else (
            np.zeros_like(obs.positions))
        length = np.linalg.norm(move, axis=1)
        levels_m = np.asarray(obs.limits.speed_levels) * obs.limits.tau
        level = np.argmin(np.abs(length[:, None] - levels_m[None, :]), axis=1)
        heading = np.mod(np.arctan2(move[:, 1], move[:, 0]), 2 * np.pi)
        speeds = np.asarray(obs.limits.speed_levels)[level]
        return Plan(levels=level, headings=heading, speeds=speeds, feasible=True,
                    assignment=assignment)


def _corridor(obs: Observation) -> tuple[np.ndarray, None]:
    """Eastbound UAVs in two lanes (y 27.4, 29.0), westbound in two (30.6, 32.2): the two
    directions pass 1.6 m apart. The low row takes the low lane of its direction, the high
    row the high one, the middle row splits by start column; ramps are 6 m long."""
    positions, ways = obs.positions, []
    for p, q in zip(positions, obs.targets, strict=True):
        east = q[0] > p[0]
        low, high = (27.4, 29.0) if east else (30.6, 32.2)
        if abs(p[1] - 30.0) > 1e-6:
            lane = low if p[1] < 30.0 else high
        else:
            lane = low if (p[0] < 6.0) == east else high
        sign = 1.0 if east else -1.0
        ways.append([np.array([p, [p[0] + 6 * sign, lane], [q[0] - 6 * sign, lane], q])])
    order = list(np.argsort(np.abs(positions[:, 0] - 30.0), kind="stable"))
    return _schedule(ways, order, 0.4, 0.2), None


def _doorway(obs: Observation) -> tuple[np.ndarray, None]:
    """Three lanes through the 4 m door (x 28.4, 30, 31.6, from y 25 to 35): the two left
    columns take the left lane, the middle one the middle, the two right ones the right;
    the row nearest the door goes first."""
    positions, ways = obs.positions, []
    for p, q in zip(positions, obs.targets, strict=True):
        lane = 28.4 if p[0] < 29.0 else 30.0 if p[0] < 31.0 else 31.6
        ways.append([np.array([p, [lane, 25.0], [lane, 35.0], q])])
    order = list(np.lexsort((np.abs(positions[:, 0] - 30.0), -positions[:, 1])))
    return _schedule(ways, order, 0.4, 0.2), None


def _crossing(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The grid keeps its shape: start column and row k to target column and row k, so no
    UAV's way runs through another's start. Each flies straight or through one via-point on
    the disc's line x = 30 (y from 14 to 46 m, 0.5 m apart), ahead of or behind the disc;
    the far column chooses first."""
    positions, targets = obs.positions, obs.targets
    rank = np.lexsort((positions[:, 1], positions[:, 0]))  # by column, then row
    place = np.lexsort((targets[:, 1], targets[:, 0]))
    assignment = np.empty(len(positions), dtype=int)
    assignment[rank] = place
    goal = targets[assignment]
    discs = Discs(obs.obstacle_centers, obs.obstacle_velocities,
                  obs.obstacle_radii + obs.obstacle_clearance, obs.limits.tau)
    ways = [[np.array([p, q])] + [np.array([p, [30.0, y], q]) for y in np.arange(14.0, 46.1, 0.5)]
            for p, q in zip(positions, goal, strict=True)]
    order = list(np.lexsort((-np.linalg.norm(goal - positions, axis=1), -goal[:, 0])))
    return _schedule(ways, order, 0.4, 0.2, discs), assignment


@pytest.mark.parametrize(("name", "build", "steps"), [("corridor", _corridor, 131),
                                                       ("doorway", _doorway, 108),
                                                       ("crossing", _crossing, 103)])
def test_a_witness_schedule_flies_safely_and_no_bound_exceeds_it(name, build, steps):
    sc = builtin_scenario(name)
    result = simulate(sc.instantiate(np.random.default_rng(0)), ScriptedPlanner(build))
    m = compute_metrics(result)
    assert m.success and m.safety_violations == 0 and m.workspace_violations == 0
    assert m.steps == steps  # the best makespan there is at most this
    assert m.lower_bound <= m.steps
