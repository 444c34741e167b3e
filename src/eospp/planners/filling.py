"""Filling tight target formations (issue 11): expand, then contract together.

A target formation whose points are closer than 2 d_uav (plus a margin) can deadlock a
planner that sends every UAV straight for its own point: once the outer points are taken,
no UAV can pass between two settled neighbours (that needs 2 d_uav), so an interior point
filled late is never reached, and no UAV moves aside since moving costs it objective. The
guided planner's field makes it worse: it routes around settled UAVs as discs of radius
d_uav + δ/2, which close gaps narrower than 2 d_uav + δ.

`Filling` removes the deadlock without any reasoning about order:

1. **Expand.** Each cluster of tight targets (connected by gaps < `TIGHT`) is scaled about
   its centroid, c + s (t − c), until its smallest gap is `SPREAD` (room for a UAV between
   two settled neighbours, also for the field's inflated discs). Expanded points must stay
   inside the workspace and off the obstacles' clearance (with a margin), and so must the
   way from each expanded point back to its real one; otherwise s is lowered, and a
   cluster that cannot get a gap of at least 2 d_uav + `MARGIN` is left as it is. The UAVs
   fly to the expanded points with the planner's guidance, as to any targets.
2. **Contract.** Once every UAV of the cluster is within `ARRIVED` of its expanded point
   (or the cluster has made no progress for `PATIENCE` steps), the scale shrinks to 1 in
   steps of at most `RATE` m for the farthest point, and only while every UAV keeps within
   `LAG` of its moving point (or the lag has not improved for `HOLD` steps). Each point
   moves along a homothety, so every pairwise distance shrinks monotonically towards the
   real one, which is feasible: the swarm closes like a hand, no one passes anyone.
3. **Formation.** From the start of the contraction on, the cluster's UAVs are guided by
   the straight distance to their (moving) points: they are in sight of them, and the
   field's settled discs (which overlap at the real gaps) would only bend their ways.

Formations whose gaps are all ≥ `TIGHT` pass through unchanged (every target, every step).
The state is per run (one `Filling` per planner) and is reset when the targets change
(a new leg of a show, a re-assignment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial.distance import cdist

from eospp.problem.step import StepProblem

MARGIN = 0.5  # m, on top of 2 d_uav: a gap below 2 d_uav + MARGIN is tight
ROOM = 1.0  # m, on top of 2 (d_uav + δ/2): the gap an expanded formation aims for
ARRIVED = 0.3  # m: a UAV this close to its expanded point is there
LAG = 0.3  # m: the contraction moves on while every UAV is this close to its point
RATE = 0.6  # of s_max τ: how far the farthest point moves per step of contraction
PATIENCE = 40  # steps without PROGRESS of a cluster before it contracts anyway
PROGRESS = 0.1  # m, of the cluster's summed distance to its expanded points
HOLD = 15  # steps of contraction without a better lag before it moves on anyway
STEPS = 24  # scales tried between the wanted one and 1 when the wanted one does not fit

EXPAND, CONTRACT, FORMED = 0, 1, 2


def tight_gap(d_uav: float) -> float:
    """The smallest target gap (m) that needs no filling: room to pass between two."""
    return 2.0 * d_uav + MARGIN


@dataclass
class _Cluster:
    members: np.ndarray  # (k,) int, the UAVs whose targets form the cluster
    center: np.ndarray  # (2,) float, m
    wanted: float  # the expanded scale
    scale: float  # the scale now
    phase: int
    best: float = np.inf  # m, the least summed distance (EXPAND) or lag (CONTRACT) so far
    since: int = 0  # steps since `best` improved


class Filling:
    """Per-run state of the expand-then-contract strategy; see the module docstring."""

    def __init__(self) -> None:
        self._targets: np.ndarray | None = None  # (N, 2) float, m, the real targets
        self._clusters: list[_Cluster] = []

    @property
    def active(self) -> bool:
        """Some cluster is being filled (its targets are not the real ones yet)."""
        return any(c.phase != FORMED or c.scale > 1.0 for c in self._clusters)

    def step(self, problem: StepProblem) -> tuple[np.ndarray, np.ndarray]:
        """The step's targets and which UAVs fly in formation.

        Returns targets (N, 2) float, m (the problem's own for UAVs in no tight cluster) and
        formation (N,) bool: the UAVs to guide by the straight distance to those targets.
        """
        real = problem.targets
        if self._targets is None or self._targets.shape != real.shape or not np.array_equal(
                self._targets, real):
            self._targets = real.copy()
            self._clusters = clusters(problem)
        targets = real.copy()
        formation = np.zeros(len(real), dtype=bool)
        reach = float(problem.speed_levels.max()) * problem.tau
        for c in self._clusters:
            m = c.members
            spread = real[m] - c.center
            gap = np.hypot(*(self._points(c, spread) - problem.positions[m]).T)
            if c.phase == EXPAND:
                if gap.max() <= ARRIVED or _stalled(c, float(gap.sum()), PROGRESS, PATIENCE):
                    c.phase, c.best, c.since = CONTRACT, np.inf, 0
            elif c.phase == CONTRACT:
                lag = float(gap.max())
                if lag <= LAG or _stalled(c, lag, 0.01, HOLD):
                    far = float(np.hypot(*spread.T).max())
                    c.scale = max(1.0, c.scale - RATE * reach / max(far, 1e-9))
                    c.best, c.since = np.inf, 0
                    if c.scale == 1.0:
                        c.phase = FORMED
            targets[m] = self._points(c, spread)
            formation[m] = c.phase != EXPAND
        return targets, formation

    @staticmethod
    def _points(c: _Cluster, spread: np.ndarray) -> np.ndarray:
        return c.center + c.scale * spread


def _stalled(c: _Cluster, value: float, progress: float, patience: int) -> bool:
    """Count a step of no progress on `value` (progress: the least drop that counts)."""
    if value < c.best - progress:
        c.best, c.since = value, 0
        return False
    c.since += 1
    return c.since >= patience


def clusters(problem: StepProblem) -> list[_Cluster]:
    """The tight clusters of the problem's targets, each with the scale it expands to
    (clusters that cannot be expanded to a useful gap are left out)."""
    t = problem.targets
    n = len(t)
    if n < 2:
        return []
    gaps = cdist(t, t)
    np.fill_diagonal(gaps, np.inf)
    tight = tight_gap(problem.d_uav)
    count, label = connected_components(gaps < tight, directed=False)
    spread_to = 2.0 * (problem.d_uav + 0.5 * problem.delta) + ROOM
    out = []
    for k in range(count):
        m = np.flatnonzero(label == k)
        if len(m) < 2:
            continue
        least = float(gaps[np.ix_(m, m)].min())
        center = t[m].mean(axis=0)
        wanted = spread_to / least
        scale = _fitting_scale(problem, m, center, wanted)
        if scale * least >= tight:
            out.append(_Cluster(m, center, wanted, scale, EXPAND))
    return out


def _fitting_scale(problem: StepProblem, members: np.ndarray, center: np.ndarray,
                   wanted: float) -> float:
    """The largest scale ≤ `wanted` (tried on a grid down to 1) whose expanded points keep
    inside the workspace and, with the way back to the real points, off every obstacle's
    clearance (plus δ/2 and the other targets' tight gap); 1 when none does."""
    t = problem.targets
    others = np.setdiff1d(np.arange(len(t)), members)
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    edge = problem.d_uav
    need = problem.obstacle_radii + problem.obstacle_clearance + 0.5 * problem.delta
    static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
    centers, need = problem.obstacle_centers[static], need[static]
    real = t[members]
    for scale in np.linspace(wanted, 1.0, STEPS + 1):
        points = center + scale * (real - center)
        if np.any(points < lo + edge) or np.any(points > hi - edge):
            continue
        if len(centers) and np.any(_segment_distance(real, points, centers)
                                   < need[None, :]):
            continue
        if len(others) and cdist(points, t[others]).min() < tight_gap(problem.d_uav):
            continue
        return float(scale)
    return 1.0


def _segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each segment a_i b_i to each point c_j: (K, M) float, m.
    a, b: (K, 2) float, m; c: (M, 2) float, m."""
    ab = (b - a)[:, None, :]
    ac = c[None, :, :] - a[:, None, :]
    length = np.maximum((ab * ab).sum(axis=2), 1e-12)
    u = np.clip((ac * ab).sum(axis=2) / length, 0.0, 1.0)
    return np.linalg.norm(ac - u[..., None] * ab, axis=2)
