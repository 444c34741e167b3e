"""Global guidance: the cost-to-go (geodesic distance) to each target around static discs.

The step fitness measures how far each UAV still is from its target. Measured as a straight
line, a disc between the two is a local minimum: the UAV stops in front of it (issue 11).
`GuidanceField` replaces that distance by the length of the shortest path around the
obstacles known so far, which has no local minimum but the target.

Design (issue 11, item 1; options weighed in the brief)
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
  neighbour is not free. O(M^3) work, M = number of discs: about 1 ms for M = 50.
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
by the step length; only the target has no such step. tests/test_guidance.py checks greedy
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
  (only for the direct segment and the target's own tangents), and the target is also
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
from numba import njit

from eospp.kernels import compiled

TWO_PI = 2.0 * math.pi
INSIDE_TOL = 1e-9  # a point is inside a disc when its squared distance < R^2 (1 - INSIDE_TOL)
ANGLE_EPS = 1e-12  # rad, slack when locating an angle on a free arc
ON_CIRCLE = 1e-12  # relative: a point within R (1 + ON_CIRCLE) of a centre is on its circle
INSIDE_SLOPE = 2.0  # cost per metre of a path through a disc or outside the box (1 + penalty 1)
SEED_SLOTS = 3  # per (target, circle): two tangents from the target, one exit (target inside)

# Positions in the field's array tuples (numba indexes a tuple with a constant statically).
# geom, shared by every target: disc centres and inflated radii (M,) m; the box (4,)
# x0, x1, y0, y1 m; free arcs (C,) indexed per circle by comp_ptr (M + 1,): start rad,
# length rad, full circle; graph nodes (G,) grouped per arc by node_ptr (C + 1,): position
# along the arc rad, x, y m, circle; edges in CSR: adj_ptr (G + 1,), adj_to, adj_w m.
(CX, CY, CR, BOX, COMP_PTR, COMP_START, COMP_LEN, COMP_FULL, NODE_PTR, NODE_U, NODE_X,
 NODE_Y, NODE_CIRCLE, ADJ_PTR, ADJ_TO, ADJ_W) = range(16)
# state, per target: position (N,) m; distance of every node (N, G) m; seeds (N, M, 3):
# free arc (-1 none), position rad, value m; least distance on each circle (N, M) m; solved.
TX, TY, DIST, SEED_COMP, SEED_U, SEED_VAL, DMIN, READY = range(8)


def _inlined(function):
    """`compiled`, inlined into its callers by numba: the hot helpers take the field's
    arrays as tuples, and a call that is not inlined pays for passing two dozen arrays
    (measured: the blocked query twice as fast inlined)."""
    try:
        return njit(cache=True, error_model="numpy", inline="always")(function)
    except RuntimeError:
        return njit(error_model="numpy", inline="always")(function)


# -- compiled geometry --------------------------------------------------------------------


@_inlined
def _segment_blocked(ax, ay, bx, by, skip, qx, qy, shrink, cx, cy, cr):
    """Whether the segment a->b crosses the interior of a disc other than `skip`.

    With `shrink`, a disc that contains the point (qx, qy) is shrunk until q lies on its
    boundary (the target-inside-inflation rule). cx, cy, cr: (M,) centres and radii, m.
    """
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    inv = 1.0 / dd if dd > 0.0 else 0.0
    lox, hix = min(ax, bx), max(ax, bx)
    loy, hiy = min(ay, by), max(ay, by)
    for k in range(cx.size):
        if k == skip:
            continue
        r = cr[k]
        kx, ky = cx[k], cy[k]
        if kx + r < lox or kx - r > hix or ky + r < loy or ky - r > hiy:
            continue
        r2 = r * r
        if shrink:
            q2 = (kx - qx) ** 2 + (ky - qy) ** 2
            if q2 < r2:
                r2 = q2
        fx, fy = kx - ax, ky - ay
        s = (fx * dx + fy * dy) * inv
        s = min(max(s, 0.0), 1.0)
        ex, ey = fx - s * dx, fy - s * dy
        if ex * ex + ey * ey < r2 * (1.0 - INSIDE_TOL):
            return True
    return False


@compiled
def _segments_blocked(ax, ay, bx, by, skip_a, skip_b, cx, cy, cr, out):
    """out[s] = segment s crosses a disc other than skip_a[s] and skip_b[s] (bitangents)."""
    for s in range(ax.size):
        sa, sb = skip_a[s], skip_b[s]
        blocked = False
        dx, dy = bx[s] - ax[s], by[s] - ay[s]
        dd = dx * dx + dy * dy
        inv = 1.0 / dd if dd > 0.0 else 0.0
        for k in range(cx.size):
            if k in (sa, sb):
                continue
            fx, fy = cx[k] - ax[s], cy[k] - ay[s]
            t = min(max((fx * dx + fy * dy) * inv, 0.0), 1.0)
            ex, ey = fx - t * dx, fy - t * dy
            if ex * ex + ey * ey < cr[k] * cr[k] * (1.0 - INSIDE_TOL):
                blocked = True
                break
        out[s] = blocked


@_inlined
def _locate(c, theta, comp_ptr, comp_start, comp_len):
    """(component, position along it in rad) of angle theta on circle c; (-1, 0) if the
    point is not on a free arc."""
    theta = theta % TWO_PI
    for k in range(comp_ptr[c], comp_ptr[c + 1]):
        u = (theta - comp_start[k]) % TWO_PI
        if u <= comp_len[k] + ANGLE_EPS:
            return k, min(u, comp_len[k])
        if TWO_PI - u <= ANGLE_EPS:
            return k, 0.0
    return -1, 0.0


@compiled
def _locate_many(circle, theta, comp_ptr, comp_start, comp_len, comp, u):
    for s in range(circle.size):
        comp[s], u[s] = _locate(circle[s], theta[s], comp_ptr, comp_start, comp_len)


@_inlined
def _neighbours(k, u, full, node_ptr, node_u):
    """The nodes of free arc k just below and just above position u, with the arc angles
    to them; -1 where there is none (wrapping round on a free full circle)."""
    lo, hi = node_ptr[k], node_ptr[k + 1]
    a, b, arc_a, arc_b = -1, -1, 0.0, 0.0
    if hi > lo:
        j = lo + np.searchsorted(node_u[lo:hi], u)
        if j > lo:
            a, arc_a = j - 1, u - node_u[j - 1]
        elif full:
            a, arc_a = hi - 1, u + TWO_PI - node_u[hi - 1]
        if j < hi:
            b, arc_b = j, node_u[j] - u
        elif full:
            b, arc_b = lo, node_u[lo] + TWO_PI - u
    return a, arc_a, b, arc_b


@_inlined
def _arc_value(i, c, k, u, geom, state):
    """Cost-to-go of target i from the point at position u of free arc k of circle c,
    following the arc to a graph node or to one of the target's seeds; and the side
    (+1: towards increasing angle, counter-clockwise; -1: clockwise)."""
    cr, comp_full, node_ptr, node_u = geom[CR], geom[COMP_FULL], geom[NODE_PTR], geom[NODE_U]
    dist, seed_comp = state[DIST], state[SEED_COMP]
    seed_u, seed_val = state[SEED_U], state[SEED_VAL]
    r = cr[c]
    full = comp_full[k]
    best, side = np.inf, 0
    a, arc_a, b, arc_b = _neighbours(k, u, full, node_ptr, node_u)
    if a >= 0:
        v = dist[i, a] + r * arc_a
        if v < best:
            best, side = v, -1
    if b >= 0:
        v = dist[i, b] + r * arc_b
        if v < best:
            best, side = v, 1
    for s in range(SEED_SLOTS):
        if seed_comp[i, c, s] != k:
            continue
        du = seed_u[i, c, s] - u
        arc, sd = abs(du), 1 if du >= 0.0 else -1
        if full and arc > math.pi:
            arc, sd = TWO_PI - arc, -sd
        v = seed_val[i, c, s] + r * arc
        if v < best:
            best, side = v, sd
    return best, side


@compiled
def _heap_push(keys, vals, size, key, val):
    j = size
    keys[j], vals[j] = key, val
    while j > 0:
        parent = (j - 1) // 2
        if keys[parent] <= keys[j]:
            break
        keys[parent], keys[j] = keys[j], keys[parent]
        vals[parent], vals[j] = vals[j], vals[parent]
        j = parent
    return size + 1


@compiled
def _heap_pop(keys, vals, size):
    key, val = keys[0], vals[0]
    size -= 1
    keys[0], vals[0] = keys[size], vals[size]
    j = 0
    while True:
        left = 2 * j + 1
        if left >= size:
            break
        m = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            m = left + 1
        if keys[j] <= keys[m]:
            break
        keys[m], keys[j] = keys[j], keys[m]
        vals[m], vals[j] = vals[j], vals[m]
        j = m
    return key, val, size


@compiled
def _add_seed(i, c, slot, theta, value, geom, state):
    """Record seed `slot` of target i on circle c at angle theta, if that point is free."""
    comp_ptr, comp_start, comp_len = geom[COMP_PTR], geom[COMP_START], geom[COMP_LEN]
    seed_comp, seed_u, seed_val = state[SEED_COMP], state[SEED_U], state[SEED_VAL]
    k, u = _locate(c, theta, comp_ptr, comp_start, comp_len)
    if k >= 0:
        seed_comp[i, c, slot], seed_u[i, c, slot], seed_val[i, c, slot] = k, u, value


@compiled
def _exit_points(px, py, j, geom, xs, ys):
    """Candidate exits from disc j for a point inside it: the radial projection onto the
    circle if it is free, then the ends of each free arc. Writes xs, ys; returns the count."""
    cx, cy, cr = geom[CX], geom[CY], geom[CR]
    comp_ptr, comp_start, comp_len = geom[COMP_PTR], geom[COMP_START], geom[COMP_LEN]
    comp_full = geom[COMP_FULL]
    r = cr[j]
    dx, dy = px - cx[j], py - cy[j]
    theta = math.atan2(dy, dx) if dx != 0.0 or dy != 0.0 else 0.0
    n = 0
    k, _ = _locate(j, theta, comp_ptr, comp_start, comp_len)
    if k >= 0:
        xs[n], ys[n] = cx[j] + r * math.cos(theta), cy[j] + r * math.sin(theta)
        n += 1
    for k in range(comp_ptr[j], comp_ptr[j + 1]):
        if comp_full[k] or n + 2 > xs.size:
            continue
        for end in (comp_start[k], comp_start[k] + comp_len[k]):
            xs[n], ys[n] = cx[j] + r * math.cos(end), cy[j] + r * math.sin(end)
            n += 1
    return n


@compiled
def _solve(i, geom, state):
    """Seeds of target i and one Dijkstra from them over the shared tangent graph: fills
    dist[i] (G,), dmin[i] (M,), seed_* [i]; sets ready[i]."""
    cx, cy, cr, comp_full, node_ptr = geom[CX], geom[CY], geom[CR], geom[COMP_FULL], geom[NODE_PTR]
    node_u, node_circle = geom[NODE_U], geom[NODE_CIRCLE]
    adj_ptr, adj_to, adj_w = geom[ADJ_PTR], geom[ADJ_TO], geom[ADJ_W]
    tx, ty, dist, seed_comp = state[TX], state[TY], state[DIST], state[SEED_COMP]
    seed_u, seed_val, dmin, ready = state[SEED_U], state[SEED_VAL], state[DMIN], state[READY]
    m, g = cx.size, node_u.size
    qx, qy = tx[i], ty[i]
    seed_comp[i, :, :] = -1
    xs, ys = np.empty(2 * m + 10), np.empty(2 * m + 10)
    for c in range(m):
        dx, dy = qx - cx[c], qy - cy[c]
        d2, r = dx * dx + dy * dy, cr[c]
        phi = math.atan2(dy, dx) if d2 > 0.0 else 0.0
        if d2 < r * r * (1.0 - INSIDE_TOL):
            # the target is inside this disc: reachable from the disc's exits
            n = _exit_points(qx, qy, c, geom, xs, ys)
            best, bx, by = np.inf, 0.0, 0.0
            for e in range(n):
                v = math.hypot(xs[e] - qx, ys[e] - qy)
                if v < best:
                    best, bx, by = v, xs[e], ys[e]
            if best < np.inf:
                _add_seed(i, c, 2, math.atan2(by - cy[c], bx - cx[c]), best, geom, state)
            continue
        d = math.sqrt(d2)
        beta = math.acos(min(r / d, 1.0))
        for slot in range(2):
            theta = phi + beta if slot == 0 else phi - beta
            px, py = cx[c] + r * math.cos(theta), cy[c] + r * math.sin(theta)
            if not _segment_blocked(qx, qy, px, py, c, qx, qy, True, cx, cy, cr):
                _add_seed(i, c, slot, theta, math.hypot(px - qx, py - qy), geom, state)
    d_i = dist[i]
    d_i[:] = np.inf
    cap = adj_to.size + 2 * SEED_SLOTS * m + 1
    keys, vals = np.empty(cap), np.empty(cap, dtype=np.int64)
    size = 0
    for c in range(m):
        for s in range(SEED_SLOTS):
            k = seed_comp[i, c, s]
            if k < 0:
                continue
            a, arc_a, b, arc_b = _neighbours(k, seed_u[i, c, s], comp_full[k], node_ptr, node_u)
            for node, arc in ((a, arc_a), (b, arc_b)):
                if node >= 0:
                    v = seed_val[i, c, s] + cr[c] * arc
                    if v < d_i[node]:
                        d_i[node] = v
                        size = _heap_push(keys, vals, size, v, node)
    while size > 0:
        key, node, size = _heap_pop(keys, vals, size)
        if key > d_i[node]:
            continue
        for e in range(adj_ptr[node], adj_ptr[node + 1]):
            v = key + adj_w[e]
            to = adj_to[e]
            if v < d_i[to]:
                d_i[to] = v
                size = _heap_push(keys, vals, size, v, to)
    dmin[i, :] = np.inf
    for node in range(g):
        c = node_circle[node]
        if d_i[node] < dmin[i, c]:
            dmin[i, c] = d_i[node]
    for c in range(m):
        for s in range(SEED_SLOTS):
            if seed_comp[i, c, s] >= 0 and seed_val[i, c, s] < dmin[i, c]:
                dmin[i, c] = seed_val[i, c, s]
    ready[i] = True


@_inlined
def _is_free(px, py, cx, cy, cr):
    for k in range(cx.size):
        if (px - cx[k]) ** 2 + (py - cy[k]) ** 2 < cr[k] * cr[k] * (1.0 - INSIDE_TOL):
            return False
    return True


@compiled
def _certify_hidden(mx, my, reach, cx, cy, cr, hidden):
    """hidden[c, slot] = no point within `reach` of m can see its tangent point `slot` of
    circle c, because the tangent from m runs deep enough inside another disc.

    From p with |p - m| <= reach the tangent point moves by at most r |dtheta|, with
    |dtheta| <= asin(reach / d) + reach r / (d' sqrt(d'^2 - r^2)), d' = d - reach (the change
    of the bearing and of acos(r / d)); every point of p's tangent segment lies within the
    larger of the two shifts of m's. So a disc that m's tangent enters deeper than that
    blocks p's too, and the query skips it: exact, not a heuristic. hidden: (M, 2) bool."""
    for c in range(cx.size):
        hidden[c, 0] = hidden[c, 1] = False
        r = cr[c]
        dx, dy = mx - cx[c], my - cy[c]
        d = math.sqrt(dx * dx + dy * dy)
        near = d - reach
        if near <= r * 1.001:
            continue
        phi, beta = math.atan2(dy, dx), math.acos(r / d)
        turn = math.asin(min(reach / d, 1.0)) + reach * r / (near * math.sqrt(near**2 - r * r))
        shift = max(reach, r * turn)
        for slot in range(2):
            theta = phi + beta if slot == 0 else phi - beta
            ax, ay = cx[c] + r * math.cos(theta), cy[c] + r * math.sin(theta)
            sx, sy = ax - mx, ay - my
            inv = 1.0 / (sx * sx + sy * sy)
            for k in range(cx.size):
                if k == c:
                    continue
                fx, fy = cx[k] - mx, cy[k] - my
                t = min(max((fx * sx + fy * sy) * inv, 0.0), 1.0)
                if math.hypot(fx - t * sx, fy - t * sy) + shift < cr[k] * (1.0 - INSIDE_TOL):
                    hidden[c, slot] = True
                    break


@_inlined
def _anchors(px, py, i, c, best, heading, geom, state, hidden, use_hidden):
    """Improve (best, heading) with the two tangent points of circle c seen from p (but
    not those certified hidden from p's group, `_certify_hidden`)."""
    cx, cy, cr = geom[CX], geom[CY], geom[CR]
    comp_ptr, comp_start, comp_len = geom[COMP_PTR], geom[COMP_START], geom[COMP_LEN]
    r = cr[c]
    dx, dy = px - cx[c], py - cy[c]
    d = math.sqrt(dx * dx + dy * dy)
    phi = math.atan2(dy, dx) if d > 0.0 else 0.0
    on_circle = d <= r * (1.0 + ON_CIRCLE)
    beta = 0.0 if on_circle else math.acos(r / d)
    for slot in range(1 if on_circle else 2):
        if use_hidden and hidden[c, slot]:
            continue
        theta = phi + beta if slot == 0 else phi - beta
        k, u = _locate(c, theta, comp_ptr, comp_start, comp_len)
        if k < 0:
            continue
        arc_value, side = _arc_value(i, c, k, u, geom, state)
        if on_circle:
            if arc_value < best:
                best, heading = arc_value, theta + side * 0.5 * math.pi
            continue
        ax, ay = cx[c] + r * math.cos(theta), cy[c] + r * math.sin(theta)
        leg = math.hypot(ax - px, ay - py)
        v = leg + arc_value
        if v < best and not _segment_blocked(px, py, ax, ay, c, 0.0, 0.0, False, cx, cy, cr):
            best, heading = v, math.atan2(ay - py, ax - px)
    return best, heading


@_inlined
def _free_value(px, py, i, hint, geom, state, lower, done, hidden, use_hidden):
    """Cost-to-go of target i from a free point p whose segment to the target is blocked:
    best tangent anchor, circles in order of lower bound. Returns (value, heading, circle);
    value inf when no anchor reaches the target. lower, done: (M,) scratch; hidden: (M, 2)
    tangents certified hidden from p, used if use_hidden."""
    cx, cy, cr, dmin = geom[CX], geom[CY], geom[CR], state[DMIN]
    m = cx.size
    best, heading, winner = np.inf, 0.0, -1
    if hint >= 0:
        best, heading = _anchors(px, py, i, hint, best, heading, geom, state, hidden,
                                 use_hidden)
        if best < np.inf:
            winner = hint
    for c in range(m):
        d = math.hypot(px - cx[c], py - cy[c])
        lower[c] = max(d - cr[c], 0.0) + dmin[i, c]
        done[c] = c == hint or (use_hidden and hidden[c, 0] and hidden[c, 1])
    while True:
        c, lo = -1, best
        for k in range(m):
            if not done[k] and lower[k] < lo:
                c, lo = k, lower[k]
        if c < 0:
            break
        done[c] = True
        b, h = _anchors(px, py, i, c, best, heading, geom, state, hidden, use_hidden)
        if b < best:
            best, heading, winner = b, h, c
    return best, heading, winner


@_inlined
def _exit_value(px, py, i, hint, geom, state, lower, done, hidden):
    """Cost-to-go from a point on a circle (an exit): direct if the target is in sight."""
    tx, ty = state[TX], state[TY]
    cx, cy, cr = geom[CX], geom[CY], geom[CR]
    qx, qy = tx[i], ty[i]
    if not _segment_blocked(px, py, qx, qy, -1, qx, qy, True, cx, cy, cr):
        return math.hypot(qx - px, qy - py), math.atan2(qy - py, qx - px), -1
    return _free_value(px, py, i, hint, geom, state, lower, done, hidden, False)


@_inlined
def _blocked_value(px, py, i, hint, unreachable, geom, state, lower, done, xs, ys, hidden,
                   use_hidden):
    """Cost-to-go of target i from p in the box whose direct segment is blocked: through
    an exit if p is inside a disc, else from the free point. (value, heading, circle)."""
    cx, cy, cr = geom[CX], geom[CY], geom[CR]
    tx, ty, ready = state[TX], state[TY], state[READY]
    if not ready[i]:
        _solve(i, geom, state)
    m = cx.size
    inside = False
    for j in range(m):
        if (px - cx[j]) ** 2 + (py - cy[j]) ** 2 < cr[j] * cr[j] * (1.0 - INSIDE_TOL):
            inside = True
            break
    if not inside:
        value, heading, winner = _free_value(px, py, i, hint, geom, state, lower, done,
                                             hidden, use_hidden)
    else:
        value, heading, winner = np.inf, 0.0, -1
        for j in range(m):
            if (px - cx[j]) ** 2 + (py - cy[j]) ** 2 >= cr[j] * cr[j] * (1.0 - INSIDE_TOL):
                continue
            n = _exit_points(px, py, j, geom, xs, ys)
            for e in range(n):
                leg = INSIDE_SLOPE * math.hypot(xs[e] - px, ys[e] - py)
                if leg >= value:
                    continue
                v, _, _ = _exit_value(xs[e], ys[e], i, -1, geom, state, lower, done, hidden)
                if leg + v < value:
                    value, heading = leg + v, math.atan2(ys[e] - py, xs[e] - px)
    if value == np.inf:
        qx, qy = tx[i], ty[i]
        return (math.hypot(qx - px, qy - py) + unreachable, math.atan2(qy - py, qx - px), -1)
    return value, heading, winner


@compiled
def _query(px, py, order, group_ptr, group_target, unreachable, want_heading, geom, state,
           value, heading):
    """Cost-to-go (and first-leg heading) of many points, in groups that share a target.

    px, py: (K,) points, m; group g is points order[group_ptr[g]:group_ptr[g + 1]], all for
    target group_target[g]. Writes value[order[n]] (K,) m and heading[order[n]] (K,) rad.
    """
    cx, cy, cr, box = geom[CX], geom[CY], geom[CR], geom[BOX]
    tx, ty = state[TX], state[TY]
    m = cx.size
    x0, x1, y0, y1 = box[0], box[1], box[2], box[3]
    lower, done = np.empty(m), np.empty(m, dtype=np.bool_)
    xs, ys = np.empty(2 * m + 10), np.empty(2 * m + 10)
    near_x, near_y, near_r = np.empty(m), np.empty(m), np.empty(m)
    hidden = np.zeros((m, 2), dtype=np.bool_)
    for g in range(group_ptr.size - 1):
        start, stop = group_ptr[g], group_ptr[g + 1]
        if stop <= start:
            continue
        i = group_target[g]
        qx, qy = tx[i], ty[i]
        # Every segment from a point within rho of the group's centre to q stays within rho
        # of the centre's segment: only discs that close can block any of them.
        mx, my = 0.0, 0.0
        for n in range(start, stop):
            mx += px[order[n]]
            my += py[order[n]]
        mx, my = mx / (stop - start), my / (stop - start)
        rho = 0.0
        for n in range(start, stop):
            rho = max(rho, math.hypot(px[order[n]] - mx, py[order[n]] - my))
        dx, dy = qx - mx, qy - my
        dd = dx * dx + dy * dy
        inv = 1.0 / dd if dd > 0.0 else 0.0
        near = 0
        for k in range(m):
            r2 = cr[k] * cr[k]
            q2 = (cx[k] - qx) ** 2 + (cy[k] - qy) ** 2
            r = math.sqrt(min(r2, q2))
            fx, fy = cx[k] - mx, cy[k] - my
            s = min(max((fx * dx + fy * dy) * inv, 0.0), 1.0)
            if math.hypot(fx - s * dx, fy - s * dy) < r + rho + 1e-9:
                near_x[near], near_y[near], near_r[near] = cx[k], cy[k], cr[k]
                near += 1
        hint, certified = -1, False
        for n in range(start, stop):
            out = order[n]
            x, y = px[out], py[out]
            cost, head = 0.0, 0.0
            outside = x < x0 or x > x1 or y < y0 or y > y1
            if outside:
                # outside the box: straight back in, charged INSIDE_SLOPE per metre
                bx, by = min(max(x, x0), x1), min(max(y, y0), y1)
                cost, head = INSIDE_SLOPE * math.hypot(bx - x, by - y), math.atan2(by - y, bx - x)
                x, y = bx, by
                blocked = _segment_blocked(x, y, qx, qy, -1, qx, qy, True, cx, cy, cr)
            else:
                blocked = _segment_blocked(x, y, qx, qy, -1, qx, qy, True,
                                           near_x[:near], near_y[:near], near_r[:near])
            if not blocked:
                v = math.hypot(qx - x, qy - y)
                h = math.atan2(qy - y, qx - x) if want_heading else 0.0
            else:
                use_hidden = False
                if not outside:
                    if not certified and _is_free(x, y, cx, cy, cr):
                        # the first free blocked point is the group's reference
                        reach = 0.0
                        for n2 in range(start, stop):
                            reach = max(reach, math.hypot(px[order[n2]] - x, py[order[n2]] - y))
                        _certify_hidden(x, y, reach, cx, cy, cr, hidden)
                        certified = True
                    use_hidden = certified
                v, h, hint = _blocked_value(x, y, i, hint, unreachable, geom, state, lower,
                                            done, xs, ys, hidden, use_hidden)
            value[out] = cost + v
            heading[out] = head if cost > 0.0 else h
    return None


@compiled
def _solve_all(geom, state):
    ready = state[READY]
    for i in range(ready.size):
        if not ready[i]:
            _solve(i, geom, state)


# -- the shared graph (numpy; M is small) ---------------------------------------------------


def _clean_discs(centers: np.ndarray, radii: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Indices of the discs that matter: radius > 0, touching the box, not inside another."""
    keep = radii > 0.0
    (x0, x1), (y0, y1) = bounds
    nearest = np.stack([np.clip(centers[:, 0], x0, x1), np.clip(centers[:, 1], y0, y1)], axis=1)
    keep &= np.hypot(*(centers - nearest).T) < radii
    d = np.hypot(*(centers[:, None, :] - centers[None, :, :]).transpose(2, 0, 1))
    # k inside c (c != k); of two equal discs the later one is dropped
    inside = d + radii[:, None] <= radii[None, :]
    np.fill_diagonal(inside, False)
    index = np.arange(radii.size)
    equal = inside & inside.T
    inside &= ~equal | (index[:, None] > index[None, :])
    inside &= keep[None, :]
    keep &= ~inside.any(axis=1)
    return np.flatnonzero(keep)


def _free_arcs(cx, cy, cr, bounds):
    """Free arcs of every circle: comp_ptr (M+1,), start (C,) rad in [0, 2pi), length (C,)
    rad, full (C,) bool. An arc is blocked inside another disc or outside the box."""
    m = cx.size
    (x0, x1), (y0, y1) = bounds
    comp_ptr, starts, lengths, fulls = [0], [], [], []
    for c in range(m):
        blocked = []  # (centre angle, half width)
        for nx, ny, h in ((1.0, 0.0, x1), (-1.0, 0.0, -x0), (0.0, 1.0, y1), (0.0, -1.0, -y0)):
            b = (h - (nx * cx[c] + ny * cy[c])) / cr[c]
            if b < 1.0:
                blocked.append((math.atan2(ny, nx), math.acos(max(b, -1.0))))
        for k in range(m):
            if k == c:
                continue
            d = math.hypot(cx[k] - cx[c], cy[k] - cy[c])
            if d >= cr[c] + cr[k] or d == 0.0:
                continue
            b = (cr[c] ** 2 + d * d - cr[k] ** 2) / (2.0 * cr[c] * d)
            if b < 1.0:
                phi = math.atan2(cy[k] - cy[c], cx[k] - cx[c])
                blocked.append((phi, math.acos(max(b, -1.0))))
        intervals = []
        for phi, half in blocked:
            if half >= math.pi:
                intervals = [(0.0, TWO_PI)]
                break
            lo = (phi - half) % TWO_PI
            hi = lo + 2.0 * half
            if hi > TWO_PI:
                intervals += [(lo, TWO_PI), (0.0, hi - TWO_PI)]
            else:
                intervals.append((lo, hi))
        intervals.sort()
        merged: list[list[float]] = []
        for lo, hi in intervals:
            if merged and lo <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        if not merged:
            starts.append(0.0)
            lengths.append(TWO_PI)
            fulls.append(True)
        else:
            gaps = [(merged[j][1], merged[j + 1][0]) for j in range(len(merged) - 1)]
            # the gap from the last blocked interval round to the first one
            gaps.append((merged[-1][1], merged[0][0] + TWO_PI))
            for lo, hi in gaps:
                if hi - lo > 0.0:
                    starts.append(lo % TWO_PI)
                    lengths.append(hi - lo)
                    fulls.append(False)
        comp_ptr.append(len(starts))
    return (np.array(comp_ptr, dtype=np.int64), np.array(starts, dtype=float),
            np.array(lengths, dtype=float), np.array(fulls, dtype=np.bool_))


def _tangent_graph(cx, cy, cr, comp_ptr, comp_start, comp_len, comp_full):
    """Nodes (bitangent ends on free arcs, sorted by arc and position) and the CSR graph of
    visible bitangents and free arcs between consecutive nodes."""
    m = cx.size
    a_idx, b_idx = np.triu_indices(m, k=1)
    dx, dy = cx[b_idx] - cx[a_idx], cy[b_idx] - cy[a_idx]
    d = np.hypot(dx, dy)
    phi = np.arctan2(dy, dx)
    ra, rb = cr[a_idx], cr[b_idx]
    circ_a, circ_b, th_a, th_b = [], [], [], []
    with np.errstate(invalid="ignore"):
        outer = np.arccos((ra - rb) / d)  # nan where one circle contains the other
        inner = np.arccos((ra + rb) / d)  # nan where the circles overlap
    for beta, crossing in ((outer, False), (-outer, False), (inner, True), (-inner, True)):
        ok = np.isfinite(beta)
        circ_a.append(a_idx[ok])
        circ_b.append(b_idx[ok])
        th_a.append(phi[ok] + beta[ok])
        th_b.append(phi[ok] + beta[ok] + (math.pi if crossing else 0.0))
    circ_a, circ_b = np.concatenate(circ_a), np.concatenate(circ_b)
    th_a, th_b = np.concatenate(th_a) % TWO_PI, np.concatenate(th_b) % TWO_PI
    comp_a, u_a = np.empty(circ_a.size, dtype=np.int64), np.empty(circ_a.size)
    comp_b, u_b = np.empty(circ_b.size, dtype=np.int64), np.empty(circ_b.size)
    _locate_many(circ_a, th_a, comp_ptr, comp_start, comp_len, comp_a, u_a)
    _locate_many(circ_b, th_b, comp_ptr, comp_start, comp_len, comp_b, u_b)
    ax, ay = cx[circ_a] + cr[circ_a] * np.cos(th_a), cy[circ_a] + cr[circ_a] * np.sin(th_a)
    bx, by = cx[circ_b] + cr[circ_b] * np.cos(th_b), cy[circ_b] + cr[circ_b] * np.sin(th_b)
    blocked = np.ones(circ_a.size, dtype=np.bool_)
    free = (comp_a >= 0) & (comp_b >= 0)
    sub = np.flatnonzero(free)
    out = np.empty(sub.size, dtype=np.bool_)
    _segments_blocked(ax[sub], ay[sub], bx[sub], by[sub], circ_a[sub], circ_b[sub],
                      cx, cy, cr, out)
    blocked[sub] = out
    vis = ~blocked
    s = int(vis.sum())
    node_circle = np.concatenate([circ_a[vis], circ_b[vis]])
    node_comp = np.concatenate([comp_a[vis], comp_b[vis]])
    node_u = np.concatenate([u_a[vis], u_b[vis]])
    node_x = np.concatenate([ax[vis], bx[vis]])
    node_y = np.concatenate([ay[vis], by[vis]])
    length = np.hypot(bx[vis] - ax[vis], by[vis] - ay[vis])
    perm = np.lexsort((node_u, node_comp))
    rank = np.empty_like(perm)
    rank[perm] = np.arange(perm.size)
    node_circle, node_comp = node_circle[perm], node_comp[perm]
    node_u, node_x, node_y = node_u[perm], node_x[perm], node_y[perm]
    node_ptr = np.searchsorted(node_comp, np.arange(comp_start.size + 1)).astype(np.int64)
    src = [rank[:s], rank[s:]]
    dst = [rank[s:], rank[:s]]
    wgt = [length, length]
    for k in range(comp_start.size):
        lo, hi = node_ptr[k], node_ptr[k + 1]
        if hi - lo < 2:
            continue
        a = np.arange(lo, hi - 1)
        w = (node_u[a + 1] - node_u[a]) * cr[node_circle[lo]]
        if comp_full[k]:
            a = np.append(a, hi - 1)
            w = np.append(w, (node_u[lo] + TWO_PI - node_u[hi - 1]) * cr[node_circle[lo]])
            b = np.append(np.arange(lo + 1, hi), lo)
        else:
            b = a + 1
        src += [a, b]
        dst += [b, a]
        wgt += [w, w]
    src_a, dst_a, wgt_a = np.concatenate(src), np.concatenate(dst), np.concatenate(wgt)
    by_src = np.argsort(src_a, kind="stable")
    adj_ptr = np.searchsorted(src_a[by_src], np.arange(perm.size + 1)).astype(np.int64)
    return (node_ptr, node_u, node_x, node_y, node_circle.astype(np.int64), adj_ptr,
            dst_a[by_src].astype(np.int64), wgt_a[by_src].astype(float))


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

    @classmethod
    def build(cls, targets, centers, radii, bounds, inflation: float,
              eager: bool = True) -> GuidanceField:
        """targets: (N, 2) m, inside bounds; centers: (M, 2) m; radii: (M,) m, >= 0;
        bounds: (2, 2) [[x0, x1], [y0, y1]] m; inflation: m added to every radius.
        eager: compute every target's distances now (predictable query time) rather than
        on the first query that needs them (cheaper rebuilds under limited sensing)."""
        t0 = time.perf_counter()
        targets = _as_array("targets", targets, (None, 2))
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
        (x0, x1), (y0, y1) = bounds
        if np.any((targets[:, 0] < x0) | (targets[:, 0] > x1) | (targets[:, 1] < y0)
                  | (targets[:, 1] > y1)):
            raise ValueError("targets: every target must lie inside bounds")
        key = _canonical(centers, radii)
        inflated = radii + float(inflation)
        kept = _clean_discs(centers, inflated, bounds)
        cx = np.ascontiguousarray(centers[kept, 0])
        cy = np.ascontiguousarray(centers[kept, 1])
        cr = np.ascontiguousarray(inflated[kept])
        arcs = _free_arcs(cx, cy, cr, bounds)
        graph = _tangent_graph(cx, cy, cr, *arcs)
        box = np.array([x0, x1, y0, y1])
        geom = (cx, cy, cr, box, *arcs, *graph)
        n, m, g = targets.shape[0], cx.size, graph[1].size
        state = (np.ascontiguousarray(targets[:, 0]), np.ascontiguousarray(targets[:, 1]),
                 np.empty((n, g)), np.full((n, m, SEED_SLOTS), -1, dtype=np.int64),
                 np.zeros((n, m, SEED_SLOTS)), np.zeros((n, m, SEED_SLOTS)),
                 np.full((n, m), np.inf), np.zeros(n, dtype=np.bool_))
        span = (x1 - x0) + (y1 - y0)
        unreachable = 8.0 * span + TWO_PI * float(cr.sum())
        field = cls(targets, bounds, float(inflation), key, geom, state, unreachable, 0.0)
        if eager:
            t1 = time.perf_counter()
            _solve_all(geom, state)
            field.solve_seconds = time.perf_counter() - t1
        field.build_seconds = time.perf_counter() - t0
        return field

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
        return value, np.angle(np.exp(1j * heading))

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
        return value, np.angle(np.exp(1j * heading))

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
