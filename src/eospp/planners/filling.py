"""Filling tight target formations: expand, then contract together.

A target formation whose points are closer than 2 d_uav (plus a margin) can deadlock a
planner that sends every UAV straight for its own point: once the outer points are taken,
no UAV can pass between two settled neighbours (that needs 2 d_uav), so an interior point
filled late is never reached, and no UAV moves aside since moving costs it objective. The
guided planner's field makes it worse: it routes around settled UAVs as discs of radius
d_uav + δ/2, which close gaps narrower than 2 d_uav + δ.

`Filling` removes the deadlock without any reasoning about order:

1. **Expand.** Each cluster of tight targets (linked by gaps < `tight_gap`, 2 d_uav +
   `MARGIN`) is scaled about its centroid, c + s (t − c), until its least gap is
   2 (d_uav + δ/2) + `ROOM` (room for a UAV between two settled neighbours, also between
   the field's inflated discs). Expanded points must stay d_uav inside the workspace and,
   with the straight way back to their real points, off the static obstacles' clearance
   (+ δ/2); otherwise s is lowered. When no scale gives at least the tight gap (a cluster
   boxed in across, as in a corridor), the cluster is *lined up* along an axis instead:
   stretched and sheared along it so that every two points are that far apart along it,
   and shifted into the workspace (`_lined_up`); a cluster that fits neither is left as it
   is. The UAVs fly to the expanded points with the planner's guidance, as to any targets.
2. **Contract.** Once every UAV of the cluster is within `ARRIVED` of its expanded point
   (or the cluster has made no progress for `PATIENCE` steps), the points move back along
   the straight ways to the real targets, all in the same proportion, the farthest at most
   `RATE` s_max τ a step, and only while every UAV keeps within `LAG` of its moving point
   (or the lag has not improved for `HOLD` steps). The points are then an affine image of
   the targets, A(λ) = (1 − λ) A + λ I, and for both maps every pairwise distance shrinks
   monotonically towards the real one, which is feasible: the swarm closes like a hand,
   no one passes anyone.
3. **Formation.** From the start of the contraction on, the cluster's UAVs in sight of
   their (moving) points (`in_sight`: no static obstacle's clearance across the straight
   way) are guided by the straight distance to them: the field's settled discs (which
   overlap at the real gaps) would only bend their ways. A UAV still behind a wall (the
   cluster contracted on `PATIENCE`) keeps the field: straight, a wall between is a local
   minimum (a zig-zag corridor's swarm hovered under its last wall for 800 steps).

A cluster whose UAVs come in **in order** (`in_order`: along the way into the cluster, every
UAV whose target lies deeper is ahead of each UAV whose shallower target lies near its way,
as a block translated through a corridor or a door) skips the expansion too: its UAVs fly to
their real targets, the deeper ones first, so none has to pass between two settled ones
(the corridor's two blocks: 141 steps against 218 expanded and contracted, witness 131).
Should the cluster make no progress for `PATIENCE` steps meanwhile, it expands after all;
after `STUCK` such steps about its targets its UAVs may swap again (`stuck`): two that came
in each near the other's target, in the pocket of their settled neighbours, pass only so. A swap
among its own points keeps it in order (`keeps_order` refuses one that breaks an order
that holds).

A cluster that can fly straight in (`flies_in`: a block coming in as a block, whose
synchronised straight lines keep every pair apart, its own and those of the UAVs whose ways
come near, and keep off the static obstacles) skips the expansion: it contracts from where
it is, the farthest at top speed, since no UAV then has to pass between two settled ones.

Formations whose gaps are all ≥ `tight_gap(d_uav)` pass unchanged (every target, every step).
The state is per run (a `FillState`, taken and returned by every step) and is reset when
the targets change (a new leg of a show, a re-assignment), but for swaps inside clusters
filling in order. A cluster whose UAVs all hold
their targets already (within `ARRIVED`) is left as it is: a formation flown in needs no
room to fill.

**Bounded.** The clusters come from a k-d tree of the targets (pairs within the tight gap,
O(N log N), never the N × N distance matrix), and each try of an expansion looks up the
other targets near the tried points only. Given a deadline, `Filling.step` expands the
clusters of a new target set while it has not passed and the rest on later steps, each
resumed at the try where it stopped (the search is a generator); the UAVs of a cluster not
yet expanded fly to their real targets meanwhile.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.optimizers.budget import Deadline
from eospp.problem.step import StepProblem
from eospp.problem.straight import synchronised_separations

MARGIN = 0.0  # m, on top of 2 d_uav: a gap below 2 d_uav + MARGIN is tight (0.5 also
# filled forest's and narrow-gap's 3 m gaps: 15 % slower there, docs/decisions.md)
ROOM = 1.0  # m, on top of 2 (d_uav + δ/2): the gap an expanded formation aims for
ARRIVED = 0.3  # m: a UAV this close to its expanded point is there
LAG = 0.3  # m: the contraction moves on while every UAV is this close to its point
RATE = 0.6  # of s_max τ: how far the farthest point moves per step of contraction
PATIENCE = 40  # steps without PROGRESS of a cluster before it contracts anyway
PROGRESS = 0.1  # m, of the cluster's summed distance to its expanded points
STUCK = 10  # steps without PROGRESS of a cluster filling in order before its UAVs may
# swap again (`stuck`): well within PATIENCE, after which it expands
HOLD = 15  # steps of contraction without a better lag before it moves on anyway
STEPS = 24  # scales tried between the wanted one and 1 when the wanted one does not fit

EXPAND, CONTRACT, FORMED, ORDERED = 0, 1, 2, 3
LEVEL = 0.5  # x d_uav: targets this near in depth along the way in are level (a row of a
# grid seen at a slant, or with rounding in its way's direction: 1e-9 made a door's rows
# out of order)
AHEAD = 0.25  # x d_uav: how far ahead along the way in a UAV with a deeper target must be
# of the two of a tight link across its way, for the cluster to fill in order
LINE_UP_TO = 16  # points: larger clusters that do not fit scaled are not lined up
FLY_IN_UP_TO = 256  # UAVs: larger clusters are not checked for flying straight in
FLY_IN_SPREAD = 0.8  # a cluster flies straight in only when its shortest way is at least
# this share of its longest: a block coming in as a block. A column strung out of a
# corridor (s-corridor-2: ways of 12 m and less) tracked its common schedule badly, one
# UAV 0.45 m behind its point for tens of steps: 271 steps against 251 expanded
SHEARS = 25  # shears tried per axis when lining a cluster up
GAP_TOLERANCE = 1e-9  # m: a gap this close to the tight gap is that gap (a rotated grid
# at exactly 2 d_uav has gaps of 2 d_uav − 1e-15 by rounding: not tight)


MARGIN_3D = 0.5  # m, MARGIN in 3D: a lattice of 2 d_uav (3d-city's block) encloses its
# centre behind its face centres (the way in is a diagonal through a face that the 3D
# step's straight-line aim never finds): 2 of 5 runs timed out with that centre empty


def tight_gap(d_uav: float, dimension: int = 2) -> float:
    """The smallest target gap (m) that needs no filling: room to pass between two (in 3D
    with MARGIN_3D on top)."""
    return 2.0 * d_uav + (MARGIN if dimension == 2 else MARGIN_3D)


@dataclass(frozen=True)
class _Cluster:
    members: np.ndarray  # (k,) int, the UAVs whose targets form the cluster
    expanded: np.ndarray  # (k, 2) float, m, the points the cluster expands to
    weight: float = 1.0  # how far out the points are now: 1 expanded, 0 the real targets
    phase: int = EXPAND
    best: float = np.inf  # m, the least summed distance (EXPAND) or lag (CONTRACT) so far
    since: int = 0  # steps since `best` improved
    rate: float = RATE  # of s_max τ: how far the farthest point moves a step of contraction


@dataclass(frozen=True, eq=False)
class FillState:
    """What one step of the filling hands to the next (`Filling.step`)."""

    targets: np.ndarray | None = None  # (N, 2) float, m, the real targets of the clusters
    clusters: tuple[_Cluster, ...] = ()  # the expanded clusters, each in its phase
    # the tight clusters not expanded yet: members (k,) int, or (members, search) for one
    # whose search a deadline cut short (a generator, resumed where it stopped)
    pending: tuple[Any, ...] = ()

    def is_current(self, targets: np.ndarray) -> bool:
        """Whether `Filling.step` for these real targets (N, D) m only advances the
        clusters it has (and expands those still pending), rather than finding them afresh
        (a new target set)."""
        return (self.targets is not None and self.targets.shape == targets.shape
                and np.array_equal(self.targets, targets))


class Filling:
    """The expand-then-contract strategy (module docstring); its per-run state is the
    `FillState` each step takes and returns."""

    def step(self, problem: StepProblem, state: FillState, deadline: Deadline | None = None,
             shift: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray | None, FillState]:
        """The step's targets, which UAVs fly in formation, and the state for the next.

        Returns targets (N, 2) float, m (the problem's own for UAVs in no tight cluster; the
        problem's own array itself when no point is moved) and formation (N,) bool: the UAVs
        to guide by the straight distance to those targets (None when there are none).
        deadline: clusters are expanded while it has not passed, the rest on later steps
        (their UAVs fly to their real targets meanwhile); None: all now. shift: (D,) m, a
        step posed in a drifting frame (3D): its targets are the world's less shift. The
        state is kept on the world's targets, so a new estimate of the drift is not a new
        target set (the expanded points are those found in the frame of the step that
        found them, within that step's shift of the world's).
        """
        offset = np.zeros(problem.targets.shape[1]) if shift is None else np.asarray(shift)
        real = problem.targets + offset  # the world's targets
        if not state.is_current(real):
            state = _swapped_in_order(state, real) or FillState(
                real.copy(), (), tuple(tight_clusters(problem)))
        if state.pending:
            grown = list(state.clusters)
            pending = _expand_pending(problem, list(state.pending), grown, deadline)
            state = replace(state, clusters=tuple(grown), pending=tuple(pending))
        if not state.clusters:
            return problem.targets, None, state
        targets = real.copy()
        formation = np.zeros(len(real), dtype=bool)
        reach = float(problem.speed_levels.max()) * problem.tau
        advanced = []
        for c in state.clusters:
            m = c.members
            if c.phase in (EXPAND, ORDERED) and flies_in(problem, m):
                c = replace(c, expanded=problem.positions[m].copy(), weight=1.0, rate=1.0,
                            phase=CONTRACT, best=np.inf, since=0)
            if c.phase == ORDERED:
                left = np.linalg.norm(real[m] - problem.positions[m], axis=1)
                if left.max() <= ARRIVED:  # on its targets: no progress to wait for
                    advanced.append(replace(c, since=0))
                    continue
                stalled, c = _stalled(c, float(left.sum()), PROGRESS, PATIENCE)
                if not stalled:  # the real targets, guided by the field
                    advanced.append(c)
                    continue
                c = replace(c, phase=EXPAND, best=np.inf, since=0)
            way = c.expanded - real[m]
            gap = np.linalg.norm(real[m] + c.weight * way - problem.positions[m], axis=1)
            if c.phase == EXPAND:
                done = bool(gap.max() <= ARRIVED)
                if not done:
                    done, c = _stalled(c, float(gap.sum()), PROGRESS, PATIENCE)
                if done:
                    c = replace(c, phase=CONTRACT, best=np.inf, since=0)
            elif c.phase == CONTRACT:
                lag = float(gap.max())
                done = lag <= LAG
                if not done:
                    done, c = _stalled(c, lag, 0.01, HOLD)
                if done:
                    far = float(np.linalg.norm(way, axis=1).max())
                    weight = max(0.0, c.weight - c.rate * reach / max(far, 1e-9))
                    c = replace(c, weight=weight, best=np.inf, since=0,
                                phase=FORMED if weight == 0.0 else c.phase)
            advanced.append(c)
            targets[m] = real[m] + c.weight * way
            formation[m] = (c.phase != EXPAND) & in_sight(problem, m, targets[m] - offset)
        state = replace(state, clusters=tuple(advanced))
        moved = any(c.weight > 0.0 and c.phase != ORDERED for c in state.clusters)
        return (targets - offset if moved else problem.targets), (
            formation if formation.any() else None), state


def flies_in(problem: StepProblem, members: np.ndarray) -> bool:
    """Whether the cluster `members` can fly straight in from where it is.

    Over the synchronised straight lines from their positions to their real targets: every
    pair among its UAVs and the other UAVs whose way may come near theirs (bounding boxes)
    keeps d_uav + δ/2 apart, every line keeps off the static obstacles' clearance
    (`in_sight`) and off every moving obstacle's (each held at its velocity), and the ways
    are about as long as each other (`FLY_IN_SPREAD`: a block coming in as a block). Then
    the cluster contracts from its positions, all in the same proportion, the farthest at
    top speed (rate 1): the relative position of every pair moves on one straight segment,
    so no UAV has to pass between two settled neighbours and nothing needs expanding (a
    3 x 3 block flown to its 2.5 m grid took 131 steps expanded, against a makespan bound
    of 110). Clusters of more than FLY_IN_UP_TO UAVs (the check costs a k-d tree per metre
    of the longest way, every step), mixed swarms (one rate cannot suit every UAV's speed),
    climbs steeper than the vertical speed limit and 3D buildings (`in_sight` sees spheres
    only) keep the expansion."""
    if (len(members) > FLY_IN_UP_TO or problem.speed_table is not None
            or problem.uav_radii is not None
            or (problem.cylinder_centers is not None and len(problem.cylinder_centers))):
        return False
    start, end = problem.positions[members], problem.targets[members]
    move = end - start
    ways = np.linalg.norm(move, axis=1)
    longest = float(ways.max())
    if longest <= ARRIVED or float(ways.min()) < FLY_IN_SPREAD * longest:
        return False
    if problem.max_vertical_speed is not None:  # a 3D problem's only (`StepProblem.build`)
        climb = float(np.abs(move[:, 2]).max()) / longest  # vertical share of the top speed
        if climb * float(problem.speed_levels.max()) > float(np.min(problem.max_vertical_speed)):
            return False
    keep = problem.d_uav + 0.5 * problem.delta
    # The UAVs of other clusters or none whose way may come near the cluster's are checked
    # on their own straight lines with it: two blocks swapping ends head-on through
    # `corridor` each flew in as if alone, and jammed (399 steps against 218 expanded).
    low = np.minimum(start, end).min(axis=0) - keep
    high = np.maximum(start, end).max(axis=0) + keep
    others = np.ones(len(problem.positions), dtype=bool)
    others[members] = False
    box_low = np.minimum(problem.positions, problem.targets)
    box_high = np.maximum(problem.positions, problem.targets)
    others &= np.all((box_high >= low) & (box_low <= high), axis=1)
    near = np.concatenate([members, np.flatnonzero(others)])
    if np.any(synchronised_separations(problem.positions[near], problem.targets[near], keep)
              < keep):
        return False
    # Each moving obstacle, held at its velocity, must keep off the lines flown on the
    # common schedule (the farthest at top speed): the crowd family's discs, timed to
    # cross the block's way, jammed the schedule (crowd-0 252 steps, 168 expanded).
    moving = np.any(problem.obstacle_velocities != 0.0, axis=1)
    if moving.any():
        duration = longest / float(problem.speed_levels.max())  # s
        rel = start[:, None, :] - problem.obstacle_centers[moving][None, :, :]
        shift = move[:, None, :] - duration * problem.obstacle_velocities[moving][None, :, :]
        need = (problem.obstacle_radii + problem.obstacle_clearance)[moving] + 0.5 * problem.delta
        if np.any(min_distance_over_step(rel, shift) < need[None, :]):
            return False
    return bool(in_sight(problem, members, end).all())


def in_order(problem: StepProblem, members: np.ndarray) -> bool:
    """Whether the cluster `members` fills in order from where its UAVs are.

    A UAV is shut out of its target only by two settled neighbours closer than the tight
    gap across its way. So, along u (the unit way from the UAVs' centroid to the
    targets'), no UAV i may be behind both UAVs j and k (by less than `AHEAD` d_uav) of a
    tight link whose targets are shallower than i's (by more than LEVEL d_uav) and whose
    segment i's straight way crosses: the deeper targets are then taken first, as by a
    block translated through a corridor or a door. 2D, 2 to FLY_IN_UP_TO UAVs; a cluster
    whose UAVs are already about their targets (centroids within the tight gap) has no way
    in. Not among moving obstacles: the queue's UAVs meet the discs one by one, strung
    out, and the way out after the step (`eospp.problem.way_out`) leaves the other UAVs
    out (filled in order, crowd-14 kept 0.680 m of d_obs = 1 m; expanded, 1.0 m)."""
    if problem.dimension != 2 or len(members) > FLY_IN_UP_TO or np.any(
            problem.obstacle_velocities != 0.0):
        return False
    return _in_order(problem.positions[members], problem.targets[members], problem.d_uav)


def keeps_order(state: FillState, positions: np.ndarray, targets: np.ndarray,
                d_uav: float) -> bool:
    """Whether the assignment `targets` (N, 2) m keeps every cluster that fills in order
    (`in_order`) in order from `positions` (N, 2) m: a swap among a cluster's own points
    that hands a UAV in the queue a deeper target than the two ahead of it would make the
    cluster expand late (funnel-1: in order to step 114, then expanded, 161 steps against
    154 expanded from the start) or, kept in order, deadlock it (doorway-1, 231). A
    cluster whose centroids have met (`_way_in`: its UAVs about their targets) has no order
    left to keep: any swap among its points passes (two UAVs each near the other's target
    pass each other only so)."""
    if state.targets is None or state.targets.shape != targets.shape or targets.shape[1] != 2:
        return True
    for c in state.clusters:
        m = c.members
        if c.phase == ORDERED and not np.array_equal(state.targets[m], targets[m]) and (
                same_points(state.targets[m], targets[m])
                and _way_in(positions[m], targets[m], d_uav)
                and not _in_order(positions[m], targets[m], d_uav)):
            return False
    return True


def _swapped_in_order(state: FillState, real: np.ndarray) -> FillState | None:
    """The state for the real targets (N, 2) m when they differ from its own only by swaps
    among the points of clusters filling in order; None otherwise. Found afresh from UAVs
    about their targets, such a cluster has no way in (`in_order`) and expands: a swap
    that frees the last two UAVs of doorway seed 2 then sends the 23 settled ones out and
    back (176 steps, against 132 kept in order). The count of steps without progress goes
    on (a swap that helps makes progress): counted afresh, a swap in zigzag-2's queue under
    its last wall puts its expansion off by 100 steps (625 steps, against 406). The
    expanded points are swapped with their targets: kept by member, the cluster expanded
    later with two pairs' points crossed, and contracting, they had to pass each other
    (zigzag-2 in the wind: 612 steps, 182 of them waiting on the lag, against 417)."""
    if state.targets is None or state.targets.shape != real.shape:
        return None
    changed = np.any(state.targets != real, axis=1)  # (N,) bool
    covered = np.zeros(len(real), dtype=bool)
    clusters = []
    for c in state.clusters:
        m = c.members
        if changed[m].any():
            if c.phase != ORDERED or not same_points(state.targets[m], real[m]):
                return None
            covered[m] = True
            # each UAV's expanded point is the one made for the target it holds now
            before = np.lexsort(state.targets[m].T[::-1])
            now = np.lexsort(real[m].T[::-1])
            held = np.empty(len(m), dtype=np.intp)
            held[now] = before
            c = replace(c, expanded=c.expanded[held])
        clusters.append(c)
    if not np.all(covered[changed]):
        return None
    return replace(state, targets=real.copy(), clusters=tuple(clusters))


def stuck(state: FillState, positions: np.ndarray, d_uav: float) -> np.ndarray | None:
    """(N,) bool: the UAVs of the clusters filling in order that have made no progress for
    `STUCK` steps with no way in left (`_way_in`: centroids within the tight gap), which
    the assign stage lets swap again though they swapped before (`Assign.step`'s
    released); None when there are none (or the state is for other UAVs). positions:
    (N, 2) m. A queue stuck in flight is left to the patience: released under zigzag-2's
    last wall, a 4-cycle of swaps makes it 595 steps against 406.

    Late in the filling, two UAVs can come in each near the other's target, in the pocket
    of settled neighbours, where neither can pass the other; when one of them swapped
    earlier it keeps its target, and without the release the two hold until `PATIENCE`
    runs out and the cluster expands (doorway seed 2: 248 steps against 132)."""
    if state.targets is None or state.targets.shape != positions.shape:
        return None
    out = np.zeros(len(positions), dtype=bool)
    for c in state.clusters:
        m = c.members
        if c.phase == ORDERED and c.since >= STUCK and not _way_in(
                positions[m], state.targets[m], d_uav):
            out[m] = True
    return out if out.any() else None


def same_points(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether point sets a and b (k, D) m hold the same points in some order."""
    return a.shape == b.shape and np.array_equal(a[np.lexsort(a.T[::-1])],
                                                 b[np.lexsort(b.T[::-1])])


def _way_in(p: np.ndarray, t: np.ndarray, d_uav: float) -> bool:
    """Whether UAVs at p (k, 2) m still have a way into their targets t (k, 2) m: the
    centroids more than the tight gap apart (else no order can be read off)."""
    return float(np.hypot(*(t.mean(axis=0) - p.mean(axis=0)))) > tight_gap(d_uav)


def _in_order(p: np.ndarray, t: np.ndarray, d_uav: float) -> bool:
    """`in_order` for UAVs at p (k, 2) m with targets t (k, 2) m."""
    if not _way_in(p, t, d_uav):
        return False
    way = t.mean(axis=0) - p.mean(axis=0)
    reach = float(np.hypot(*way))
    gap = tight_gap(d_uav)
    u = way / reach
    ahead, depth = p @ u, t @ u  # (k,) m along u
    links = cKDTree(t).query_pairs(gap - GAP_TOLERANCE, output_type="ndarray")  # (E, 2)
    if not len(links):
        return True
    j, k = links[:, 0], links[:, 1]
    level = LEVEL * d_uav
    shallower = np.maximum(depth[j], depth[k])[None, :] < depth[:, None] - level  # (k, E)
    behind = ahead[:, None] < np.minimum(ahead[j], ahead[k])[None, :] + AHEAD * d_uav
    crosses = _crossing(p, t, t[j], t[k])  # (k, E): i's way across the link j-k
    return not np.any(shallower & behind & crosses)


def _crossing(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(K, E) bool: whether segment a_i b_i crosses segment c_e d_e (a, b: (K, 2) m; c, d:
    (E, 2) m); touching counts."""
    def side(p, q, r):  # the sign of (q − p) × (r − p)
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))
    a, b = a[:, None, :], b[:, None, :]
    c, d = c[None, :, :], d[None, :, :]
    return (side(a, b, c) * side(a, b, d) <= 0) & (side(c, d, a) * side(c, d, b) <= 0)


def in_sight(problem: StepProblem, members: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k,) bool: the UAVs `members` whose straight way to `points` (k, D) m keeps off every
    static obstacle's clearance (plus δ/2, the field's inflation): those the straight
    distance guides as well as the field. A cluster that contracts on `PATIENCE` may still
    be behind a wall, where the straight distance has a local minimum."""
    static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
    if not static.any():
        return np.ones(len(members), dtype=bool)
    need = (problem.obstacle_radii + problem.obstacle_clearance + 0.5 * problem.delta)[static]
    gap = _segment_distance(problem.positions[members], points,
                            problem.obstacle_centers[static])
    return np.all(gap >= need[None, :], axis=1)


def _stalled(c: _Cluster, value: float, progress: float, patience: int
             ) -> tuple[bool, _Cluster]:
    """Count a step of no progress on `value` (progress: the least drop that counts):
    whether `patience` such steps are reached, and the cluster with its count."""
    if value < c.best - progress:
        return False, replace(c, best=value, since=0)
    c = replace(c, since=c.since + 1)
    return c.since >= patience, c


def clusters(problem: StepProblem, deadline: Deadline | None = None) -> list[_Cluster]:
    """The tight clusters of the problem's targets, each with the points it expands to
    (clusters that cannot be expanded to a useful gap are left out, and so are clusters
    whose UAVs all hold their targets already, within ARRIVED: a formation flown in has
    nothing to expand for). deadline: only the clusters expanded before it passes."""
    out: list[_Cluster] = []
    _expand_pending(problem, tight_clusters(problem), out, deadline)
    return out


def tight_clusters(problem: StepProblem) -> list[np.ndarray]:
    """(k,) int each: the UAVs whose targets form a cluster linked by gaps below the tight
    gap (less GAP_TOLERANCE), of two or more, not all already held (within ARRIVED)."""
    held = np.linalg.norm(problem.positions - problem.targets, axis=1) <= ARRIVED
    return [m for m in tight_clusters_of(problem.targets, problem.d_uav)
            if not held[m].all()]


def tight_clusters_of(targets: np.ndarray, d_uav: float) -> list[np.ndarray]:
    """(k,) int each: the points of `targets` (T, D) m that form a cluster linked by gaps
    below the tight gap (less GAP_TOLERANCE), of two or more. Pairs from a k-d tree:
    O(T log T), never the T² distance matrix."""
    t = targets
    if len(t) < 2:
        return []
    tight = tight_gap(d_uav, t.shape[1]) - GAP_TOLERANCE
    pairs = cKDTree(t).query_pairs(tight, output_type="ndarray")
    pairs = pairs[np.linalg.norm(t[pairs[:, 0]] - t[pairs[:, 1]], axis=1) < tight]
    if not len(pairs):
        return []
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(t), len(t)))
    count, label = connected_components(graph, directed=False)
    sizes = np.bincount(label, minlength=count)
    order = np.argsort(label, kind="stable")
    groups = np.split(order, np.cumsum(sizes)[:-1])
    return [m for m in groups if len(m) >= 2]


def _expand_pending(problem: StepProblem, pending: list, out: list[_Cluster],
                    deadline: Deadline | None) -> list:
    """Expand the clusters `pending` in order into `out` (those that expand) while
    `deadline` has not passed; returns the ones left for a later step. Each entry is a
    cluster's members (k,) int, or (members, search) for one whose search the deadline
    cut short: it resumes where it stopped (`_expanded` is a generator that yields after
    each try), so a cluster too large for one step is expanded over several."""
    t = problem.targets
    for index, entry in enumerate(pending):
        if deadline is not None and deadline.passed():
            return pending[index:]
        if isinstance(entry, tuple):
            m, search = entry
        else:
            m = entry
            taken = np.vstack([np.zeros((0, t.shape[1]))] + [c.expanded for c in out])
            search = _expanded(problem, m, taken)
        try:
            while True:
                next(search)
                if deadline is not None and deadline.passed():
                    return [(m, search), *pending[index + 1:]]
        except StopIteration as done:
            if done.value is not None:
                out.append(_Cluster(m, done.value, phase=ORDERED if in_order(problem, m)
                                    else EXPAND))
    return []


def _expanded(problem: StepProblem, members: np.ndarray, taken: np.ndarray
              ) -> Generator[None, None, np.ndarray | None]:
    """Where the cluster `members` expands to: (k, 2) float, m, or None if nowhere useful,
    as the generator's return value (it yields after each try, so a caller can stop
    between tries and resume later); taken: (K, 2) float, m, the points other clusters
    expand to.

    First choice: the cluster scaled about its centroid until its least gap is the
    spread (2 (d_uav + δ/2) + ROOM), or as far towards it as `_fits` allows, provided the
    gap reaches the tight gap. Else (a cluster boxed in across, as in a corridor) the
    cluster lined up along one of its axes (`_lined_up`)."""
    real = problem.targets[members]
    spread = 2.0 * (problem.d_uav + 0.5 * problem.delta) + ROOM
    least = float(cKDTree(real).query(real, k=2)[0][:, 1].min())
    center = real.mean(axis=0)
    others = _Others(problem, members, taken)
    for scale in np.linspace(spread / least, 1.0, STEPS + 1):
        if scale * least < tight_gap(problem.d_uav, problem.dimension):
            break
        points = center + scale * (real - center)
        if _fits(problem, members, points, others):
            return points
        yield
    if len(members) > LINE_UP_TO or problem.dimension == 3:  # lining up is planar
        return None
    return (yield from _lined_up(problem, members, spread, others))


class _Others:
    """The points a cluster's expanded points keep the tight gap from: every other target
    and the points other clusters have taken, (K, D) m, looked up near the points."""

    def __init__(self, problem: StepProblem, members: np.ndarray, taken: np.ndarray):
        mine = np.zeros(len(problem.targets), dtype=bool)
        mine[members] = True
        self.points = np.vstack([problem.targets[~mine], taken])
        self.gap = tight_gap(problem.d_uav, problem.dimension)
        self._tree: cKDTree | None = None  # of `points`, built at the first try

    def too_close(self, points: np.ndarray) -> bool:
        """Whether any of `points` (k, D) m is nearer than the tight gap to one of them
        (one k-d tree a cluster, queried at every try: a tree of the points near each try
        cost O(K) a try, which made the tries of a 16,000-point target set quadratic)."""
        if not len(self.points):
            return False
        if self._tree is None:
            self._tree = cKDTree(self.points)
        gap, _ = self._tree.query(points, distance_upper_bound=2.0 * self.gap)
        return bool(gap.min() < self.gap)


def _lined_up(problem: StepProblem, members: np.ndarray, spread: float, others: _Others
              ) -> Generator[None, None, np.ndarray | None]:
    """The cluster stretched along an axis u (x, y or its principal axes) with a shear, so
    that every two points are `spread` apart along u or across it, moved along u into the
    workspace: (k, 2) float, m, or None if no axis fits (returned; a generator that yields
    after each try, as `_expanded`).

    The map is p' = a p + s q, q' = q (p along u, q across) plus a shift along u; with
    a + s Δq/Δp ≥ 1 for every pair (Δp ≠ 0), |Δp'| shrinks monotonically to |Δp| on the
    straight way back, so no pair comes closer than at the targets (module docstring)."""
    real = problem.targets[members]
    d = real - real.mean(axis=0)
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0]), vt[0], vt[-1]]
    i, j = np.triu_indices(len(d), k=1)
    best = None
    for u in axes:
        v = np.array([-u[1], u[0]])
        p, q = d @ u, d @ v
        dp, dq = p[i] - p[j], q[i] - q[j]
        apart = np.abs(dq) >= spread  # far enough across: need no room along u
        moving = np.abs(dp) > 1e-9
        across = np.abs(dq[~apart])
        across = across[across > 1e-9]
        for s in np.linspace(0.0, 2.0 * spread / across.min(), SHEARS) if len(across) else [0.0]:
            a = _least_stretch(dp, dq, s, spread, apart, moving)
            if a is None:
                continue
            along = a * p + s * q
            if best is not None and np.ptp(along) >= best[0]:
                continue
            points = yield from _shifted_in(problem, members, real.mean(axis=0)
                                            + np.outer(along, u) + np.outer(q, v), u, others)
            if points is not None:
                best = (float(np.ptp(along)), points)
    return None if best is None else best[1]


def _least_stretch(dp: np.ndarray, dq: np.ndarray, s: float, spread: float,
                   apart: np.ndarray, moving: np.ndarray) -> float | None:
    """The least a ≥ 1 with a + s Δq/Δp ≥ 1 for every moving pair and |a Δp + s Δq| ≥
    spread for every pair not `apart` (None when none: two points with Δp = 0 too close)."""
    safe = 1.0 + max(0.0, float((-s * dq[moving] / dp[moving]).max(initial=0.0)))
    need = ~apart
    if np.any(need & ~moving & (np.abs(s * dq) < spread)):
        return None
    dpn, dqn = dp[need & moving], dq[need & moving]
    candidates = np.concatenate([[safe], (spread - s * dqn) / dpn, (-spread - s * dqn) / dpn])
    for a in np.sort(candidates[candidates >= safe - 1e-12]):
        if np.all(np.abs(a * dpn + s * dqn) >= spread * (1.0 - 1e-9)):
            return float(a)
    return None


def _shifted_in(problem: StepProblem, members: np.ndarray, points: np.ndarray,
                u: np.ndarray, others: _Others) -> Generator[None, None, np.ndarray | None]:
    """`points` moved along u as little as possible so that they `_fit`; None if no shift
    (tried on a grid over the range that keeps them in the workspace) does (returned; a
    generator that yields after each try, as `_expanded`)."""
    edge = problem.d_uav
    lo, hi = problem.bounds[:, 0] + edge, problem.bounds[:, 1] - edge
    first, last = -np.inf, np.inf
    for axis in range(2):
        if abs(u[axis]) < 1e-12:
            if np.any(points[:, axis] < lo[axis]) or np.any(points[:, axis] > hi[axis]):
                return None
            continue
        a = (lo[axis] - points[:, axis]) / u[axis]
        b = (hi[axis] - points[:, axis]) / u[axis]
        if u[axis] < 0:
            a, b = b, a
        first, last = max(first, float(a.max())), min(last, float(b.min()))
    if first > last:
        return None
    shifts = np.linspace(first, last, 2 * STEPS + 1)
    for shift in [float(np.clip(0.0, first, last)), *shifts[np.argsort(np.abs(shifts))]]:
        moved = points + shift * u
        if _fits(problem, members, moved, others):
            return moved
        yield
    return None


def _fits(problem: StepProblem, members: np.ndarray, points: np.ndarray, others: _Others
          ) -> bool:
    """Expanded points (k, 2) m keep d_uav inside the workspace and, with the straight way
    back to their real points, off every static obstacle's clearance (plus δ/2), and keep
    the tight gap from the other targets and from the points other clusters have taken
    (`others`)."""
    t = problem.targets
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    edge = problem.d_uav
    if np.any(points < lo + edge) or np.any(points > hi - edge):
        return False
    static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
    need = (problem.obstacle_radii + problem.obstacle_clearance + 0.5 * problem.delta)[static]
    centers = problem.obstacle_centers[static]
    if len(centers) and np.any(_segment_distance(t[members], points, centers) < need[None, :]):
        return False
    if problem.cylinder_radii is not None and len(problem.cylinder_radii):  # 3D buildings
        assert problem.cylinder_centers is not None and problem.cylinder_z is not None
        axis = np.column_stack([problem.cylinder_centers, np.zeros(len(problem.cylinder_radii))])
        z = problem.cylinder_z
        gap = min_distance_to_cylinder(t[members][:, None, :] - axis[None, :, :],
                                       (points - t[members])[:, None, :],
                                       problem.cylinder_radii, z[:, 0], z[:, 1])
        if np.any(gap < problem.cylinder_clearance + 0.5 * problem.delta):
            return False
    return not others.too_close(points)


def _segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each segment a_i b_i to each point c_j: (K, M) float, m.
    a, b: (K, 2) float, m; c: (M, 2) float, m."""
    ab = (b - a)[:, None, :]
    ac = c[None, :, :] - a[:, None, :]
    length = np.maximum((ab * ab).sum(axis=2), 1e-12)
    u = np.clip((ac * ab).sum(axis=2) / length, 0.0, 1.0)
    return np.linalg.norm(ac - u[..., None] * ab, axis=2)
