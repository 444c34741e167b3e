"""A congestion-aware lower bound on the makespan: how many UAVs a gap can pass (a flow cut).

`makespan_lower_bound` (results/metrics.py) lets every UAV fly its own way at s_max as if
it were alone. `congestion_lower_bound` counts the UAVs that must pass one gap (or the gaps
of one wall) and how many of them the gap lets through in a given time. The argument, for
UAVs as points kept d apart (d = d_uav; a mixed swarm: the least separation of any pair)
and d_obs from every obstacle boundary, ground speed at most s (s_max, or the fastest
UAV's top speed, plus the largest recorded wind speed), 2D only:

1. **A cut.** Give every static disc its keep-out disc, radius R = r + d_obs (less
   CLEARANCE_SLACK). Two keep-out discs that overlap (|a − b| <= R_a + R_b) cover the segment
   between their centres; a keep-out disc within R of a side of the workspace covers the
   perpendicular from its centre to that side. A chain of discs from one side of the
   workspace to another, its consecutive links covered except for a few gaps, is a curve
   (centre to centre, out through the sides, closed round the outside of the workspace)
   that no UAV staying in the workspace and out of the keep-out discs crosses except
   through the gaps' usable intervals I (the part of the link outside both keep-out discs,
   of length L = |a − b| − R_a − R_b; to a side: L = e − R, e the centre's distance to it).
   Two points are on different sides of the curve when a ray from one crosses it an odd
   number of times more than from the other; every path between them meets the curve, so a
   UAV whose start and target are on different sides is at some time t_u on some I.
   Which UAVs cross: under a fixed assignment those whose start and target are on different
   sides; under any assignment at least a − b UAVs leave a side holding a starts and b
   targets, in each direction.
2. **Capacity of a window.** Take any window of Δ = 2ρ / s seconds (0 < ρ < d / 2, ρ <= every
   R at a gap end). A UAV on I at a time in the window is, at the window's middle, within ρ
   of I (it moves at most s Δ / 2) and outside the keep-out discs: in the rectangle of height
   2ρ along I and width W(ρ) = |a − b| − √(R_a² − ρ²) − √(R_b² − ρ²) (a side end adds no
   term: beyond it is outside the workspace). Any two of them are d apart and differ by at
   most 2ρ across I, so by at least √(d² − 4ρ²) along it: at most
   k(ρ) = Σ over the cut's gaps of ⌊W(ρ) / √(d² − 4ρ²)⌋ + 1 UAVs touch the cut's gaps in
   any window of Δ.
3. **Many windows.** Sort the touch times; the (jk + 1)-th is more than j Δ after the first,
   so n touches span at least (⌈n / k⌉ − 1) Δ. A crosser cannot touch I before
   e_u = dist(start_u, I) / s, and needs l_u = (dist(I, target_u) − arrival tolerance) / s
   after it. Take any x and y and the n crossers with e_u >= x and l_u >= y: the first of
   them touches at x or later, the last at least (⌈n / k⌉ − 1) Δ later, and then still needs
   y: T >= x + (⌈n / k⌉ − 1) Δ + y. Under a fixed assignment n is counted; under any other,
   take any m1 crossers of the a − b forced out of one side (and m2 of the other): their
   e, sorted, are at least the m1 smallest of that side's starts', their l at least the m1
   smallest of the other side's targets' (distinct targets), so with m = m1 + m2 and those
   m smallest values, n >= #(e >= x) + #(l >= y) − m. The bound is the largest such T
   over the cuts found, the thresholds x, y and a grid of ρ, in whole steps of τ.

It holds for every run whose executed motion keeps the hard constraints (separation and
clearance on the swept motion, the workspace); a run with safety or workspace violations
may beat it. Cuts are searched, not enumerated: a chain is found between each pair of
sides by the least total usable width (Dijkstra over keep-out overlaps and gaps up to
MAX_GAP m), and again without the discs of the chains found, up to MAX_CUTS times. Fewer cuts
found only weakens the bound. Discs that hold a start or target point inside their keep-out
are left out of every chain, and a cut with such a point on a gap is skipped.

Not covered: 3D (two UAVs can pass a gap one above the other, so the planar count does not
hold; 3D, moving obstacles and show sequences get 0, no cut), and the dynamics' acceleration
limit (ignored: it only slows a UAV, so the bound stays valid, weaker).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from eospp.world.record import RunResult

CLEARANCE_SLACK = 1.0e-6  # m, taken off every keep-out radius (as `makespan_way`)
MAX_GAP = 10.0  # m, the widest usable gap a searched chain may pass
MAX_CUTS = 6  # chains searched between each pair of sides
MAX_THRESHOLDS = 128  # distances from start (and to target) tried in the count
RHO_GRID = 48  # half-widths ρ of the window tried, evenly in (0, ρ_max)
ON_CUT = 1.0e-9  # m, a start or target point this close to a gap makes its cut unusable
_OUTSIDE = 1.0  # m, how far outside the workspace a cut's ends are taken
_BLOCKED = 1.0e-12  # the weight of a covered link in the search (0 is no edge to scipy)


@dataclass(frozen=True)
class Gap:
    """A usable interval of a cut: the link from `a` (keep-out radius `ra`) to `b` (radius
    `rb`, 0 for the foot on a side of the workspace); a, b: (2,) float, m."""

    a: np.ndarray
    b: np.ndarray
    ra: float  # m
    rb: float  # m

    @property
    def width(self) -> float:
        """m, L: the usable width, the length of the link outside both keep-out discs."""
        return float(np.linalg.norm(self.b - self.a)) - self.ra - self.rb

    def interval(self) -> tuple[np.ndarray, np.ndarray]:
        """The ends of I, (2,) float m each."""
        u = (self.b - self.a) / np.linalg.norm(self.b - self.a)
        return self.a + self.ra * u, self.b - self.rb * u

    def lanes(self, rho: float, d: float) -> int:
        """At most this many points d apart fit within ρ of I outside the keep-out discs."""
        span = float(np.linalg.norm(self.b - self.a)) - math.sqrt(self.ra ** 2 - rho ** 2)
        if self.rb > 0.0:
            span -= math.sqrt(self.rb ** 2 - rho ** 2)
        return math.floor(span / math.sqrt(d * d - 4.0 * rho * rho) + 1e-12) + 1

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) float, m: each of points (P, 2) m to the nearest point of I."""
        p, q = self.interval()
        seg = q - p
        t = np.clip(((points - p) @ seg) / float(seg @ seg), 0.0, 1.0)
        return np.linalg.norm(points - (p + t[:, None] * seg), axis=1)


@dataclass(frozen=True)
class Cut:
    """A closed curve every path between its two sides meets only at its gaps: `polygon`
    (P, 2) float m, the chain's centres, its ends outside the workspace and the way round
    the outside; `gaps`, the usable intervals."""

    polygon: np.ndarray
    gaps: tuple[Gap, ...]

    def side(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: which side of the curve each of points (P, 2) m is on (even-odd)."""
        a, b = self.polygon, np.roll(self.polygon, -1, axis=0)
        x, y = points[:, 0:1], points[:, 1:2]
        straddle = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            cross_x = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        return (np.sum(straddle & (x < cross_x), axis=1) % 2).astype(bool)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) float, m: each point to the nearest gap."""
        return np.min([g.distance(points) for g in self.gaps], axis=0)


@dataclass(frozen=True)
class CutBound:
    """What one cut gives: `steps`, the bound; `crossers`, UAVs that must pass it; the
    gaps' usable `widths` (m); `lanes` k and `window` Δ (s) of the best ρ."""

    steps: int
    crossers: int
    widths: tuple[float, ...]
    lanes: int
    window: float  # s


def find_cuts(centers: np.ndarray, keep: np.ndarray, bounds: np.ndarray) -> list[Cut]:
    """Cuts through discs of keep-out radii keep (M,) m at centers (M, 2) m in the workspace
    bounds (2, 2) m: up to MAX_CUTS chains between each pair of sides, each the least in
    total usable width without the discs of the ones before."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    m = len(keep)
    if m == 0:
        return []
    # links between discs: covered (weight ~0) or a gap (weight its width)
    reach = 2.0 * float(keep.max()) + MAX_GAP
    pairs = cKDTree(centers).query_pairs(reach, output_type="ndarray").reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(centers[i] - centers[j], axis=1) - keep[i] - keep[j]
    ok = gap <= MAX_GAP
    i, j, gap = i[ok], j[ok], gap[ok]
    # links to the 4 sides (x low, x high, y low, y high): node m + s
    offsets = np.column_stack([centers[:, 0] - bounds[0, 0], bounds[0, 1] - centers[:, 0],
                               centers[:, 1] - bounds[1, 0], bounds[1, 1] - centers[:, 1]])
    side_gap = offsets - keep[:, None]  # (M, 4)
    cuts: list[Cut] = []
    for s, t in ((0, 1), (2, 3), (0, 2), (0, 3), (1, 2), (1, 3)):
        ends = [np.flatnonzero(side_gap[:, side] <= MAX_GAP) for side in (s, t)]
        rows = np.concatenate([i, *ends])
        cols = np.concatenate([j, np.full(len(ends[0]), m), np.full(len(ends[1]), m + 1)])
        weights = np.maximum(np.concatenate([gap, side_gap[ends[0], s], side_gap[ends[1], t]]),
                             _BLOCKED)
        keep_link = np.ones(len(rows), dtype=bool)
        for _ in range(MAX_CUTS):
            graph = coo_matrix((weights[keep_link], (rows[keep_link], cols[keep_link])),
                               shape=(m + 2, m + 2)).tocsr()
            dist, pred = dijkstra(graph, directed=False, indices=m, return_predecessors=True)
            if not math.isfinite(dist[m + 1]):
                break
            path = [m + 1]
            while path[-1] != m:
                path.append(int(pred[path[-1]]))
            discs = path[-2:0:-1]  # from side s to side t
            cut = _cut(discs, s, t, centers, keep, bounds, offsets)
            if not cut.gaps:  # the sides are walled off from each other: no way through
                break
            cuts.append(cut)
            used = np.asarray(discs)
            keep_link &= ~(np.isin(rows, used) | np.isin(cols, used))
    return cuts


def _cut(discs: list[int], s: int, t: int, centers: np.ndarray, keep: np.ndarray,
         bounds: np.ndarray, offsets: np.ndarray) -> Cut:
    gaps = []
    first, last = discs[0], discs[-1]
    for side, disc in ((s, first), (t, last)):
        if offsets[disc, side] > keep[disc]:
            gaps.append(Gap(centers[disc], _foot(centers[disc], side, bounds, 0.0),
                            float(keep[disc]), 0.0))
    for a, b in itertools.pairwise(discs):
        if np.linalg.norm(centers[a] - centers[b]) > keep[a] + keep[b]:
            gaps.append(Gap(centers[a], centers[b], float(keep[a]), float(keep[b])))
    box = bounds + np.array([[-2.0, 2.0], [-2.0, 2.0]]) * _OUTSIDE
    corners = {0: (box[0, 0], box[1, 0]), 2: (box[0, 1], box[1, 0]),  # after left, bottom
               1: (box[0, 1], box[1, 1]), 3: (box[0, 0], box[1, 1])}  # after right, top
    around = [0, 2, 1, 3]  # the sides counter-clockwise: left, bottom, right, top
    k = around.index(t)
    ring = []
    while around[k] != s:
        ring.append(corners[around[k]])
        k = (k + 1) % 4
    points = [_foot(centers[first], s, box, 0.0), _foot(centers[first], s, bounds, _OUTSIDE),
              *centers[discs], _foot(centers[last], t, bounds, _OUTSIDE),
              _foot(centers[last], t, box, 0.0), *ring]
    return Cut(np.asarray(points, dtype=float), tuple(gaps))


def _foot(c: np.ndarray, side: int, bounds: np.ndarray, out: float) -> np.ndarray:
    """The foot of the perpendicular from c on a side of bounds, moved `out` m outside."""
    p = np.array(c, dtype=float)
    axis, high = divmod(side, 2)
    p[axis] = bounds[axis, high] + (out if high else -out)
    return p


def cut_bound(cut: Cut, starts: np.ndarray, targets: np.ndarray, goal: np.ndarray | None,
              d: float, speed: float, tau: float, tolerance: float) -> CutBound | None:
    """The bound one cut gives (module docstring, 2-3), or None when no UAV must cross it or
    a start or target point lies on a gap. starts (N, 2) m, the flying UAVs'; targets (K, 2)
    m; goal (N,) int, each UAV's target under a fixed assignment (None: any); d m, the
    least separation; speed m/s, the most ground speed; tau s; tolerance m, of arrival."""
    if min(float(cut.distance(starts).min()), float(cut.distance(targets).min())) < ON_CUT:
        return None
    s_side, t_side = cut.side(starts), cut.side(targets)
    e_all = cut.distance(starts) / speed  # s
    l_all = np.maximum(cut.distance(targets) - tolerance, 0.0) / speed  # s
    if goal is not None:
        cross = s_side != t_side[goal]
        e, lead = e_all[cross], l_all[goal[cross]]
        paired = True
    else:
        e_parts, l_parts = [], []
        for side in (False, True):
            must = int(np.sum(s_side == side)) - int(np.sum(t_side == side))
            if must > 0:
                e_parts.append(np.sort(e_all[s_side == side])[:must])
                l_parts.append(np.sort(l_all[t_side != side])[:must])
        e = np.concatenate(e_parts) if e_parts else np.zeros(0)
        lead = np.concatenate(l_parts) if l_parts else np.zeros(0)
        paired = False
    m = len(e)
    if m == 0:
        return None
    ends = [g.ra for g in cut.gaps] + [g.rb for g in cut.gaps if g.rb > 0.0]
    rho_max = min(d / 2.0, *ends)
    xs, ys, n = _counts(e, lead, paired)
    ahead = xs[:, None] + ys[None, :]  # s
    best = (-1, 0, 0.0)
    for rho in rho_max * np.arange(1, RHO_GRID + 1) / (RHO_GRID + 1):
        k = sum(g.lanes(float(rho), d) for g in cut.gaps)
        window = 2.0 * float(rho) / speed
        spread = np.where(n >= 1, (np.ceil(n / k) - 1.0) * window, -np.inf)
        seconds = float(np.max(ahead + spread))  # x + (⌈n / k⌉ − 1) Δ + y
        steps = math.ceil(seconds / tau - 1e-9)
        if steps > best[0]:
            best = (steps, k, window)
    return CutBound(steps=best[0], crossers=m, widths=tuple(g.width for g in cut.gaps),
                    lanes=best[1], window=best[2])


def _counts(e: np.ndarray, lead: np.ndarray, paired: bool
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thresholds x (X,) s of e, y (Y,) s of lead and n (X, Y): at least this many crossers
    have e >= x and lead >= y (module docstring, 3); e, lead (m,) s; paired: lead[u] is
    crosser u's own (n counted), else n = #(e >= x) + #(lead >= y) − m."""
    m = len(e)
    xs, ys = _thresholds(e), _thresholds(lead)
    if paired:
        n = ((e[:, None] >= xs[None, :]).T.astype(float)
             @ (lead[:, None] >= ys[None, :]).astype(float))
    else:
        at_least_x = m - np.searchsorted(np.sort(e), xs, side="left")
        at_least_y = m - np.searchsorted(np.sort(lead), ys, side="left")
        n = (at_least_x[:, None] + at_least_y[None, :] - m).astype(float)
    return xs, ys, n


def _thresholds(values: np.ndarray) -> np.ndarray:
    """The distinct values, at most MAX_THRESHOLDS of them (evenly by rank, the least kept:
    each threshold gives a valid bound, fewer only a weaker one)."""
    distinct = np.unique(values)
    if len(distinct) > MAX_THRESHOLDS:
        distinct = distinct[np.linspace(0, len(distinct) - 1, MAX_THRESHOLDS).astype(int)]
    return distinct


def congestion_lower_bound(result: RunResult) -> int:
    """Steps no run keeping the hard constraints can beat because its UAVs must share the
    gaps of a cut (module docstring), cross a moving obstacle's way where and when it
    leaves it free (`eospp.results.moving_cut`), or, under a fixed assignment, fit across a
    thin strip at one instant (`eospp.results.snapshot`), the largest; 0 where none
    applies, and in 3D, for show sequences and for records of no step."""
    from eospp.results.moving_cut import constant_velocities, moving_cut_bound
    from eospp.results.snapshot import snapshot_bound

    n = result.positions.shape[1]
    sequence = result.leg is not None and len(result.target_points) > n
    if result.dimension != 2 or result.steps == 0 or sequence:
        return 0
    flying = result.active[-1]
    starts = result.positions[0][flying]
    if len(starts) == 0:
        return 0
    targets = result.target_points
    velocities, steady = constant_velocities(result.obstacle_centers, result.tau)
    origin = result.obstacle_centers[0]  # (M, 2) m
    keep_all = result.obstacle_radii + result.d_obs - CLEARANCE_SLACK  # (M,) m
    static = steady & ~np.any(velocities, axis=1)
    points = np.vstack([starts, targets])
    # left out: a static disc with a start or target inside its keep-out, a moving one with
    # a start inside it at t = 0, and a disc whose recorded velocity changes
    use = steady.copy()
    if len(keep_all):
        from scipy.spatial import cKDTree

        near_any = cKDTree(points).query(origin)[0]  # (M,) m
        near_start = cKDTree(starts).query(origin)[0]
        use &= np.where(static, near_any >= keep_all, near_start >= keep_all)
    centers, keep = origin[use & static], keep_all[use & static]
    goal = None
    if result.assignment_rule not in ("auto", "hungarian") and flying.all():
        goal = result.assignment[0]
    d, top = result.d_uav, result.s_max
    if result.uav_radii is not None:  # a mixed swarm: its closest pair, its fastest UAV
        from eospp.observation import required_separation

        two = np.sort(result.uav_radii[flying])[:2]
        d = float(required_separation(two[0], two[-1]))
        if result.top_speeds is not None:
            top = float(result.top_speeds[flying].max())
    speed = top + float(np.linalg.norm(result.wind, axis=1).max(initial=0.0))
    box = np.asarray(result.bounds, dtype=float)
    found = [cut_bound(c, starts, targets, goal, d, speed, result.tau,
                       result.arrival_tolerance)
             for c in find_cuts(centers, keep, box)]
    flow = max((b.steps for b in found if b is not None), default=0)
    if result.plant != "kinematic":  # a physics plant's flown speed may pass its set-point's
        return flow
    sweep = moving_cut_bound(starts, targets, goal, origin[use], velocities[use],
                             keep_all[use], box, speed, result.tau, result.arrival_tolerance)
    snap = 0
    if goal is not None:  # the snapshot counts the static discs only (others: more room)
        snap = snapshot_bound(starts, targets[goal], d, speed, result.tau,
                              result.arrival_tolerance, centers, keep, box)
    return max(flow, sweep, snap)
