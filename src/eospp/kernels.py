"""Compiled inner loops of the ES generation and the step fitness (numba, nopython).

At N = 9 a generation is a few thousand floating-point operations spread over some fifty
numpy calls, so the per-call cost, not the arithmetic, set the pace. These kernels
do the same arithmetic in loops compiled by numba, operation for operation: the random
draws are numpy's (the caller draws them), sums follow numpy's pairwise summation, and
exp, log1p, sin and cos are eospp.portable's (the same results on every CPU, in the kernels
and between them). So a seed gives the same trajectory, bit for bit, as the numpy
formulation (tests/test_golden.py, tests/test_kernels.py), on any machine.

Every kernel is compiled once per machine (`cache=True`, stored next to this file) and
`warm_up` loads those of a dimension, so the first planning step does not pay for
compilation (and a 2D run never compiles the 3D ones).
Kernels take plain arrays, write into arrays the caller allocates and return nothing:
numba boxes a returned array, and unboxes a Generator, through Python callbacks, and a
Ctrl-C landing in one crashes the process instead of raising KeyboardInterrupt (seen as
exit −11 when interrupting runs early; tests/test_interrupt.py guards it). So the random
draws are numpy's own calls.

Over 600 lines on purpose: these are compiled kernels that call one another, and numba
compiles a callee into its caller's cached machine code; its on-disk cache checks only the
caller's own file, so a helper kept in another module could change without its callers being
recompiled. Kept in one file, a change to any kernel invalidates the cache of all. (The
`eospp.portable` functions they call are the one dependency outside: after changing that
module, delete the ``*.nbi``/``*.nbc`` cache files.)
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from eospp.portable import exp_contiguous, exp_scalar, log1p_contiguous, sincos

TWO_PI = 2.0 * math.pi
TINY = np.finfo(float).tiny  # smallest normal float64 (as eospp.geometry.distance)
P_MIN = 1e-12  # floor of the geometric parameter p (see es.geometric_difference)
PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE


def compiled(function):
    """numba's nopython compilation with numpy's error model (a division by zero gives inf
    or nan, as numpy does, and needs no check that would keep loops from vectorising),
    cached on disk; compiled per process when no cache location is writable (numba then
    refuses cache=True with a RuntimeError: a read-only install without a home directory)."""
    try:
        return njit(cache=True, error_model="numpy")(function)
    except RuntimeError:
        return njit(error_model="numpy")(function)


@compiled
def _block_sum(a: np.ndarray, start: int, n: int) -> float:
    """a[start:start + n].sum() for n <= 128, as numpy's pairwise_sum leaf: a plain loop
    below eight elements, else eight running sums combined in a fixed tree."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        b = start + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@compiled
def pairwise_sum(a: np.ndarray, start: int, n: int) -> float:
    """a[start:start + n].sum() as numpy adds a contiguous row (the same number, up to the
    sign of a zero sum): pairwise summation, splitting rows longer than 128 into halves
    (the first a multiple of 8) until they fit.

    Written without recursion (numba's on-disk cache does not reload recursive functions
    safely): a post-order walk of the split tree on explicit stacks; float addition is
    commutative, so only the tree decides the result.
    """
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, start, n)
    node_start = np.empty(256, dtype=np.int64)
    node_size = np.empty(256, dtype=np.int64)
    node_open = np.zeros(256, dtype=np.bool_)
    values = np.empty(256)
    top, n_values = 0, 0
    node_start[0], node_size[0] = start, n
    while top >= 0:
        s, m = node_start[top], node_size[top]
        if m <= PAIRWISE_BLOCK:
            values[n_values] = _block_sum(a, s, m)
            n_values += 1
            top -= 1
        elif node_open[top]:
            n_values -= 1
            values[n_values - 1] += values[n_values]
            node_open[top] = False
            top -= 1
        else:
            node_open[top] = True
            half = m // 2
            half -= half % 8
            node_start[top + 1], node_size[top + 1] = s + half, m - half
            node_start[top + 2], node_size[top + 2] = s, half
            node_open[top + 1] = node_open[top + 2] = False
            top += 2
    return values[0]


# -- ES generation: selection, crossover, mutation of the real and the integer genes ----


# Rows of the (8, λ, N) work array of a generation (`MixedIntegerES.draw`, then the kernels).
HEADINGS, ZETA, SIGMA, LOG_SIGMA_FACTOR, LOG_ZETA_FACTOR, Z_HEADING, U_G1, U_G2 = range(8)


@compiled
def _winners(entrants, c, tournament, mu):
    """Child c's two parents: the best (lowest rank) entrant of each of its two
    tournaments; IndexError for an entrant that is not one of the mu parents."""
    a = entrants[0, c, 0]
    b = entrants[1, c, 0]
    for k in range(1, tournament):
        a = min(a, entrants[0, c, k])
        b = min(b, entrants[1, c, k])
    if a < 0 or b < 0 or max(a, b) >= mu:
        raise IndexError("a tournament entrant is not a parent")
    return a, b


@compiled
def select_and_recombine(entrants, u, z, p_levels, p_headings, p_zeta, p_sigma, weight,
                         crossover_rate, gamma, gamma_local, levels, work):
    """Tournament selection and crossover from a generation's random draws.

    entrants: (2, λ, t) int, tournament entrants; u: (2λ + 2λN,) uniforms for crossover
    per child, then level and heading masks per gene (the mutation uniforms per child
    follow; not used here); z: (2λ + 3λN,) normals for the heading step size (global,
    local), the heading, the level step size (global, local). Parents are sorted best
    first, so a tournament's winner is its smallest index.
    Writes the recombined levels (λ, N) int and rows HEADINGS, ZETA, SIGMA (recombined),
    the arguments of the two log-normal step-size factors (`mutate_real` applies exp) and
    the heading normals of work (8, λ, N); the caller fills U_G1, U_G2.
    """
    mu, n = p_levels.shape
    lam, tournament = entrants.shape[1], entrants.shape[2]
    ln = lam * n
    # No bounds checks in compiled code: shapes that do not fit would read past the arrays.
    if (tournament < 1 or p_headings.shape != p_levels.shape
            or p_zeta.shape != p_levels.shape or p_sigma.shape != p_levels.shape
            or levels.shape != (lam, n) or work.shape != (8, lam, n)
            or u.size < lam + 2 * ln or z.size < 2 * lam + 3 * ln):
        raise ValueError("select_and_recombine: array shapes do not fit together")
    always = crossover_rate >= 1.0
    for c in range(lam):
        a, b = _winners(entrants, c, tournament, mu)
        keep_a = not (always or u[c] < crossover_rate)  # no crossover: first parent's genes
        w = 0.0 if keep_a else weight
        for i in range(n):
            g = c * n + i
            # Both parents' genes are loaded first, so the choice compiles to a select
            # rather than a branch that a fair coin would mispredict half the time.
            level_a, level_b = p_levels[a, i], p_levels[b, i]
            heading_a, heading_b = p_headings[a, i], p_headings[b, i]
            levels[c, i] = level_a if keep_a | (u[lam + g] < 0.5) else level_b
            work[HEADINGS, c, i] = heading_a if keep_a | (u[lam + ln + g] < 0.5) else heading_b
            work[ZETA, c, i] = (1.0 - w) * p_zeta[a, i] + w * p_zeta[b, i]
            work[SIGMA, c, i] = (1.0 - w) * p_sigma[a, i] + w * p_sigma[b, i]
            work[LOG_SIGMA_FACTOR, c, i] = gamma_local * z[lam + g] + gamma * z[c]
            work[LOG_ZETA_FACTOR, c, i] = (gamma_local * z[2 * lam + 2 * ln + g]
                                           + gamma * z[lam + 2 * ln + c])
            work[Z_HEADING, c, i] = z[lam + ln + g]


@compiled
def wrap_angle(x: float) -> float:
    """x mod 2π in [0, 2π) as numpy's float mod computes it (fmod, then + 2π where
    negative); a result that rounds up to 2π is 0.

    fmod is exact, and so is x ∓ 2π for 2π <= x < 4π and −4π < x < −2π (Sterbenz), so
    within (−4π, 4π), where mutated headings almost always are, the cheap form is the same
    number.
    """
    if -TWO_PI < x < TWO_PI:
        r = x
    elif TWO_PI <= x < 2.0 * TWO_PI:
        r = x - TWO_PI
    elif -2.0 * TWO_PI < x < -TWO_PI:
        r = x + TWO_PI
    else:
        r = np.fmod(x, TWO_PI)
    if r < 0.0:
        r += TWO_PI
    if r >= TWO_PI:
        r = 0.0
    return r


@compiled
def geometric_log_arguments(zeta, n_genes, u, out):
    """Arguments of the three log1p of the MIES integer step (docs/model.md, The ES) into out (3,
    S): ln(1 − p) = log1p(a − 1), a = (ζ/n) / (1 + √(1 + (ζ/n)²)), p floored at P_MIN; and
    log1p(−u) for G1 and G2. zeta: (S,) float; u: (2, S) float in [0, 1)."""
    for g in range(zeta.size):
        s = zeta[g] / n_genes
        a = s / (1.0 + math.sqrt(1.0 + s * s))
        out[0, g] = min(a - 1.0, -P_MIN)
        out[1, g] = -u[0, g]
        out[2, g] = -u[1, g]


@compiled
def geometric_steps(arguments, out):
    """G1 − G2 = ⌊log1p(−u1) / ln(1−p)⌋ − ⌊log1p(−u2) / ln(1−p)⌋ from the log1p arguments
    (3, S) (C-contiguous) into out (S,) int."""
    logs = np.empty_like(arguments)
    log1p_contiguous(arguments.reshape(arguments.size), logs.reshape(logs.size))
    for g in range(logs.shape[1]):
        out[g] = np.int64(np.floor(logs[1, g] / logs[0, g])
                          - np.floor(logs[2, g] / logs[0, g]))


@compiled
def mutate_real(work, n_genes, sigma_max, new, logs):
    """Self-adaptive mutation of the real part, and the integer part up to its log1p.

    work: from `select_and_recombine` (the factors' logarithms, exponentiated here). Writes the
    mutated sigma, headings (wrapped into [0, 2π)) and zeta into new (3, λ, N), and the
    log1p arguments of the geometric difference into logs (3, λ·N).
    """
    lam, n = work.shape[1], work.shape[2]
    factors = work[LOG_SIGMA_FACTOR:LOG_ZETA_FACTOR + 1].reshape(2 * lam * n)
    exp_contiguous(factors, factors)  # the log-normal factors of both step sizes
    for c in range(lam):
        for i in range(n):
            s = min(work[LOG_SIGMA_FACTOR, c, i] * work[SIGMA, c, i], sigma_max)
            new[0, c, i] = s
            new[1, c, i] = wrap_angle(work[HEADINGS, c, i] + s * work[Z_HEADING, c, i])
            new[2, c, i] = max(work[LOG_ZETA_FACTOR, c, i] * work[ZETA, c, i], 1.0)
    geometric_log_arguments(new[2].reshape(lam * n), n_genes,
                            work[U_G1:].reshape((2, lam * n)), logs)


HALF_PI = 0.5 * math.pi


@compiled
def reflect_elevation(x: float) -> float:
    """x reflected into [−π/2, π/2] at both ends (period 2π), as
    `eospp.optimizers.es.reflect_elevations`."""
    y = np.fmod(x + HALF_PI, TWO_PI)
    if y < 0.0:
        y += TWO_PI
    if y > math.pi:
        y = TWO_PI - y
    return min(max(y - HALF_PI, -HALF_PI), HALF_PI)


@compiled
def recombine_mutate_elevations(entrants, u, coin, z, p_elevations, p_sigma, weight,
                                crossover_rate, gamma, gamma_local, sigma_max, new, old):
    """The 3D elevation gene of λ offspring (`MixedIntegerES._elevations`): the tournament
    winners and crossover decision per child of `select_and_recombine` (entrants, u), a
    fair coin per gene (coin (λ, N) uniforms), the whole arithmetic crossover of the step
    size, its log-normal self-adaptation and a Gaussian step reflected into [−π/2, π/2]
    (z: λ global, λN local, λN step normals). Writes the mutated elevations and step sizes
    into new (2, λ, N), the recombined ones into old (2, λ, N)."""
    mu, n = p_elevations.shape
    lam, tournament = entrants.shape[1], entrants.shape[2]
    ln = lam * n
    if (tournament < 1 or p_sigma.shape != p_elevations.shape or coin.shape != (lam, n)
            or z.size < lam + 2 * ln or u.size < lam or new.shape != (2, lam, n)
            or old.shape != (2, lam, n)):
        raise ValueError("recombine_mutate_elevations: array shapes do not fit together")
    always = crossover_rate >= 1.0
    for c in range(lam):
        a, b = _winners(entrants, c, tournament, mu)
        keep_a = not (always or u[c] < crossover_rate)
        w = 0.0 if keep_a else weight
        for i in range(n):
            g = c * n + i
            phi = p_elevations[a, i] if keep_a or coin[c, i] < 0.5 else p_elevations[b, i]
            sigma = (1.0 - w) * p_sigma[a, i] + w * p_sigma[b, i]
            old[0, c, i] = phi
            old[1, c, i] = sigma
            s = min(exp_scalar(gamma_local * z[lam + g] + gamma * z[c]) * sigma, sigma_max)
            new[1, c, i] = s
            new[0, c, i] = reflect_elevation(phi + s * z[lam + ln + g])


@compiled
def mutate_levels(levels, logs, table, out):
    """levels + G1 − G2 (from `mutate_real`'s log1p arguments), reflected into the level
    range through the residue table, into out (λ, N) int."""
    lam, n = levels.shape
    steps = np.empty(lam * n, dtype=np.int64)
    geometric_steps(logs, steps)
    period = table.size
    for c in range(lam):
        for i in range(n):
            out[c, i] = table[(levels[c, i] + steps[c * n + i]) % period]


@compiled
def _after(a: float, b: float) -> bool:
    """Whether a sorts strictly after b in numpy's order: NaN after every number."""
    return a > b or (a != a and b == b)


@compiled
def _stable_argsort(key, out, spare):
    """out[:] = numpy's argsort(key, kind="stable"): a bottom-up merge sort of indices, equal
    keys kept in index order, NaN last. spare: (n,) intp scratch. A few lines of loops
    compile in a fraction of numba's generic argsort."""
    n = key.size
    for i in range(n):
        out[i] = i
    width, in_out = 1, True
    while width < n:
        src, dst = (out, spare) if in_out else (spare, out)
        for lo in range(0, n, 2 * width):
            mid, hi = min(lo + width, n), min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                if i < mid and (j >= hi or not _after(key[src[i]], key[src[j]])):
                    dst[k] = src[i]
                    i += 1
                else:
                    dst[k] = src[j]
                    j += 1
        in_out = not in_out
        width *= 2
    if not in_out:
        out[:] = spare


@compiled
def deb_order(log_fitness, violation, out):
    """Indices best first into out: feasible by fitness, then infeasible by violation, ties
    in violation by fitness (stable, as numpy's argsort(kind="stable") and lexsort)."""
    n = log_fitness.size
    by_fitness, spare = np.empty(n, dtype=np.intp), np.empty(n, dtype=np.intp)
    _stable_argsort(log_fitness, by_fitness, spare)
    any_violation = False
    for v in violation:
        if v > 0.0:
            any_violation = True
            break
    if not any_violation:
        out[:] = by_fitness
        return
    v_sorted = np.empty(n)
    for i in range(n):
        v = violation[by_fitness[i]]
        v_sorted[i] = v if v != v or v > 0.0 else 0.0  # np.maximum(v, 0.0): NaN stays NaN
    by_violation = np.empty(n, dtype=np.intp)
    _stable_argsort(v_sorted, by_violation, spare)
    for i in range(n):
        out[i] = by_fitness[by_violation[i]]


# -- the step problem (paper §III-A; docs/model.md, The problem) ----------------------


@compiled
def _pair_sums(v, lack, warn_sq, kp, k_all):
    """v (the workspace excess) plus the pair terms' violation, and their penalty: the UAV
    pairs (the first kp) and then the obstacle terms, each block summed on its own
    (numpy's pairwise order) and added in that order, as the definition adds them."""
    pen = 0.0
    if kp:
        v += pairwise_sum(lack, 0, kp)
        pen = pairwise_sum(warn_sq, 0, kp)
    if k_all > kp:
        v += pairwise_sum(lack, kp, k_all - kp)
        pen += pairwise_sum(warn_sq, kp, k_all - kp)
    return v, pen


@compiled
def step_terms(levels, headings, step_length, x, y, tx, ty, inside, bounds, rx, ry, sx, sy,
               need, warn, first, second, near, endpoint, penalty_weight, mean_d, violation,
               penalty):
    """Mean distance to the targets (m), total violation (m) and weighted penalty (m²) of P
    candidates into mean_d, violation, penalty (P,); `StepProblem.terms`, a candidate at a
    time.

    levels, headings: (P, N); step_length: (N, L), m, UAV i's step at each level (a mixed
    swarm's rows differ; otherwise every row is the same); pair terms are K = len(first)
    UAV pairs then len(near) UAV/obstacle pairs: relative start (rx, ry), obstacle shift
    over the step (sx, sy, zero for UAV pairs), thresholds need (violation) and warn
    (penalty). endpoint: check the hard constraints at the end point instead of over the
    swept motion.
    """
    p_count, n = levels.shape
    kp = first.size
    k_all = rx.size
    # No bounds checks in compiled code: a candidate of the wrong width or an unknown speed
    # level would read past the arrays, so both raise (as numpy's indexing did).
    if headings.shape != levels.shape or x.size != n or step_length.shape[0] != n:
        raise ValueError("levels and headings must both be (P, N) for this problem's N UAVs")
    n_levels = step_length.shape[1]
    dx = np.empty(n)
    dy = np.empty(n)
    dist = np.empty(n)
    outside = np.empty(n)
    rdx = np.empty(k_all)
    rdy = np.empty(k_all)
    lack = np.empty(k_all)
    warn_sq = np.empty(k_all)
    x0, x1, y0, y1 = bounds[0, 0], bounds[0, 1], bounds[1, 0], bounds[1, 1]
    for p in range(p_count):
        for i in range(n):
            level = levels[p, i]
            if level < 0 or level >= n_levels:
                raise IndexError("a speed level is out of range")
            step = step_length[i, level]
            h = headings[p, i]
            sine, cosine = sincos(h)
            dx[i] = cosine * step
            dy[i] = sine * step
            px = x[i] + dx[i]
            py = y[i] + dy[i]
            ex = tx[i] - px
            ey = ty[i] - py
            dist[i] = math.sqrt(ex * ex + ey * ey)
            if not inside:
                outside[i] = (max(x0 - px, 0.0) + max(px - x1, 0.0) + max(y0 - py, 0.0)
                              + max(py - y1, 0.0))
        mean_d[p] = pairwise_sum(dist, 0, n) / n
        v = 0.0 if inside else pairwise_sum(outside, 0, n)
        # Relative displacement of each term over the step (an obstacle moves linearly),
        # in two branch-free loops the compiler can vectorise.
        for k in range(kp):
            rdx[k] = (dx[first[k]] - dx[second[k]]) - sx[k]
            rdy[k] = (dy[first[k]] - dy[second[k]]) - sy[k]
        for k in range(kp, k_all):
            rdx[k] = dx[near[k - kp]] - sx[k]
            rdy[k] = dy[near[k - kp]] - sy[k]
        # The minimum distance of each term over the step (eospp.geometry.min_distance_xy)
        # and its two thresholds, in a loop without branches, which the compiler vectorises.
        for k in range(k_all):
            ddx, ddy = rdx[k], rdy[k]
            s = (rx[k] * ddx + ry[k] * ddy) / max(ddx * ddx + ddy * ddy, TINY)
            s = min(max(-s, 0.0), 1.0)
            cx = rx[k] + s * ddx
            cy = ry[k] + s * ddy
            swept = math.sqrt(cx * cx + cy * cy)
            lack[k] = max(need[k] - swept, 0.0)
            w = max(warn[k] - swept, 0.0)
            warn_sq[k] = w * w
        if endpoint:  # the paper's check: the hard constraints at the end point only
            for k in range(k_all):
                lack[k] = max(need[k] - math.hypot(rx[k] + rdx[k], ry[k] + rdy[k]), 0.0)
        v, pen = _pair_sums(v, lack, warn_sq, kp, k_all)
        violation[p] = v
        penalty[p] = pen * penalty_weight


@compiled
def _swept_3d(rx, ry, rz, dx, dy, dz):
    """(swept, end) m: the least distance over a step of a relative position (rx, ry, rz)
    moving by (dx, dy, dz) (`eospp.geometry.distance.min_distance_nd`), and the distance at
    the step's end; shared by `step_terms_3d` and `local_terms_3d`."""
    s = (rx * dx + ry * dy + rz * dz) / max(dx * dx + dy * dy + dz * dz, TINY)
    s = min(max(-s, 0.0), 1.0)
    cx, cy, cz = rx + s * dx, ry + s * dy, rz + s * dz
    ex, ey, ez = rx + dx, ry + dy, rz + dz
    return math.sqrt(cx * cx + cy * cy + cz * cz), math.sqrt(ex * ex + ey * ey + ez * ez)


@compiled
def step_terms_3d(levels, headings, elevations, step_length, elevation_limit, pos, tgt, inside,
                  bounds, rel, shift, need, warn, first, second, near, endpoint,
                  penalty_weight, moved, mean_d, violation, penalty):
    """`step_terms` in 3D: P candidates' mean distance to the targets (m), total
    violation (m) and weighted penalty (m²) of the UAV pairs and spheres, into mean_d,
    violation, penalty (P,), and each candidate's displacements into moved (P, N, 3) (the
    caller adds the cylinders' terms, `eospp.problem.step.StepProblem._terms_3d`).

    levels, headings, elevations: (P, N); step_length: (N, L), m, UAV i's step at each
    level (as `step_terms`); a UAV's elevation is first clipped to
    ±elevation_limit[i, level] ((N, L), rad: max_vertical_speed, a mixed swarm's per
    class). pos, tgt: (N, 3); bounds (3, 2); pair terms as `step_terms`, with rel and shift
    (K + Ko, 3).
    """
    p_count, n = levels.shape
    kp = first.size
    k_all = need.size
    if (headings.shape != levels.shape or elevations.shape != levels.shape
            or pos.shape[0] != n or moved.shape != (p_count, n, 3) or rel.shape[0] != k_all
            or shift.shape[0] != k_all or near.size != k_all - kp or second.size != kp
            or step_length.shape[0] != n or elevation_limit.shape != step_length.shape):
        raise ValueError("levels, headings and elevations must all be (P, N) for this "
                         "problem's N UAVs")
    for k in range(kp):
        if first[k] < 0 or first[k] >= n or second[k] < 0 or second[k] >= n:
            raise IndexError("a pair term names a UAV that is not there")
    for k in range(k_all - kp):
        if near[k] < 0 or near[k] >= n:
            raise IndexError("an obstacle term names a UAV that is not there")
    n_levels = step_length.shape[1]
    dist = np.empty(n)
    outside = np.empty(n)
    lack = np.empty(k_all)
    warn_sq = np.empty(k_all)
    for p in range(p_count):
        for i in range(n):
            level = levels[p, i]
            if level < 0 or level >= n_levels:
                raise IndexError("a speed level is out of range")
            step = step_length[i, level]
            cap = elevation_limit[i, level]
            phi = min(max(elevations[p, i], -cap), cap)
            h = headings[p, i]
            sine_phi, cosine_phi = sincos(phi)
            sine, cosine = sincos(h)
            flat = step * cosine_phi
            moved[p, i, 0] = flat * cosine
            moved[p, i, 1] = flat * sine
            moved[p, i, 2] = step * sine_phi
            d2 = 0.0
            out = 0.0
            for a in range(3):
                e = pos[i, a] + moved[p, i, a]
                d2 += (tgt[i, a] - e) * (tgt[i, a] - e)
                out += max(bounds[a, 0] - e, 0.0) + max(e - bounds[a, 1], 0.0)
            dist[i] = math.sqrt(d2)
            outside[i] = out
        mean_d[p] = pairwise_sum(dist, 0, n) / n
        v = 0.0 if inside else pairwise_sum(outside, 0, n)
        for k in range(k_all):
            if k < kp:
                i, j = first[k], second[k]
                dx = moved[p, i, 0] - moved[p, j, 0] - shift[k, 0]
                dy = moved[p, i, 1] - moved[p, j, 1] - shift[k, 1]
                dz = moved[p, i, 2] - moved[p, j, 2] - shift[k, 2]
            else:
                i = near[k - kp]
                dx = moved[p, i, 0] - shift[k, 0]
                dy = moved[p, i, 1] - shift[k, 1]
                dz = moved[p, i, 2] - shift[k, 2]
            swept, end = _swept_3d(rel[k, 0], rel[k, 1], rel[k, 2], dx, dy, dz)
            lack[k] = max(need[k] - (end if endpoint else swept), 0.0)
            w = max(warn[k] - swept, 0.0)
            warn_sq[k] = w * w
        v, pen = _pair_sums(v, lack, warn_sq, kp, k_all)
        violation[p] = v
        penalty[p] = pen * penalty_weight


GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # as eospp.geometry.distance
SEARCH_ITERATIONS = math.ceil(math.log(1e-12) / math.log(GOLDEN))  # 58, as there


@compiled
def local_terms_3d(rel, move, held, ok, need, warn, endpoint, violation, penalty):
    """The 3D coevolution's pair terms (`eospp.optimizers.sweep._Step3`): for each of
    r UAVs, C candidate displacements and its D neighbours (UAVs held at the context, or
    spheres), add the violation (need − swept or end-point distance, when positive) and
    the unweighted warning penalty ((warn − swept)² when positive) into violation and
    penalty (r, C). rel: (r, D, 3) m, the UAV's start minus the neighbour's; move: (r, C, 3)
    m; held: (r, D, 3) m, the neighbour's displacement; ok: (r, D) bool, a real
    neighbour; need, warn: (r, D) m. The swept distance is `step_terms_3d`'s formula
    (`eospp.geometry.distance.min_distance_nd`)."""
    r_count, c_count = violation.shape
    d_count = ok.shape[1]
    for r in range(r_count):
        for c in range(c_count):
            v = 0.0
            pen = 0.0
            for k in range(d_count):
                if not ok[r, k]:
                    continue
                dx = move[r, c, 0] - held[r, k, 0]
                dy = move[r, c, 1] - held[r, k, 1]
                dz = move[r, c, 2] - held[r, k, 2]
                swept, end = _swept_3d(rel[r, k, 0], rel[r, k, 1], rel[r, k, 2], dx, dy, dz)
                v += max(need[r, k] - (end if endpoint else swept), 0.0)
                w = max(warn[r, k] - swept, 0.0)
                pen += w * w
            violation[r, c] += v
            penalty[r, c] += pen


@compiled
def _cylinder_xyz(x, y, z, radius, bottom, top):
    """`eospp.geometry.distance.cylinder_distance` of one point (relative to the axis)."""
    radial = math.hypot(x, y) - radius
    vertical = max(bottom - z, z - top)
    outside = math.hypot(max(radial, 0.0), max(vertical, 0.0))
    return outside + min(max(radial, vertical), 0.0)


@compiled
def _cylinder_slope(x, y, z, dx, dy, dz, radius, bottom, top):
    """A positive multiple of the distance's derivative along (dx, dy, dz) outside the
    cylinder (as `eospp.geometry.distance._cylinder_slope_sign`)."""
    rho = math.hypot(x, y)
    excess = max(rho - radius, 0.0) / max(rho, TINY)
    above = z - top if z > top else (z - bottom if z < bottom else 0.0)
    return excess * (x * dx + y * dy) + above * dz


@compiled
def cylinder_min_distances(start, moves, radius, bottom, top, out):
    """The compiled twin of `eospp.geometry.distance.min_distance_to_cylinder` for K
    cylinder terms and P candidates: start (K, 3), moves (P, K, 3), radius, bottom, top
    (K,), into out (P, K); the same exact ends and golden-section search (58 iterations),
    operation for operation (tests/test_kernels.py holds the two equal)."""
    p_count, k_count = moves.shape[0], moves.shape[1]
    if (start.shape[0] != k_count or out.shape != (p_count, k_count)
            or radius.size != k_count or bottom.size != k_count or top.size != k_count):
        raise ValueError("cylinder_min_distances: array shapes do not fit together")
    for p in range(p_count):
        for k in range(k_count):
            x0, y0, z0 = start[k, 0], start[k, 1], start[k, 2]
            dx, dy, dz = moves[p, k, 0], moves[p, k, 1], moves[p, k, 2]
            r, lo, hi = radius[k], bottom[k], top[k]
            f0 = _cylinder_xyz(x0, y0, z0, r, lo, hi)
            f1 = _cylinder_xyz(x0 + dx, y0 + dy, z0 + dz, r, lo, hi)
            best = min(f0, f1)
            leaving = f0 > 0.0 and _cylinder_slope(x0, y0, z0, dx, dy, dz, r, lo, hi) >= 0.0
            arriving = f1 > 0.0 and _cylinder_slope(x0 + dx, y0 + dy, z0 + dz, dx, dy, dz,
                                                    r, lo, hi) <= 0.0
            if not (leaving or arriving):
                a, b = 0.0, 1.0
                c, e = b - GOLDEN, a + GOLDEN
                fc = _cylinder_xyz(x0 + c * dx, y0 + c * dy, z0 + c * dz, r, lo, hi)
                fe = _cylinder_xyz(x0 + e * dx, y0 + e * dy, z0 + e * dz, r, lo, hi)
                for _ in range(SEARCH_ITERATIONS):
                    if fc < fe:
                        b = e
                        e, fe = c, fc
                        c = b - GOLDEN * (b - a)
                        fc = _cylinder_xyz(x0 + c * dx, y0 + c * dy, z0 + c * dz, r, lo, hi)
                    else:
                        a = c
                        c, fc = e, fe
                        e = a + GOLDEN * (b - a)
                        fe = _cylinder_xyz(x0 + e * dx, y0 + e * dy, z0 + e * dz, r, lo, hi)
                best = min(best, min(fc, fe))
            out[p, k] = best


@compiled
def _braked(speed, change, count):
    """Distance / τ flown in the first `count` steps of braking at the full rate from
    `speed` (m/s, change a τ m/s per step): Σ_{k=1..m} (speed − k a τ) with m = min(count,
    ⌊speed / (a τ)⌋), as `eospp.problem.dynamics.stopping_distance`."""
    m = min(count, np.floor(speed / change))
    return m * speed - change * m * (m + 1.0) / 2.0


@compiled
def _segment_distance(x, y, z, dx, dy, dz):
    """m: the distance from the origin to the segment from (x, y, z) to (x + dx, y + dy,
    z + dz) (z = dz = 0 in 2D, which adds exact zeros only)."""
    t = (x * dx + y * dy + z * dz) / max(dx * dx + dy * dy + dz * dz, TINY)
    t = min(max(-t, 0.0), 1.0)
    cx = x + t * dx
    cy = y + t * dy
    cz = z + t * dz
    return math.sqrt(cx * cx + cy * cy + cz * cz)


BRAKING_STACK = 256  # intervals pending in `braking_approach`'s bisection (depth <= 63 per
# phase, three phases)


@compiled
def braking_approach(moved, velocity, tau, change, steps, rx, ry, rz, sx, sy, sz, first,
                     second, near, endpoint, cap, step_out, brake_out):
    """Closest approach of every pair term over the planning step and over the braking
    manoeuvre after it, in closed form, in 2D or 3D.

    velocity: (P, N, D) float, m/s (D = 2 or 3), each UAV's velocity v' over the step of
    candidate p, moved: (P, N, D) float, m, τ v' (as the caller computed it); after the
    step every UAV brakes along v', losing change[p, i] m/s per step (P, N) (a τ in 2D;
    in 3D the acceleration ellipsoid's radius along v', `dynamics.braking_change`), so in
    braking step k its speed is max(|v'| − k c, 0) (the plant map with a zero command,
    `eospp.problem.dynamics`), for `steps` braking steps; obstacles move by (sx, sy, sz)
    every step throughout (rz, sz zero in 2D). Terms as in `step_terms`. Writes the minimum
    distance over the step into step_out (P, K + Ko) and min(minimum over the braking steps,
    cap) into brake_out (cap (K + Ko,) float, m: below it the value is exact; cap itself
    when steps = 0): swept (the closest point of each step's straight segment), or at the
    end of each step when `endpoint`.

    The relative position after k braking steps is a closed form, quadratic in k while
    both UAVs brake (then while one does, then linear): each such phase is bisected, and
    an interval [k0, k1] is dropped when the distance to its chord, less the most the
    positions between can stray from it (|W| (k1 − k0)² / 4 for the k² coefficient W),
    cannot beat the best found so far. So a term costs O(log steps) steps, not `steps`
    (a small acceleration: thousands of braking steps).
    """
    p_count, n, dim = velocity.shape[0], velocity.shape[1], velocity.shape[2]
    kp = first.size
    k_all = rx.size
    if (dim < 2 or dim > 3 or moved.shape != velocity.shape
            or change.shape != (p_count, n) or ry.size != k_all or rz.size != k_all
            or sx.size != k_all or sy.size != k_all or sz.size != k_all
            or step_out.shape != (p_count, k_all) or brake_out.shape != (p_count, k_all)
            or near.size != k_all - kp or second.size != kp or cap.size != k_all):
        raise ValueError("braking_approach: array shapes do not fit together")
    for p in range(p_count):
        for i in range(n):
            if not change[p, i] > 0.0:
                raise ValueError("braking_approach: every braking change must be > 0")
    for k in range(kp):
        if first[k] < 0 or first[k] >= n or second[k] < 0 or second[k] >= n:
            raise IndexError("a pair term names a UAV that is not there")
    for k in range(k_all - kp):
        if near[k] < 0 or near[k] >= n:
            raise IndexError("an obstacle term names a UAV that is not there")
    speed = np.empty(n)
    ux = np.empty(n)
    uy = np.empty(n)
    uz = np.empty(n)
    last = np.empty(n)  # the braking steps with a positive speed after them, ⌊s / c⌋
    low = np.empty(BRAKING_STACK)
    high = np.empty(BRAKING_STACK)
    total = float(steps)
    for p in range(p_count):
        for i in range(n):
            vx, vy = velocity[p, i, 0], velocity[p, i, 1]
            vz = velocity[p, i, 2] if dim == 3 else 0.0
            s = math.sqrt(vx * vx + vy * vy + vz * vz)
            speed[i] = s
            ux[i] = vx / s if s > 0.0 else 0.0
            uy[i] = vy / s if s > 0.0 else 0.0
            uz[i] = vz / s if s > 0.0 else 0.0
            last[i] = min(np.floor(s / change[p, i]), total)
        for k in range(k_all):
            x, y, z = rx[k], ry[k], rz[k]
            i = first[k] if k < kp else near[k - kp]
            mz = moved[p, i, 2] if dim == 3 else 0.0
            ci = change[p, i]
            if k < kp:
                j = second[k]
                dx = (moved[p, i, 0] - moved[p, j, 0]) - sx[k]
                dy = (moved[p, i, 1] - moved[p, j, 1]) - sy[k]
                dz = (mz - (moved[p, j, 2] if dim == 3 else 0.0)) - sz[k]
                sj, uxj, uyj, uzj, lastj, cj = speed[j], ux[j], uy[j], uz[j], last[j], \
                    change[p, j]
            else:
                dx = moved[p, i, 0] - sx[k]
                dy = moved[p, i, 1] - sy[k]
                dz = mz - sz[k]
                sj, uxj, uyj, uzj, lastj, cj = 0.0, 0.0, 0.0, 0.0, 0.0, ci
            if endpoint:
                step_out[p, k] = math.sqrt((x + dx) * (x + dx) + (y + dy) * (y + dy)
                                           + (z + dz) * (z + dz))
            else:
                step_out[p, k] = _segment_distance(x, y, z, dx, dy, dz)
            ex, ey, ez = x + dx, y + dy, z + dz  # where the braking begins
            si, uxi, uyi, uzi, lasti = speed[i], ux[i], uy[i], uz[i], last[i]
            best = cap[k]
            # the phases: both brake up to min(last), one up to max(last), then neither
            top = 0
            edge0 = min(lasti, lastj)
            edge1 = max(lasti, lastj)
            for a, b in ((0.0, edge0), (edge0, edge1), (edge1, total)):
                if b > a:
                    low[top], high[top] = a, b
                    top += 1
            # reversed, so the first phase is bisected first
            for q in range(top // 2):
                low[q], low[top - 1 - q] = low[top - 1 - q], low[q]
                high[q], high[top - 1 - q] = high[top - 1 - q], high[q]
            while top > 0:
                top -= 1
                a, b = low[top], high[top]
                li = _braked(si, ci, a)
                lj = _braked(sj, cj, a)
                ax = ex + tau * (uxi * li - uxj * lj) - a * sx[k]
                ay = ey + tau * (uyi * li - uyj * lj) - a * sy[k]
                az = ez + tau * (uzi * li - uzj * lj) - a * sz[k]
                li = _braked(si, ci, b)
                lj = _braked(sj, cj, b)
                bx = ex + tau * (uxi * li - uxj * lj) - b * sx[k]
                by = ey + tau * (uyi * li - uyj * lj) - b * sy[k]
                bz = ez + tau * (uzi * li - uzj * lj) - b * sz[k]
                if b - a <= 1.0:  # one braking step: its own distance
                    if endpoint:
                        d = math.sqrt(bx * bx + by * by + bz * bz)
                    else:
                        d = _segment_distance(ax, ay, az, bx - ax, by - ay, bz - az)
                    best = min(best, d)
                    continue
                # |W|: half the change per step times the braking UAVs' unit difference
                # (each unit times its own change when the two differ, 3D)
                mid = math.floor((a + b) / 2.0)
                brake_i = 1.0 if mid < lasti else 0.0
                brake_j = 1.0 if mid < lastj else 0.0
                if ci == cj:
                    rate = ci
                    wi, wj = brake_i, brake_j
                else:
                    rate = 1.0
                    wi, wj = brake_i * ci, brake_j * cj
                wx = wi * uxi - wj * uxj
                wy = wi * uyi - wj * uyj
                wz = wi * uzi - wj * uzj
                stray = 0.5 * tau * rate * math.sqrt(wx * wx + wy * wy + wz * wz) \
                    * (b - a) ** 2 / 4.0
                bound = _segment_distance(ax, ay, az, bx - ax, by - ay, bz - az) - stray
                if bound * (1.0 + 1e-12) + 1e-12 >= best:
                    continue  # nothing in [a, b] comes nearer than the best so far
                best = min(best, math.sqrt(bx * bx + by * by + bz * bz))  # b >= 1: reached
                low[top], high[top] = mid, b
                low[top + 1], high[top + 1] = a, mid
                top += 2
            brake_out[p, k] = best


@functools.cache
def warm_up(dimension: int = 2) -> None:
    """Compile (first use on a machine) or load the kernels a planner of that dimension
    (2 or 3) uses, with the argument types it passes, so no planning step pays for it."""
    # a 3D planner adds its kernels (`StepProblem._terms` says why 2D keeps its own); a 2D
    # run never compiles them
    if dimension == 3:
        warm_up(2)
        _warm_up_3d()
        return
    rng = np.random.Generator(np.random.PCG64(0))
    p = np.zeros((2, 2), dtype=np.int64)
    f = np.zeros((2, 2))
    levels, work = np.empty((2, 2), dtype=np.int64), np.empty((8, 2, 2))
    select_and_recombine(rng.integers(0, 2, size=(2, 2, 2)), rng.random(12),
                         rng.standard_normal(16), p, f, f + 1.0, f + 0.1, 0.2, 1.0, 0.5, 0.5,
                         levels, work)
    work[6:] = rng.random((2, 2, 2))
    new, logs = np.empty((3, 2, 2)), np.empty((3, 4))
    mutate_real(work, 2, 1.0, new, logs)
    mutate_levels(levels, logs, np.array([0, 1], dtype=np.int64), p.copy())
    order = np.empty(2, dtype=np.intp)
    deb_order(np.zeros(2), np.zeros(2), order)
    deb_order(np.zeros(2), np.ones(2), order)
    pair = np.array([0, 1], dtype=np.intp)  # one UAV pair, (0, 1)
    two, one = np.zeros(2), np.zeros(1)
    step_terms(p, f, np.ones((2, 2)), two, two, two, two, False, np.zeros((2, 2)), one, one, one,
               one, one, one, pair[:1], pair[1:], np.zeros(0, dtype=np.intp), False, 1.0,
               two.copy(), two.copy(), two.copy())
    braking_approach(np.zeros((2, 2, 2)), np.zeros((2, 2, 2)), 0.2, np.full((2, 2), 0.2), 1,
                     one, one, one, one, one, one, pair[:1], pair[1:],
                     np.zeros(0, dtype=np.intp), False, one, np.empty((2, 1)),
                     np.empty((2, 1)))


def _warm_up_3d() -> None:
    """`warm_up`'s 3D kernels: the elevation operators, the 3D step terms, the buildings'
    swept distances and the local 3D terms."""
    rng = np.random.Generator(np.random.PCG64(0))
    p = np.zeros((2, 2), dtype=np.int64)
    f = np.zeros((2, 2))
    twos = np.empty((2, 2, 2))
    recombine_mutate_elevations(rng.integers(0, 2, size=(2, 2, 2)), rng.random(12),
                                rng.random((2, 2)), rng.standard_normal(16), f, f + 0.1, 0.2,
                                1.0, 0.5, 0.5, 1.0, twos, twos.copy())
    pair = np.array([0, 1], dtype=np.intp)  # one UAV pair, (0, 1)
    two, one = np.zeros(2), np.zeros(1)
    three = np.zeros((2, 3))
    step_terms_3d(p, f, f, np.ones((2, 2)), np.ones((2, 2)), three, three, False, np.zeros((3, 2)),
                  np.zeros((1, 3)), np.zeros((1, 3)), one, one, pair[:1], pair[1:],
                  np.zeros(0, dtype=np.intp), False, 1.0, np.empty((2, 2, 3)), two.copy(),
                  two.copy(), two.copy())
    cylinder_min_distances(np.ones((1, 3)), np.ones((2, 1, 3)), one + 0.5, one, one + 2.0,
                           np.empty((2, 1)))
    local_terms_3d(np.ones((1, 1, 3)), np.ones((1, 2, 3)), np.zeros((1, 1, 3)),
                   np.ones((1, 1), dtype=np.bool_), np.ones((1, 1)), np.ones((1, 1)), False,
                   np.zeros((1, 2)), np.zeros((1, 2)))
