"""The guidance field's compiled kernels: the visibility graph of the inflated discs, its
shortest paths per target and the cost-to-go queries (`eospp.problem.guidance` is the
field built on them; its docstring states the geometry and the edge cases).

Over 600 lines on purpose: these are compiled kernels, and the hot helpers are inlined into
their callers (`_inlined`); numba's on-disk cache does not track inlining across files, so a
helper kept in another module could change without its callers being recompiled. Kept in one
file, a change to any of them invalidates the cache of all.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from eospp import portable
from eospp.kernels import compiled
from eospp.portable import acos_scalar, asin_scalar, atan2_scalar, cos_scalar, sin_scalar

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
# along the arc rad, x, y m, circle; edges in CSR: adj_ptr (G + 1,), adj_to, adj_w m; the
# discs' radii before inflation (M,) m, their hard cores.
(CX, CY, CR, BOX, COMP_PTR, COMP_START, COMP_LEN, COMP_FULL, NODE_PTR, NODE_U, NODE_X,
 NODE_Y, NODE_CIRCLE, ADJ_PTR, ADJ_TO, ADJ_W, CORE) = range(17)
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
    boundary (the target-inside-inflation rule), and further until a does when a lies
    deeper in it: a point of the same margin band sees q straight, as a point a hair
    outside q's circle does (a UAV 2e-5 m deeper than its target was charged three times
    the band's depth and sent out of it, and back, every other step: scale-1000-obstacles
    at 1 generation, two UAVs for about 70 steps). cx, cy, cr: (M,) centres and radii, m.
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
                r2 = min(q2, (kx - ax) ** 2 + (ky - ay) ** 2)
        fx, fy = kx - ax, ky - ay
        s = (fx * dx + fy * dy) * inv
        s = min(max(s, 0.0), 1.0)
        ex, ey = fx - s * dx, fy - s * dy
        if ex * ex + ey * ey < r2 * (1.0 - INSIDE_TOL):
            return True
    return False


@compiled
def _bitangents(a_idx, b_idx, phi, outer, inner, cx, cy, cr, comp_ptr, comp_start, comp_len,
                circ_a, circ_b, comp_a, comp_b, u_a, u_b, ax, ay, bx, by, length, w0, w1, n):
    """The visible bitangents of pairs of circles a < b (pair p: a_idx[p], b_idx[p],
    bearing phi[p] rad from a to b; outer[p], inner[p] the tangents' angles off it, nan
    where there are none): the outer ones at +outer, at -outer, the inner ones at +inner,
    at -inner, each group in pair order; visible when both ends lie on free arcs and the
    segment crosses no third disc. Of that work (4 P units: group g, pair p is unit g P + p)
    only units [w0, w1), so the graph can be built in slices. Writes each one's circles,
    arcs, positions along them (rad), ends (m) and length (m) from index n on; returns the
    count written so far. The bearings and angles come from numpy (its arctan2 and arccos
    differ from the C library's in the last bit)."""
    pairs = a_idx.size
    for unit in range(w0, w1):
        group, p = unit // pairs, unit % pairs
        crossing = group >= 2
        beta = inner[p] if crossing else outer[p]
        if not np.isfinite(beta):
            continue
        if group % 2 == 1:
            beta = -beta
        a, b = a_idx[p], b_idx[p]
        ta = (phi[p] + beta) % TWO_PI
        tb = (phi[p] + beta + (math.pi if crossing else 0.0)) % TWO_PI
        ka, ua = _locate(a, ta, comp_ptr, comp_start, comp_len)
        kb, ub = _locate(b, tb, comp_ptr, comp_start, comp_len)
        if ka < 0 or kb < 0:
            continue
        x0, y0 = cx[a] + cr[a] * cos_scalar(ta), cy[a] + cr[a] * sin_scalar(ta)
        x1, y1 = cx[b] + cr[b] * cos_scalar(tb), cy[b] + cr[b] * sin_scalar(tb)
        dx, dy = x1 - x0, y1 - y0
        dd = dx * dx + dy * dy
        inv = 1.0 / dd if dd > 0.0 else 0.0
        blocked = False
        for k in range(cx.size):
            if k in (a, b):
                continue
            fx, fy = cx[k] - x0, cy[k] - y0
            t = min(max((fx * dx + fy * dy) * inv, 0.0), 1.0)
            ex, ey = fx - t * dx, fy - t * dy
            if ex * ex + ey * ey < cr[k] * cr[k] * (1.0 - INSIDE_TOL):
                blocked = True
                break
        if blocked:
            continue
        circ_a[n], circ_b[n], comp_a[n], comp_b[n] = a, b, ka, kb
        u_a[n], u_b[n], ax[n], ay[n], bx[n], by[n] = ua, ub, x0, y0, x1, y1
        length[n] = math.hypot(x1 - x0, y1 - y0)
        n += 1
    return n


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
    theta = atan2_scalar(dy, dx) if dx != 0.0 or dy != 0.0 else 0.0
    n = 0
    k, _ = _locate(j, theta, comp_ptr, comp_start, comp_len)
    if k >= 0:
        xs[n], ys[n] = cx[j] + r * cos_scalar(theta), cy[j] + r * sin_scalar(theta)
        n += 1
    for k in range(comp_ptr[j], comp_ptr[j + 1]):
        if comp_full[k] or n + 2 > xs.size:
            continue
        for end in (comp_start[k], comp_start[k] + comp_len[k]):
            xs[n], ys[n] = cx[j] + r * cos_scalar(end), cy[j] + r * sin_scalar(end)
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
        phi = atan2_scalar(dy, dx) if d2 > 0.0 else 0.0
        if d2 < r * r * (1.0 - INSIDE_TOL):
            # the target is inside this disc: reachable from the disc's exits
            n = _exit_points(qx, qy, c, geom, xs, ys)
            best, bx, by = np.inf, 0.0, 0.0
            for e in range(n):
                v = math.hypot(xs[e] - qx, ys[e] - qy)
                if v < best:
                    best, bx, by = v, xs[e], ys[e]
            if best < np.inf:
                _add_seed(i, c, 2, atan2_scalar(by - cy[c], bx - cx[c]), best, geom, state)
            continue
        d = math.sqrt(d2)
        beta = acos_scalar(min(r / d, 1.0))
        for slot in range(2):
            theta = phi + beta if slot == 0 else phi - beta
            px, py = cx[c] + r * cos_scalar(theta), cy[c] + r * sin_scalar(theta)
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
        phi, beta = atan2_scalar(dy, dx), acos_scalar(r / d)
        turn = asin_scalar(min(reach / d, 1.0)) + reach * r / (near * math.sqrt(near**2 - r * r))
        shift = max(reach, r * turn)
        for slot in range(2):
            theta = phi + beta if slot == 0 else phi - beta
            ax, ay = cx[c] + r * cos_scalar(theta), cy[c] + r * sin_scalar(theta)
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
    phi = atan2_scalar(dy, dx) if d > 0.0 else 0.0
    on_circle = d <= r * (1.0 + ON_CIRCLE)
    beta = 0.0 if on_circle else acos_scalar(r / d)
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
        ax, ay = cx[c] + r * cos_scalar(theta), cy[c] + r * sin_scalar(theta)
        leg = math.hypot(ax - px, ay - py)
        v = leg + arc_value
        if v < best and not _segment_blocked(px, py, ax, ay, c, 0.0, 0.0, False, cx, cy, cr):
            best, heading = v, atan2_scalar(ay - py, ax - px)
    return best, heading


@compiled  # not inlined: it is called from three places, each a copy of its inlined callees
def _free_value(px, py, i, hint, geom, state, lower, done, hidden, use_hidden):
    """Cost-to-go of target i from a free point p whose segment to the target is blocked:
    best tangent anchor, circles in order of lower bound. Returns (value, heading, circle);
    value inf when no anchor reaches the target. lower, done: (M,) scratch; hidden: (M, 2)
    tangents certified hidden from p, used if use_hidden."""
    cx, cy, cr, dmin = geom[CX], geom[CY], geom[CR], state[DMIN]
    m = cx.size
    best, heading, winner = np.inf, 0.0, -1
    for c in range(m):
        d = math.hypot(px - cx[c], py - cy[c])
        lower[c] = max(d - cr[c], 0.0) + dmin[i, c]
        done[c] = c == hint or (use_hidden and hidden[c, 0] and hidden[c, 1])
    c = hint  # the hint first, then the circles in order of lower bound; one call site of
    while True:  # the inlined `_anchors` (each inlined copy costs seconds of compilation)
        if c < 0:
            lo = best
            for k in range(m):
                if not done[k] and lower[k] < lo:
                    c, lo = k, lower[k]
            if c < 0:
                break
            done[c] = True
        b, h = _anchors(px, py, i, c, best, heading, geom, state, hidden, use_hidden)
        if b < best:
            best, heading, winner = b, h, c
        c = -1
    return best, heading, winner


@_inlined
def _exit_value(px, py, i, hint, geom, state, lower, done, hidden):
    """Cost-to-go from a point on a circle (an exit): direct if the target is in sight."""
    tx, ty = state[TX], state[TY]
    cx, cy, cr = geom[CX], geom[CY], geom[CR]
    qx, qy = tx[i], ty[i]
    if not _segment_blocked(px, py, qx, qy, -1, qx, qy, True, cx, cy, cr):
        return math.hypot(qx - px, qy - py), atan2_scalar(qy - py, qx - px), -1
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
        # An exit whose straight way from p crosses a disc's hard core (its radius before
        # inflation; a core holding p shrunk to p) is no way out: from a wall's margin band
        # the ends of the wall disc's far arcs lie beyond the wall. Such exits count only
        # when no exit is clear.
        core = geom[CORE]
        value, heading, winner = np.inf, 0.0, -1
        for clear in (True, False):
            for j in range(m):
                if (px - cx[j]) ** 2 + (py - cy[j]) ** 2 >= cr[j] * cr[j] * (1.0 - INSIDE_TOL):
                    continue
                n = _exit_points(px, py, j, geom, xs, ys)
                for e in range(n):
                    leg = INSIDE_SLOPE * math.hypot(xs[e] - px, ys[e] - py)
                    if leg >= value:
                        continue
                    if clear and _segment_blocked(px, py, xs[e], ys[e], -1, px, py, True,
                                                  cx, cy, core):
                        continue
                    v, _, _ = _exit_value(xs[e], ys[e], i, -1, geom, state, lower, done,
                                          hidden)
                    if leg + v < value:
                        value, heading = leg + v, atan2_scalar(ys[e] - py, xs[e] - px)
            if value < np.inf:
                break
    if value == np.inf:
        qx, qy = tx[i], ty[i]
        return (math.hypot(qx - px, qy - py) + unreachable, atan2_scalar(qy - py, qx - px), -1)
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
                cost, head = INSIDE_SLOPE * math.hypot(bx - x, by - y), atan2_scalar(by - y, bx - x)
                x, y = bx, by
                blocked = _segment_blocked(x, y, qx, qy, -1, qx, qy, True, cx, cy, cr)
            else:
                blocked = _segment_blocked(x, y, qx, qy, -1, qx, qy, True,
                                           near_x[:near], near_y[:near], near_r[:near])
            if not blocked:
                v = math.hypot(qx - x, qy - y)
                h = atan2_scalar(qy - y, qx - x) if want_heading else 0.0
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


@compiled
def _solve_some(index, geom, state):
    ready = state[READY]
    for i in index:
        if not ready[i]:
            _solve(i, geom, state)


# -- the shared graph (numpy around compiled loops; M is small) ----------------------------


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


@_inlined
def _hypot(x, y):
    """CPython's math.hypot(x, y) (its `vector_norm`: correctly rounded, where the C
    library's hypot, numba's, is off by an ulp for about 1 pair in 160), so the free arcs
    are bit for bit those that math.hypot in Python gives. The squares' rounding
    errors are exact by Dekker's splitting (CPython takes them from an fma)."""
    x, y = abs(x), abs(y)
    big = max(x, y)
    if math.isinf(big):
        return big
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if big == 0.0:
        return big
    _, e = math.frexp(big)
    if e < -1023:  # subnormal: CPython rescales; no disc geometry comes near it
        return math.sqrt(x * x + y * y)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x * scale, y * scale):
        hi_v, lo_v = _split(v)
        z = v * v
        err = ((hi_v * hi_v - z) + hi_v * lo_v + lo_v * hi_v) + lo_v * lo_v
        s = csum + z
        frac2 += (csum - s) + z
        csum = s
        frac1 += err
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi_h, lo_h = _split(h)
    z = -h * h
    err = ((-hi_h * hi_h - z) - hi_h * lo_h - lo_h * hi_h) - lo_h * lo_h
    s = csum + z
    frac2 += (csum - s) + z
    csum = s
    frac1 += err
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


@_inlined
def _split(v):
    """Veltkamp's split of v into two halves of 26 bits: v = hi + lo exactly."""
    c = 134217729.0 * v  # 2^27 + 1
    hi = c - (c - v)
    return hi, v - hi


@compiled
def _circle_arcs(cx, cy, cr, box, comp_ptr, starts, lengths, fulls):
    """Free arcs of every circle (see `_free_arcs`), into comp_ptr (M+1,) and starts,
    lengths, fulls (cap,), cap at least the arcs' count; returns that count."""
    m = cx.size
    x0, x1, y0, y1 = box[0], box[1], box[2], box[3]
    phis, halves = np.empty(m + 4), np.empty(m + 4)  # blocked: (centre angle, half width)
    lo_s, hi_s = np.empty(2 * (m + 4)), np.empty(2 * (m + 4))
    m_lo, m_hi = np.empty(2 * (m + 4)), np.empty(2 * (m + 4))
    edges = ((1.0, 0.0, x1), (-1.0, 0.0, -x0), (0.0, 1.0, y1), (0.0, -1.0, -y0))
    n_out = 0
    comp_ptr[0] = 0
    for c in range(m):
        nb = 0
        for nx, ny, h in edges:
            b = (h - (nx * cx[c] + ny * cy[c])) / cr[c]
            if b < 1.0:
                phis[nb], halves[nb] = atan2_scalar(ny, nx), acos_scalar(max(b, -1.0))
                nb += 1
        for k in range(m):
            if k == c:
                continue
            d = _hypot(cx[k] - cx[c], cy[k] - cy[c])
            if d >= cr[c] + cr[k] or d == 0.0:
                continue
            b = (cr[c] ** 2 + d * d - cr[k] ** 2) / (2.0 * cr[c] * d)
            if b < 1.0:
                phis[nb] = atan2_scalar(cy[k] - cy[c], cx[k] - cx[c])
                halves[nb] = acos_scalar(max(b, -1.0))
                nb += 1
        ni = 0
        for j in range(nb):
            phi, half = phis[j], halves[j]
            if half >= math.pi:
                lo_s[0], hi_s[0], ni = 0.0, TWO_PI, 1
                break
            lo = (phi - half) % TWO_PI
            hi = lo + 2.0 * half
            if hi > TWO_PI:
                lo_s[ni], hi_s[ni], lo_s[ni + 1], hi_s[ni + 1] = lo, TWO_PI, 0.0, hi - TWO_PI
                ni += 2
            else:
                lo_s[ni], hi_s[ni] = lo, hi
                ni += 1
        # merged in order of start (the merge of equal starts does not depend on order)
        order = np.argsort(lo_s[:ni])
        nm = 0
        for j in order:
            lo, hi = lo_s[j], hi_s[j]
            if nm > 0 and lo <= m_hi[nm - 1]:
                m_hi[nm - 1] = max(m_hi[nm - 1], hi)
            else:
                m_lo[nm], m_hi[nm] = lo, hi
                nm += 1
        if nm == 0:
            starts[n_out], lengths[n_out], fulls[n_out] = 0.0, TWO_PI, True
            n_out += 1
        else:
            for j in range(nm):
                # the gaps between merged intervals, the last one round to the first
                lo = m_hi[j]
                hi = m_lo[j + 1] if j + 1 < nm else m_lo[0] + TWO_PI
                if hi - lo > 0.0:
                    starts[n_out], lengths[n_out], fulls[n_out] = lo % TWO_PI, hi - lo, False
                    n_out += 1
        comp_ptr[c + 1] = n_out
    return n_out


def _free_arcs(cx, cy, cr, bounds):
    """Free arcs of every circle: comp_ptr (M+1,), start (C,) rad in [0, 2pi), length (C,)
    rad, full (C,) bool. An arc is blocked inside another disc or outside the box.
    Compiled (`_circle_arcs`); a circle has at most one arc per blocking interval, so
    2 (4 + its overlapping discs) bounds its count."""
    m = cx.size
    (x0, x1), (y0, y1) = bounds
    near = np.hypot(cx[:, None] - cx[None, :], cy[:, None] - cy[None, :]) \
        <= (cr[:, None] + cr[None, :]) * (1.0 + 1e-6)
    cap = int(2 * (4 * m + near.sum())) + 1
    comp_ptr = np.empty(m + 1, dtype=np.int64)
    starts, lengths, fulls = np.empty(cap), np.empty(cap), np.empty(cap, dtype=np.bool_)
    n = _circle_arcs(cx, cy, cr, np.array([x0, x1, y0, y1], dtype=float), comp_ptr, starts,
                     lengths, fulls)
    return comp_ptr, starts[:n].copy(), lengths[:n].copy(), fulls[:n].copy()


class GraphWork:
    """The tangent graph's work in slices: `advance(k)` tests the next k of its `units`
    bitangent candidates (4 a pair of circles, each against every circle: the O(M^3)
    part), `graph()` assembles the graph once every unit is done, the same arrays as in
    one go (the units run in the one-go order)."""

    def __init__(self, cx, cy, cr, comp_ptr, comp_start, comp_len, comp_full):
        self.circles, self.arcs = (cx, cy, cr), (comp_ptr, comp_start, comp_len, comp_full)
        a_idx, b_idx = np.triu_indices(cx.size, k=1)
        dx, dy = cx[b_idx] - cx[a_idx], cy[b_idx] - cy[a_idx]
        d = np.hypot(dx, dy)
        self.phi = portable.arctan2(dy, dx)
        ra, rb = cr[a_idx], cr[b_idx]
        with np.errstate(invalid="ignore"):
            self.outer = portable.arccos((ra - rb) / d)  # nan: one circle contains the other
            self.inner = portable.arccos((ra + rb) / d)  # nan where the circles overlap
        self.a_idx, self.b_idx = a_idx.astype(np.int64), b_idx.astype(np.int64)
        cap = 4 * a_idx.size
        self.units = cap  # bitangent candidates
        self.out = (np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
                    np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
                    *(np.empty(cap) for _ in range(7)))  # circ_a, circ_b, comp_a, comp_b,
        # u_a, u_b, ax, ay, bx, by, length
        self.done = 0  # units done
        self.visible = 0  # visible bitangents found

    def advance(self, units: int) -> bool:
        """Test the next `units` candidates; True when every one is done."""
        w1 = min(self.done + max(int(units), 0), self.units)
        cx, cy, cr = self.circles
        comp_ptr, comp_start, comp_len, _ = self.arcs
        self.visible = _bitangents(self.a_idx, self.b_idx, self.phi, self.outer, self.inner,
                                   cx, cy, cr, comp_ptr, comp_start, comp_len, *self.out,
                                   self.done, w1, self.visible)
        self.done = w1
        return self.done == self.units

    def graph(self):
        """The graph's arrays (as `_tangent_graph` returns them); every unit done."""
        if self.done < self.units:
            raise ValueError(f"graph: {self.units - self.done} of {self.units} units to go")
        cr = self.circles[2]
        comp_start, comp_full = self.arcs[1], self.arcs[3]
        s = self.visible
        circ_a, circ_b, comp_a, comp_b, u_a, u_b, ax, ay, bx, by, length = self.out
        vis = slice(0, s)
        node_circle = np.concatenate([circ_a[vis], circ_b[vis]])
        node_comp = np.concatenate([comp_a[vis], comp_b[vis]])
        node_u = np.concatenate([u_a[vis], u_b[vis]])
        node_x = np.concatenate([ax[vis], bx[vis]])
        node_y = np.concatenate([ay[vis], by[vis]])
        length = length[vis]
        perm = np.lexsort((node_u, node_comp))
        rank = np.empty_like(perm)
        rank[perm] = np.arange(perm.size)
        node_circle, node_comp = node_circle[perm], node_comp[perm]
        node_u, node_x, node_y = node_u[perm], node_x[perm], node_y[perm]
        node_ptr = np.searchsorted(node_comp, np.arange(comp_start.size + 1)).astype(np.int64)
        g = perm.size
        n_edges = 2 * s + 2 * int(np.maximum(np.diff(node_ptr) - 1, 0).sum()) \
            + 2 * int((comp_full & (np.diff(node_ptr) >= 2)).sum())
        adj_ptr = np.zeros(g + 1, dtype=np.int64)
        adj_to, adj_w = np.empty(n_edges, dtype=np.int64), np.empty(n_edges)
        _graph_edges(rank[:s], rank[s:], length, node_ptr, node_u, node_circle.astype(np.int64),
                     cr, comp_full, adj_ptr, adj_to, adj_w)
        return (node_ptr, node_u, node_x, node_y, node_circle.astype(np.int64), adj_ptr, adj_to,
                adj_w)


@compiled
def _arc_edge(k, e, node_ptr, node_u, node_circle, cr):
    """Edge e of free arc k's forward run (lo -> lo + 1, ..., and on a full circle the
    last node round to the first): (from, to, length m)."""
    lo, hi = node_ptr[k], node_ptr[k + 1]
    r = cr[node_circle[lo]]
    if lo + e + 1 < hi:
        return lo + e, lo + e + 1, (node_u[lo + e + 1] - node_u[lo + e]) * r
    return hi - 1, lo, (node_u[lo] + TWO_PI - node_u[hi - 1]) * r


@compiled
def _graph_edges(tangent_a, tangent_b, length, node_ptr, node_u, node_circle, cr, comp_full,
                 adj_ptr, adj_to, adj_w):
    """The CSR graph of the visible bitangents (a -> b, then b -> a) and, arc by arc, the
    arcs between consecutive nodes (forward, then backward), each node's edges in that
    order (a stable sort by source). adj_ptr (G + 1,) zeros; adj_to, adj_w (E,)."""
    s = tangent_a.size
    arcs = comp_full.size
    runs = np.zeros(arcs, dtype=np.int64)  # forward edges of each arc
    for k in range(arcs):
        nodes = node_ptr[k + 1] - node_ptr[k]
        if nodes >= 2:
            runs[k] = nodes if comp_full[k] else nodes - 1
    for pass_ in range(2):  # count the edges of each node, then place them
        if pass_ == 1:
            for v in range(adj_ptr.size - 1):
                adj_ptr[v + 1] += adj_ptr[v]
            fill = adj_ptr[:-1].copy()
        for e in range(2 * s):
            a, b = (tangent_a[e], tangent_b[e]) if e < s else (tangent_b[e - s],
                                                               tangent_a[e - s])
            if pass_ == 0:
                adj_ptr[a + 1] += 1
            else:
                adj_to[fill[a]], adj_w[fill[a]] = b, length[e % s]
                fill[a] += 1
        for k in range(arcs):
            for direction in range(2):
                for e in range(runs[k]):
                    a, b, w = _arc_edge(k, e, node_ptr, node_u, node_circle, cr)
                    if direction == 1:
                        a, b = b, a
                    if pass_ == 0:
                        adj_ptr[a + 1] += 1
                    else:
                        adj_to[fill[a]], adj_w[fill[a]] = b, w
                        fill[a] += 1
