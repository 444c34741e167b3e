"""Global guidance: the cost-to-go (geodesic distance) to each target around static discs.

The step fitness measures how far each UAV still is from its target. Measured as a straight
line, a disc between the two is a local minimum: the UAV stops in front of it.
`GuidanceField` replaces that distance by the length of the shortest path around the
obstacles known so far, which has no local minimum but the target.

Design (the options weighed)
-------------------------------------------------------
Exact shortest paths in the plane minus a set of discs, restricted to the workspace box,
are made of straight segments tangent to the circles and arcs along them (the classic
tangent graph, as in RVO2's Roadmap example but with the circles themselves instead of a
polygon roadmap). So:

- **Shared by every target (built once per obstacle set)**: the free arcs of each inflated
  circle (the parts not inside another disc nor outside the box), the bitangent segments
  between circles whose ends lie on free arcs and that cross no other disc, and the graph
  whose nodes are the bitangent ends and whose edges are those segments plus the arcs
  between consecutive nodes of one free arc. Overlapping discs ("a wall of discs") need no
  special case: a tangent that crosses a neighbour is not visible and an arc inside a
  neighbour is not free. O(M^3) work, M = number of discs, compiled: 0.55 ms for
  narrow-gap's 28 discs (1.8 ms as numpy and Python loops; the kernels keep their
  arithmetic, so the graph is bit for bit theirs). A field built `like=` another on the
  same obstacles takes its graph over, and the distances of the targets they share.
- **Per target**: the target's own tangents to each circle ("seeds") and one Dijkstra over
  the shared graph, giving the distance from every node to that target; O(G log G) for G
  nodes. This is the only per-target work, and it is done for each target either at
  build time (`eager=True`, the default) or lazily on the first query that needs it (a
  target that every query point sees directly never needs it).
- **A query** p for target q is exact: |p - q| if the segment is free; otherwise the
  minimum over the two tangent points t of each circle of |p - t| + (arc from t to the
  neighbouring node, or to the target's own tangent point, on that free arc) + (that
  node's distance). Circles are visited best lower bound first (|p - circle| + the least
  distance on that circle), so the search stops after one or two circles in practice;
  compiled with numba. A planner's candidates for UAV i lie within one step of each other,
  so a batch is processed UAV by UAV: the discs that could block any segment from that
  cluster to the target are found once, which makes the common, unobstructed case cost a
  handful of operations per candidate, and the circle that won for one candidate is tried
  first for the next.

Why not a grid (fast marching, `scikit-fmm`): one field per target at 0.25-0.5 m costs
57.6 M floats = 460 MB for 1,000 targets on a 240x240 grid (more on the 300 m scale-1000
workspace), interpolation error near discs, and a new dependency. The exact graph needs
tens of kilobytes per target and is exact everywhere. Why not visible graph nodes as the
query anchors (option A as written): testing which of thousands of nodes a point sees
costs nodes x discs per query; tangent points from the query cost 2 per circle, and the
lower-bound order prunes almost all of them.

No local minima: every value the field returns is the length of a real path whose first
leg keeps its value as one moves along it (a segment to the target, a segment to a tangent
point, an arc, a radial exit from a disc), so a small step along that leg lowers the field
by the step length; only the target has no such step. tests/problem/test_guidance.py checks greedy
descent (0.4 m steps, 16 headings) from 1,000 random free points on random fields.

Conventions, and what happens at the edges
------------------------------------------
- Inflated radius R_k = radii[k] + inflation (the planner passes d_obs plus a margin, so a
  path keeps a clearance margin past the hard constraint). A disc inside another is dropped;
  so is a disc that does not touch the box.
- A point "inside" a disc: distance to its centre < R (1 - 1e-9). Points on a circle are free.
- Query point inside one or more inflated discs (a candidate in the margin band): the cost
  is min over exits x of cost(x) + 2 |p - x|, where the exits are, for each disc containing
  p, its radial projection onto the circle (if free) and the ends of that circle's free arcs.
  Depth is charged twice (INSIDE_SLOPE) so descent leaves the disc; never inf or NaN.
- Query point outside the box: 2 |p - clamp(p)| + cost(clamp(p)).
- Target inside an inflated disc (allowed: the scenario guarantees only d_obs, not the margin):
  for that target the discs containing it are shrunk until the target lies on their boundary
  (only for the direct segment and the target's own tangents; for the direct segment from a
  query point deeper in such a disc than the target, until that point does: the cost is
  continuous there, |p - q|, not the exit rule's), and the target is also
  reachable from its radial exit on each of those circles (seed value = the radial distance).
  So a UAV finds it from anywhere and the last metres run straight through the margin band.
- Target unreachable from p (enclosed by discs): |p - q| + `unreachable` (a constant larger
  than any path in the box: 4 box perimeters + all circumferences). Descent is then
  meaningless, but the value is finite and still larger than any reachable cost.
- Paths never leave the box: tangent and arc points outside it are not free. The box edge is
  never followed (a taut path in a convex box only bends around discs).

Costs (benchmarks/guidance_cost.py, shared 2-core machine at load ~2, forest of pillars):
the shared graph 0.2 / 3 / 6 ms for M = 1 / 30 / 50 (0 / 1,800 / 3,340 nodes at N = 1,000);
per target 0.3-0.5 ms of Dijkstra, so 1,000 targets 0.3-0.5 s and 17-31 MB (float64 node
distances). A query costs ~0.07-0.15 us when the straight segment is free and 2-5 us when
it is blocked (several circles lie near the lower bound and each needs its tangents and a
visibility test), so one generation of 60 x 1,000 candidates takes 4-9 ms with 1 pillar
and 64-226 ms with 30-50 pillars (40-84 % of the candidates blocked): fine for N <= 100,
too slow for every generation at N = 1,000 in a dense forest (see the report in the
branch: evaluate once per step or per UAV, not per candidate, there).
"""

from __future__ import annotations

import math
import time

import numpy as np

from eospp.geometry.heading import wrap_signed
from eospp.problem.guidance_kernels import (
    CX,
    DIST,
    DMIN,
    NODE_U,
    READY,
    SEED_COMP,
    SEED_SLOTS,
    SEED_U,
    SEED_VAL,
    TWO_PI,
    GraphWork,
    _clean_discs,
    _free_arcs,
    _query,
    _solve_all,
    _solve_some,
)


def _as_array(name: str, value, shape: tuple[int | None, ...]) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape,
                                                                           strict=True)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite")
    return a


def _canonical(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(M, 3) rows (x, y, r) sorted, so that obstacle order does not matter."""
    rows = np.column_stack([centers, radii]) if radii.size else np.zeros((0, 3))
    return rows[np.lexsort(rows.T[::-1])] if rows.size else rows


def _obstacles(centers, radii, bounds, inflation: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(centers (M, 2) m, radii (M,) m, bounds (2, 2) m, inflation m), checked and copied."""
    centers = _as_array("centers", np.reshape(centers, (-1, 2)) if np.size(centers) == 0
                        else centers, (None, 2))
    radii = _as_array("radii", radii, (centers.shape[0],))
    bounds = _as_array("bounds", bounds, (2, 2))
    if not (bounds[0, 0] < bounds[0, 1] and bounds[1, 0] < bounds[1, 1]):
        raise ValueError("bounds: need x0 < x1 and y0 < y1")
    if not (math.isfinite(inflation) and inflation >= 0.0):
        raise ValueError(f"inflation: must be finite and >= 0, got {inflation}")
    if np.any(radii < 0.0):
        raise ValueError("radii: must be >= 0")
    return centers.copy(), radii.copy(), bounds.copy(), float(inflation)


class GraphBuild:
    """A field's shared graph (free arcs, visible bitangents, the graph over them) built in
    slices, so that a planner can spread it over steps while an older field (or straight
    lines) steers: `advance(k)` runs the next k of its `units` (a bitangent candidate of a
    pair of discs, tested against every disc: the O(M^3) part; the free arcs, O(M^2), are
    found at construction), `result()` assembles it once `done`, the arrays of the one-go
    build bit for bit. `GuidanceField.build(graph=)` takes it over."""

    def __init__(self, centers, radii, bounds, inflation: float):
        self.obstacles = _obstacles(centers, radii, bounds, inflation)
        centers, radii, bounds, inflation = self.obstacles
        self._key = _canonical(centers, radii)
        inflated = radii + inflation
        kept = _clean_discs(centers, inflated, bounds)
        cx = np.ascontiguousarray(centers[kept, 0])
        cy = np.ascontiguousarray(centers[kept, 1])
        cr = np.ascontiguousarray(inflated[kept])
        self._arcs = _free_arcs(cx, cy, cr, bounds)
        self._circles = (cx, cy, cr)
        self._core = np.ascontiguousarray(radii[kept], dtype=float)
        self._work = GraphWork(cx, cy, cr, *self._arcs)
        (x0, x1), (y0, y1) = bounds
        self._unreachable = 8.0 * ((x1 - x0) + (y1 - y0)) + TWO_PI * float(cr.sum())

    @property
    def units(self) -> int:
        """Units of work in all."""
        return self._work.units

    @property
    def remaining(self) -> int:
        """Units of work not done yet."""
        return self._work.units - self._work.done

    @property
    def done(self) -> bool:
        return self._work.done == self._work.units

    def advance(self, units: int) -> bool:
        """Run the next `units` units (fewer when fewer are left); True when all are done."""
        return self._work.advance(units)

    def same(self, obstacles: tuple) -> bool:
        """Whether (centers, radii, bounds, inflation) are the ones this graph is built on
        (the same arrays in the same order)."""
        mine = self.obstacles
        return mine[3] == float(obstacles[3]) and all(
            np.shape(a) == np.shape(b) and np.array_equal(a, b)
            for a, b in zip(mine[:3], obstacles[:3], strict=True))

    def result(self) -> tuple[np.ndarray, tuple, float]:
        """(key, geom, unreachable) of the built graph, as `GuidanceField` holds them."""
        (x0, x1), (y0, y1) = self.obstacles[2]
        cx, cy, cr = self._circles
        geom = (cx, cy, cr, np.array([x0, x1, y0, y1]), *self._arcs, *self._work.graph(),
                self._core)
        return self._key, geom, self._unreachable


class GuidanceField:
    """Exact cost-to-go (shortest path length, m) from any point to each target, around
    static discs inflated by `inflation`, inside a box. Build with `GuidanceField.build`.

    Per-target distances are computed at build time (eager) or on first need (lazy). A query
    with a lazy target may then write into the field's own arrays; calls are serialised by
    the GIL (the kernels hold it), so sharing a field between threads is safe.
    """

    __slots__ = (
        "_geom",
        "_key",
        "_obstacles",
        "_state",
        "bounds",
        "build_seconds",
        "inflation",
        "solve_seconds",
        "targets",
        "unreachable",
    )

    def __init__(self, targets, bounds, inflation, key, geom, state, unreachable,
                 build_seconds):
        self.targets: np.ndarray = targets  # (N, 2) m
        self.bounds: np.ndarray = bounds  # (2, 2) m
        self.inflation: float = inflation  # m
        self.unreachable: float = unreachable  # m, added when a target cannot be reached
        self.build_seconds: float = build_seconds  # s, shared graph (+ every target if eager)
        self.solve_seconds: float = 0.0  # s, of which the per-target Dijkstras (eager only)
        self._key, self._geom, self._state = key, geom, state
        self._obstacles: tuple | None = None  # (centers, radii, bounds, inflation) as built

    @classmethod
    def build(cls, targets, centers, radii, bounds, inflation: float,
              eager: bool = True, like: GuidanceField | None = None,
              graph: GraphBuild | None = None) -> GuidanceField:
        """targets: (N, 2) m, inside bounds; centers: (M, 2) m; radii: (M,) m, >= 0;
        bounds: (2, 2) [[x0, x1], [y0, y1]] m; inflation: m added to every radius.
        eager: compute every target's distances now (predictable query time) rather than
        on the first query that needs them (cheaper rebuilds under limited sensing).
        like: a field whose shared graph is taken over when it was built from the same
        obstacles (same arrays, same order), bounds and inflation, with the distances of
        each of its solved targets that is also one of these (the values are the same as
        built afresh, bit for bit: both depend on nothing else). graph: the shared graph
        built in slices on these obstacles (`GraphBuild`, done), taken over likewise."""
        t0 = time.perf_counter()
        targets = _as_array("targets", targets, (None, 2))
        obstacles = _obstacles(centers, radii, bounds, inflation)
        (x0, x1), (y0, y1) = obstacles[2]
        if np.any((targets[:, 0] < x0) | (targets[:, 0] > x1) | (targets[:, 1] < y0)
                  | (targets[:, 1] > y1)):
            raise ValueError("targets: every target must lie inside bounds")
        if like is not None and like._same_obstacles(obstacles):
            key, geom, unreachable = like._key, like._geom, like.unreachable
        else:
            like = None
            if graph is None:
                graph = GraphBuild(*obstacles)
                graph.advance(graph.units)
            elif not graph.same(obstacles):
                raise ValueError("graph: built on other obstacles")
            key, geom, unreachable = graph.result()
        bounds, inflation = obstacles[2], obstacles[3]
        n, m, g = targets.shape[0], geom[CX].size, geom[NODE_U].size
        state = (np.ascontiguousarray(targets[:, 0]), np.ascontiguousarray(targets[:, 1]),
                 np.empty((n, g)), np.full((n, m, SEED_SLOTS), -1, dtype=np.int64),
                 np.zeros((n, m, SEED_SLOTS)), np.zeros((n, m, SEED_SLOTS)),
                 np.full((n, m), np.inf), np.zeros(n, dtype=np.bool_))
        if like is not None:
            like._lend_solved(targets, state)
        field = cls(targets, bounds, float(inflation), key, geom, state, unreachable, 0.0)
        field._obstacles = obstacles
        if eager:
            t1 = time.perf_counter()
            _solve_all(geom, state)
            field.solve_seconds = time.perf_counter() - t1
        field.build_seconds = time.perf_counter() - t0
        return field

    def _same_obstacles(self, obstacles: tuple) -> bool:
        """Whether (centers, radii, bounds, inflation) are the ones this field was built on."""
        mine = self._obstacles
        return mine is not None and (mine[3] == obstacles[3] and all(
            a.shape == b.shape and np.array_equal(a, b)
            for a, b in zip(mine[:3], obstacles[:3], strict=True)))

    def _lend_solved(self, targets: np.ndarray, state: tuple) -> None:
        """Copy into `state` (a field on this one's graph, for `targets` (N, 2) m) the
        distances of every target equal to one of this field's solved targets."""
        solved = np.flatnonzero(self._state[READY])
        if not solved.size:
            return
        # Equal points by sorting (O((N + S) log), not the (N, S) comparison): in the
        # stable order of `both` a run of equal points starts with the lowest solved index
        # of the run when it has one.
        s = solved.size
        both = np.vstack([self.targets[solved], targets])
        order = np.lexsort(both.T[::-1])
        rows = both[order]
        starts = np.concatenate([[True], np.any(rows[1:] != rows[:-1], axis=1)])
        head = order[np.flatnonzero(starts)][np.cumsum(starts) - 1]  # (N + S,) run's first
        lend = (order >= s) & (head < s)
        new, old = order[lend] - s, solved[head[lend]]
        for slot in (DIST, SEED_COMP, SEED_U, SEED_VAL, DMIN, READY):
            state[slot][new] = self._state[slot][old]

    # -- queries ------------------------------------------------------------------------

    def _run(self, points: np.ndarray, order, group_ptr, group_target, want_heading=False):
        k = points.shape[0]
        value, heading = np.empty(k), np.empty(k)
        _query(np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1]),
               order, group_ptr, group_target, self.unreachable, want_heading, self._geom,
               self._state, value, heading)
        return value, heading

    def cost_to_go(self, points) -> np.ndarray:
        """points: (..., N, 2) m, candidate end points of UAV i in column i -> (...) m,
        the cost-to-go of each to its own target targets[i] (e.g. (P, N, 2) -> (P, N))."""
        pts = np.asarray(points, dtype=float)
        n = self.targets.shape[0]
        if pts.ndim < 2 or pts.shape[-2:] != (n, 2):
            raise ValueError(f"points: expected shape (..., {n}, 2), got {pts.shape}")
        lead = pts.shape[:-2]
        p = int(np.prod(lead, dtype=np.int64))
        flat = pts.reshape(p * n, 2)
        order = (np.arange(p, dtype=np.int64)[None, :] * n
                 + np.arange(n, dtype=np.int64)[:, None]).ravel()
        group_ptr = np.arange(n + 1, dtype=np.int64) * p
        value, _ = self._run(flat, order, group_ptr, np.arange(n, dtype=np.int64))
        return value.reshape((*lead, n))

    def _grouped(self, points, target_index, want_heading=False):
        pts = _as_array("points", points, (None, 2))
        idx = np.asarray(target_index)
        if idx.shape != (pts.shape[0],) or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"target_index: expected ({pts.shape[0]},) int, got "
                             f"{idx.shape} {idx.dtype}")
        n = self.targets.shape[0]
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ValueError(f"target_index: must be in [0, {n})")
        order = np.argsort(idx, kind="stable").astype(np.int64)
        sorted_idx = idx[order]
        starts = np.flatnonzero(np.r_[True, sorted_idx[1:] != sorted_idx[:-1]]) if idx.size \
            else np.zeros(0, dtype=np.int64)
        group_ptr = np.append(starts, idx.size).astype(np.int64)
        return self._run(pts, order, group_ptr, sorted_idx[starts].astype(np.int64),
                         want_heading=want_heading)

    def cost_to_go_one(self, points, target_index) -> np.ndarray:
        """points: (K, 2) m; target_index: (K,) int -> (K,) m, cost-to-go of points[k] to
        targets[target_index[k]]."""
        return self._grouped(points, target_index)[0]

    def cost_and_direction_one(self, points, target_index) -> tuple[np.ndarray, np.ndarray]:
        """points: (K, 2) m; target_index: (K,) int -> cost-to-go (K,) m and first-leg
        heading (K,) rad in (-pi, pi] of points[k] to targets[target_index[k]]."""
        value, heading = self._grouped(points, target_index, want_heading=True)
        return value, wrap_signed(heading)

    def direction(self, positions) -> np.ndarray:
        """positions: (N, 2) m -> (N,) rad in (-pi, pi]: heading of the first leg of UAV i's
        shortest path to targets[i] (to the target, to a tangent point, along an arc, or out
        of a disc); 0 at the target."""
        return self.cost_and_direction(positions)[1]

    def cost_and_direction(self, positions) -> tuple[np.ndarray, np.ndarray]:
        """positions: (N, 2) m -> cost-to-go (N,) m and first-leg heading (N,) rad in
        (-pi, pi] of UAV i to targets[i], from one query (`cost_to_go`, `direction`)."""
        pos = _as_array("positions", positions, (self.targets.shape[0], 2))
        n = pos.shape[0]
        group = np.arange(n + 1, dtype=np.int64)
        value, heading = self._run(pos, np.arange(n, dtype=np.int64), group,
                                   np.arange(n, dtype=np.int64), want_heading=True)
        return value, wrap_signed(heading)

    def cost_matrix(self, points) -> np.ndarray:
        """points: (K, 2) m -> (K, N) m, cost-to-go of every point to every target (for a
        target assignment on path lengths instead of straight lines)."""
        pts = _as_array("points", points, (None, 2))
        k, n = pts.shape[0], self.targets.shape[0]
        tiled = np.tile(pts, (n, 1))
        value, _ = self._run(tiled, np.arange(k * n, dtype=np.int64),
                             np.arange(n + 1, dtype=np.int64) * k, np.arange(n, dtype=np.int64))
        return value.reshape(n, k).T.copy()

    # -- bookkeeping --------------------------------------------------------------------

    def changed(self, centers, radii) -> bool:
        """Whether these obstacles (in any order) differ from the ones the field was built
        from, i.e. whether it must be rebuilt. centers: (M, 2) m; radii: (M,) m."""
        c = np.reshape(np.asarray(centers, dtype=float), (-1, 2))
        r = np.asarray(radii, dtype=float).reshape(-1)
        if r.shape[0] != c.shape[0]:
            raise ValueError(f"radii: expected ({c.shape[0]},), got {r.shape}")
        key = _canonical(c, r)
        return key.shape != self._key.shape or not np.array_equal(key, self._key)

    def solve_all(self) -> None:
        """Compute every target's distances now (what `eager=True` does at build time)."""
        _solve_all(self._geom, self._state)

    def solve(self, index) -> None:
        """Compute the distances of targets `index` (K,) int now, those not solved yet (the
        values are those a lazy query would compute)."""
        _solve_some(np.asarray(index, dtype=np.int64).reshape(-1), self._geom, self._state)

    def unsolved(self) -> np.ndarray:
        """(K,) int: the targets whose distances are not computed yet."""
        return np.flatnonzero(~self._state[READY])

    def shares_graph(self, centers, radii, bounds, inflation: float) -> bool:
        """Whether a field built on these obstacles would take over this one's shared graph
        (`build(like=)`): the same arrays in the same order, bounds and inflation."""
        c = np.reshape(np.asarray(centers, dtype=float), (-1, 2))
        return self._same_obstacles((c, np.asarray(radii, dtype=float).reshape(-1),
                                     np.asarray(bounds, dtype=float), float(inflation)))

    @property
    def n_discs(self) -> int:
        """Discs the field routes around (after dropping redundant ones)."""
        return int(self._geom[CX].size)

    @property
    def n_nodes(self) -> int:
        """Nodes of the shared tangent graph (ends of visible bitangents)."""
        return int(self._geom[NODE_U].size)

    @property
    def n_solved(self) -> int:
        """Targets whose distances have been computed."""
        return int(self._state[READY].sum())

    @property
    def nbytes(self) -> int:
        """Bytes held by the field's arrays (the per-target distance table counted whole;
        under lazy solving its untouched pages are not resident)."""
        arrays = (*self._geom, *self._state, self.targets, self._key)
        return int(sum(a.nbytes for a in arrays))
