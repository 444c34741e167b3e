"""The per-UAV sweep models of the cooperative coevolution (`eospp.optimizers.coevolution`):
for one step's problem, each UAV's candidate controls (the context, a fan of headings around
the goal direction at every speed level, Gaussian mutations), their local terms with every
neighbour held at the context (the change of the mean distance, the penalty and the
violation), and the totals of a full control vector; `_Step` in 2D, `_Step3` in 3D, their
common part (neighbours, colour classes, the candidates) once in `_Sweep`. Also the
optimizer's settings (`CoevolutionConfig`) and the colouring of the interaction graph into
classes of UAVs that share no pair term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eospp import kernels, portable
from eospp.geometry.distance import cylinder_distance, min_distance_to_cylinder, min_distance_xy
from eospp.geometry.heading import TWO_PI, velocity, wrap_heading
from eospp.optimizers.es import reflect_elevations
from eospp.problem.step import CollisionCheck, StepProblem


@dataclass(frozen=True)
class CoevolutionConfig:
    """Settings of the per-UAV optimizer."""

    fan: int = 16  # headings spread evenly around the goal direction, per speed level
    samples: int = 8  # Gaussian mutations of the context heading per UAV and generation
    sigma0: float = 0.3  # rad, initial heading step size of every UAV
    sigma_min: float = 0.01  # rad
    sigma_max: float = math.pi  # rad
    detour: bool = True  # distance term = shortest path around the obstacles' clearance discs
    detour_uavs: bool = True  # ... and around the separation discs of settled neighbours
    # (UAVs within one step of their target): a UAV behind one has a way down around it
    stall_steps: int = 3  # a UAV that hovered this many steps short of its target escapes:
    escape_steps: int = 10  # for this many steps it heads for a sub-goal to one side,
    escape_angle: float = math.pi / 3  # rad off its goal direction (side drawn at random),
    escape_reach: float = 4.0  # m ahead; a local minimum between neighbours is left that way
    reserve: float = 0.05  # of a wall-clock seconds budget, left free: on a loaded machine
    # a process is preempted for milliseconds at a time, and the step must end in budget
    penalty_scale: float | None = 0.1  # per UAV: minimise d_i + scale w_p P_i (sum over UAVs,
    # separable); None: the paper's log(exp(mean d) + w_p P), which stalls large swarms
    right_of_way: float = 0.0  # × the pair penalty: what a UAV pays for standing in the
    # way of a neighbour with priority (`minimize`'s priority) whose context is not its own
    # straight step: the neighbour's straight step is scored as if it flew it (0: off)


TILT = math.pi / 4  # rad, 3D: the fan's rings above and below the goal direction


def colour_classes(n: int, pair_i: np.ndarray, pair_j: np.ndarray) -> list[np.ndarray]:
    """Greedy colouring of the interaction graph: lists of UAVs sharing no pair term."""
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(pair_i.tolist(), pair_j.tolist(), strict=True):
        neighbours[a].append(b)
        neighbours[b].append(a)
    colour = [-1] * n
    for v in range(n):
        used = {colour[w] for w in neighbours[v]}
        c = 0
        while c in used:
            c += 1
        colour[v] = c
    col = np.asarray(colour, dtype=np.intp)
    return [np.flatnonzero(col == c) for c in range(int(col.max()) + 1)] if n else []


def _padded(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Adjacency as a (n, D) int array padded with -1 (D: the largest degree)."""
    if len(rows) == 0:
        return np.full((n, 0), -1, dtype=np.intp)
    order = np.argsort(rows, kind="stable")
    rows, cols = rows[order], cols[order]
    counts = np.bincount(rows, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(rows)) - starts[rows]
    out = np.full((n, int(counts.max())), -1, dtype=np.intp)
    out[rows, slot] = cols
    return out


def _around_disc(px, py, qx, qy, cx, cy, radius):
    """Length of the shortest path from p to q that does not enter the open disc (c, radius).

    The straight segment when it clears the disc; else tangent, arc, tangent. Broadcasts.
    """
    ax, ay, bx, by = px - cx, py - cy, qx - cx, qy - cy
    da = np.maximum(np.sqrt(ax * ax + ay * ay), radius)
    db = np.maximum(np.sqrt(bx * bx + by * by), radius)
    cos_ab = np.clip((ax * bx + ay * by) / (da * db), -1.0, 1.0)
    arc = portable.arccos(cos_ab) - portable.arccos(radius / da) - portable.arccos(radius / db)
    around = np.sqrt(da * da - radius * radius) + np.sqrt(db * db - radius * radius) + (
        radius * arc)
    straight = np.sqrt((qx - px) ** 2 + (qy - py) ** 2)
    return np.where(arc > 0.0, around, straight)


YIELD_TURN = 0.1  # rad: a context heading this far off the straight one is turned aside
YIELD_STEPS = 8  # steps of a neighbour's straight way that one turned aside keeps off


class _Sweep:
    """What the per-UAV models `_Step` (2D) and `_Step3` (3D) share: the neighbour lists,
    the colour classes and the candidate controls (context, straight, hover, the fan at
    every level, mutations; drawn in that order, the elevations last). Elevation arguments
    are Any: None for `_Step`, (N,) or (r, C) float arrays, rad, for `_Step3`."""

    # set by the subclass
    n_candidates: int
    straight_level: np.ndarray  # (N,) int
    goal_heading: np.ndarray  # (N,) float, rad
    goal_elevation: Any  # (N,) float, rad; None in 2D
    fan_levels: np.ndarray  # (F,) int, the fan's levels
    fan_headings: np.ndarray  # (F,) float, rad, the fan's headings off the goal direction

    def __init__(self, pb: StepProblem, config: CoevolutionConfig):
        self.pb, self.config = pb, config
        n = self.n = pb.size
        self.n_levels = len(pb.speed_levels)
        pi, pj = np.asarray(pb.pair_i, np.intp), np.asarray(pb.pair_j, np.intp)
        nb = _padded(n, np.concatenate([pi, pj]), np.concatenate([pj, pi]))
        self.nb_valid, self.nb = nb >= 0, np.where(nb >= 0, nb, 0)
        no = _padded(n, np.asarray(pb.near_uav, np.intp), np.asarray(pb.near_obstacle, np.intp))
        self.no_valid, self.no = no >= 0, np.where(no >= 0, no, 0)
        self.need_o = pb.obstacle_radii + pb.obstacle_clearance
        self.classes = colour_classes(n, pi, pj)

    def candidates(self, rows: np.ndarray, levels: np.ndarray, headings: np.ndarray,
                   elevations: Any, sigma: np.ndarray, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, Any, np.ndarray]:
        """(r, C) levels, headings and elevations (None in 2D) of UAVs `rows`: context,
        straight, hover, the fan at every level, mutations (of the heading, the level and,
        in 3D, the elevation, by the UAV's one step size); and the new step sizes (r,)."""
        c = self.config
        r = len(rows)
        new_sig = np.clip(sigma[rows] * portable.exp(rng.standard_normal(r) / math.sqrt(2.0)),
                          c.sigma_min, c.sigma_max)
        h0, g0 = headings[rows][:, None], self.goal_heading[rows][:, None]
        mut_h = h0 + new_sig[:, None] * rng.standard_normal((r, c.samples))
        mut_l = np.clip(levels[rows][:, None] + rng.integers(-1, 2, (r, c.samples)), 0,
                        self.n_levels - 1)
        cand_h = np.concatenate([h0, g0, g0, g0 + self.fan_headings[None, :], mut_h], axis=1)
        cand_l = np.concatenate([
            levels[rows][:, None], self.straight_level[rows][:, None],
            np.zeros((r, 1), np.int64),
            np.broadcast_to(self.fan_levels, (r, len(self.fan_levels))), mut_l], axis=1)
        return (cand_l, wrap_heading(cand_h),
                self.candidate_elevations(rows, elevations, new_sig, rng), new_sig)

    def candidate_elevations(self, rows: np.ndarray, elevations: Any, sigma: np.ndarray,
                             rng: np.random.Generator) -> Any:
        """(r, C) float, rad, the candidates' elevations in `candidates`' order (None: a
        planar control has none); sigma: (r,) the new step sizes."""
        raise NotImplementedError

    def local(self, rows: np.ndarray, cand_l: np.ndarray, cand_h: np.ndarray, cand_e: Any,
              levels: np.ndarray, headings: np.ndarray, elevations: Any
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance to go, penalty and violation of each candidate (r, C) of UAVs `rows`,
        counting every term it shares with a neighbour held at the context."""
        raise NotImplementedError

    def totals(self, levels: np.ndarray, headings: np.ndarray, elevations: Any
               ) -> tuple[float, float, float]:
        """Exact (mean distance to go, violation, penalty) of one full control vector."""
        raise NotImplementedError


class _Step(_Sweep):
    """The 2D per-UAV model: goal directions, detours round discs and settled neighbours,
    right of way, and the local terms of candidate controls."""

    def __init__(self, pb: StepProblem, config: CoevolutionConfig,
                 hovering: np.ndarray | None = None, escape: np.ndarray | None = None,
                 priority: np.ndarray | None = None):
        super().__init__(pb, config)
        n = self.n
        self.step_length = pb.speed_levels * pb.tau
        pos, tgt = pb.positions, pb.targets
        self.detour_r = self.need_o + 0.5 * pb.delta
        self.detour = config.detour and self.no.shape[1] > 0
        # Settled neighbours (within one step of their target) will hover where they are:
        # route around their separation disc, unless the disc holds one's own target.
        self.uav_r = pb.d_uav + 0.5 * pb.delta
        reach = float(self.step_length.max())
        to_go = np.hypot(*(tgt - pos).T)
        settled = to_go <= reach
        # A neighbour that hovered last step and is nearer its target than oneself has the
        # right of way too: in a jam exactly one UAV of each pair routes around the other.
        right_of_way = settled[self.nb]
        if hovering is not None:
            right_of_way |= hovering[self.nb] & (to_go[self.nb] < to_go[:, None])
        blocks = self.nb_valid & right_of_way & ~settled[:, None]
        blocks &= np.hypot(tgt[:, None, 0] - pos[self.nb, 0],
                           tgt[:, None, 1] - pos[self.nb, 1]) > self.uav_r
        keep = np.flatnonzero(blocks.any(axis=0))
        self.ns_valid, self.ns = blocks[:, keep], self.nb[:, keep]
        self.detour_u = config.detour_uavs and self.ns.shape[1] > 0
        self.goal = tgt
        if escape is not None and np.any(escape):
            e = np.flatnonzero(escape)
            side = portable.arctan2(tgt[e, 1] - pos[e, 1], tgt[e, 0] - pos[e, 0]) + np.sign(
                escape[e]) * config.escape_angle
            self.goal = tgt.copy()
            self.goal[e] = pos[e] + config.escape_reach * np.stack([portable.cos(side),
                                                                    portable.sin(side)], axis=1)
        gx, gy = self.goal[:, 0] - pos[:, 0], self.goal[:, 1] - pos[:, 1]
        self.goal_heading = wrap_heading(portable.arctan2(gy, gx))
        # The detour disc of an obstacle never holds one's own goal: a target inside the
        # inflated disc (but outside the clearance) would be farther "around" from every
        # step towards it than from where the UAV is (it hovered short of it for good).
        centers = pb.obstacle_centers[self.no]  # (N, D, 2)
        own = np.hypot(self.goal[:, None, 0] - centers[..., 0],
                       self.goal[:, None, 1] - centers[..., 1])
        self.no_r = np.minimum(self.detour_r[self.no], own)  # (N, D) m
        gap = np.sqrt(gx * gx + gy * gy)
        self.straight_level = np.argmin(
            np.abs(gap[:, None] - self.step_length[None, :]), axis=1).astype(np.int64)
        fan = np.arange(config.fan) * (TWO_PI / config.fan)
        self.fan_levels = np.repeat(np.arange(1, self.n_levels), config.fan)
        self.fan_headings = np.tile(fan, self.n_levels - 1)
        self.n_candidates = 3 + len(self.fan_levels) + config.samples
        # Right of way: each UAV's neighbours that take precedence over it (padded (N, D)).
        self.yields = config.right_of_way > 0.0 and priority is not None and self.nb.shape[1] > 0
        if self.yields:
            pr = np.asarray(priority, dtype=float)
            mine, theirs = pr[:, None], pr[self.nb]
            over = self.nb_valid & ((theirs > mine) | ((theirs == mine)
                                                        & (self.nb < np.arange(n)[:, None])))
            keep = np.flatnonzero(over.any(axis=0))
            self.nr_valid, self.nr = over[:, keep], self.nb[:, keep]
            self.yields = len(keep) > 0
        self.goal_elevation = None  # 2D: no elevations

    def candidate_elevations(self, rows: np.ndarray, elevations: None, sigma: np.ndarray,
                             rng: np.random.Generator) -> None:
        return None  # a planar control has no elevation

    def goal_distance(self, rows: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Distance to go from end points (r, C) of UAVs `rows` (around obstacles)."""
        pb = self.pb
        qx, qy = self.goal[rows, 0][:, None], self.goal[rows, 1][:, None]
        d = np.sqrt((qx - px) ** 2 + (qy - py) ** 2)
        if self.detour_u:
            pos = pb.positions
            for k in range(self.ns.shape[1]):
                ok = self.ns_valid[rows, k]
                if not ok.any():
                    continue
                nb = self.ns[rows, k]
                around = _around_disc(px, py, qx, qy, pos[nb, 0][:, None],
                                      pos[nb, 1][:, None], self.uav_r)
                d = np.where(ok[:, None], np.maximum(d, around), d)
        if not self.detour:
            return d
        centers = pb.obstacle_centers
        for k in range(self.no.shape[1]):
            ok = self.no_valid[rows, k]
            if not ok.any():
                continue
            ob = self.no[rows, k]
            around = _around_disc(px, py, qx, qy, centers[ob, 0][:, None],
                                  centers[ob, 1][:, None], self.no_r[rows, k][:, None])
            d = np.where(ok[:, None], np.maximum(d, around), d)
        return d

    def local(self, rows: np.ndarray, cand_l: np.ndarray, cand_h: np.ndarray, cand_e: None,
              levels: np.ndarray, headings: np.ndarray, elevations: None):
        pb = self.pb
        sl = self.step_length
        length = sl[cand_l]
        dx, dy = length * portable.cos(cand_h), length * portable.sin(cand_h)
        x, y = pb.positions[rows, 0][:, None], pb.positions[rows, 1][:, None]
        px, py = x + dx, y + dy
        dist = self.goal_distance(rows, px, py)
        (x0, x1), (y0, y1) = pb.bounds
        vio = (np.maximum(x0 - px, 0.0) + np.maximum(px - x1, 0.0)
               + np.maximum(y0 - py, 0.0) + np.maximum(py - y1, 0.0))
        pen = np.zeros_like(vio)
        endpoint = pb.collision_check is CollisionCheck.ENDPOINT
        if self.nb.shape[1]:
            nb, ok = self.nb[rows], self.nb_valid[rows]  # (r, D)
            nl = sl[levels[nb]]
            ndx, ndy = nl * portable.cos(headings[nb]), nl * portable.sin(headings[nb])
            rx = (pb.positions[rows, 0][:, None] - pb.positions[nb, 0])[:, None, :]
            ry = (pb.positions[rows, 1][:, None] - pb.positions[nb, 1])[:, None, :]
            rdx = dx[:, :, None] - ndx[:, None, :]
            rdy = dy[:, :, None] - ndy[:, None, :]
            self._add_terms(vio, pen, rx, ry, rdx, rdy, ok[:, None, :], pb.d_uav, endpoint)
        if self.yields:
            pen += self._in_the_way(rows, dx, dy, levels, headings)
        if self.no.shape[1]:
            ob, ok = self.no[rows], self.no_valid[rows]
            centers, vel = pb.obstacle_centers[ob], pb.obstacle_velocities[ob] * pb.tau
            rx = (pb.positions[rows, 0][:, None] - centers[..., 0])[:, None, :]
            ry = (pb.positions[rows, 1][:, None] - centers[..., 1])[:, None, :]
            rdx = dx[:, :, None] - vel[..., 0][:, None, :]
            rdy = dy[:, :, None] - vel[..., 1][:, None, :]
            self._add_terms(vio, pen, rx, ry, rdx, rdy, ok[:, None, :],
                            self.need_o[ob][:, None, :], endpoint)
        return dist, pen, vio

    def _in_the_way(self, rows: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                    levels: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(r, C): right_of_way × warning penalties (the pair terms' own) of candidate steps
        (dx, dy) (r, C) m of UAVs `rows` against their neighbours with precedence: against
        the straight step of one whose context is not that straight step (held back or
        turned aside), over the step; and, for a UAV itself turned aside, from its end
        point to the way the neighbour flies over the next `YIELD_STEPS` (running alongside
        a neighbour with precedence costs until it falls behind and crosses there). Soft
        only: the violation stays that of the context."""
        pb, sl = self.pb, self.step_length
        nb, ok = self.nr[rows], self.nr_valid[rows]  # (r, D)
        own_l, own_h = self.straight_level[nb], self.goal_heading[nb]
        turned = np.abs(wrap_heading(headings[nb] - own_h + math.pi) - math.pi) > YIELD_TURN
        held = ok & ((levels[nb] < own_l) | turned)
        me = np.abs(wrap_heading(headings[rows] - self.goal_heading[rows] + math.pi)
                    - math.pi) > YIELD_TURN
        along = ok & ~held & me[:, None]
        out = np.zeros(dx.shape)
        some = np.flatnonzero(held.any(axis=1) | along.any(axis=1))  # only these UAVs pay
        if not len(some):
            return out
        nb, held, along = nb[some], held[some], along[some]
        own_l, own_h, dx, dy = own_l[some], own_h[some], dx[some], dy[some]
        need = pb.d_uav + pb.delta
        nl = sl[own_l]
        ux, uy = portable.cos(own_h), portable.sin(own_h)
        rx = (pb.positions[rows[some], 0][:, None] - pb.positions[nb, 0])[:, None, :]
        ry = (pb.positions[rows[some], 1][:, None] - pb.positions[nb, 1])[:, None, :]
        total = np.zeros(dx.shape)
        if held.any():
            swept = min_distance_xy(rx, ry, dx[:, :, None] - (nl * ux)[:, None, :],
                                    dy[:, :, None] - (nl * uy)[:, None, :])
            warn = np.where(held[:, None, :], np.maximum(need - swept, 0.0), 0.0)
            total += (warn * warn).sum(axis=2)
        if along.any():
            ex, ey = rx + dx[:, :, None], ry + dy[:, :, None]  # end point, from the neighbour
            ux, uy, nl = ux[:, None, :], uy[:, None, :], nl[:, None, :]
            s = np.clip(ex * ux + ey * uy, nl, YIELD_STEPS * nl)
            gap = np.hypot(ex - s * ux, ey - s * uy)
            warn = np.where(along[:, None, :], np.maximum(need - gap, 0.0), 0.0)
            total += (warn * warn).sum(axis=2)
        out[some] = total
        return self.config.right_of_way * out

    def _add_terms(self, vio, pen, rx, ry, rdx, rdy, ok, need, endpoint) -> None:
        swept = min_distance_xy(rx, ry, rdx, rdy)
        check = np.hypot(rx + rdx, ry + rdy) if endpoint else swept
        vio += np.where(ok, np.maximum(need - check, 0.0), 0.0).sum(axis=2)
        warn = np.where(ok, np.maximum(need + self.pb.delta - swept, 0.0), 0.0)
        pen += (warn * warn).sum(axis=2)

    def totals(self, levels: np.ndarray, headings: np.ndarray, elevations: None = None
               ) -> tuple[float, float, float]:
        pb = self.pb
        _, vio, pen_terms = pb.terms(levels[None, :], headings[None, :])
        length = self.step_length[levels]
        px = pb.positions[:, 0] + length * portable.cos(headings)
        py = pb.positions[:, 1] + length * portable.sin(headings)
        rows = np.arange(self.n)
        dist = self.goal_distance(rows, px[:, None], py[:, None])
        pen = 0.0 if pen_terms is None else float(pen_terms[0])
        if self.yields:  # the right-of-way term, as `local` counts it
            pen += float(self._in_the_way(rows, (length * portable.cos(headings))[:, None],
                                          (length * portable.sin(headings))[:, None], levels,
                                          headings).sum())
        return float(dist.mean()), float(vio[0]), pen


class _Step3(_Sweep):
    """`_Step` in 3D: a control is a level, a heading ψ and an elevation φ, the
    displacement s_ℓ τ (cos φ cos ψ, cos φ sin ψ, sin φ) with φ as flown
    (`StepProblem.flown_elevations`). The local terms are the step problem's: workspace
    excess in x, y and z, UAV pairs and spheres swept (`min_distance_over_step`), the
    buildings (`min_distance_to_cylinder`), each counted for the candidate against its
    neighbours held at the context. The distance to go is the straight one in 3D (the
    guided planner routes round buildings by its anchors; no detour discs in 3D)."""

    def __init__(self, pb: StepProblem, config: CoevolutionConfig,
                 escape: np.ndarray | None = None):
        super().__init__(pb, config)
        n = self.n
        pos = pb.positions
        empty = np.zeros(0, np.intp)
        cu = empty if pb.near_cylinder_uav is None else np.asarray(pb.near_cylinder_uav, np.intp)
        cc = empty if pb.near_cylinder is None else np.asarray(pb.near_cylinder, np.intp)
        nc = _padded(n, cu, cc)
        self.nc_valid, self.nc = nc >= 0, np.where(nc >= 0, nc, 0)
        if len(cu):
            assert pb.cylinder_centers is not None and pb.cylinder_z is not None
            self.axes = np.column_stack([pb.cylinder_centers, np.zeros(len(pb.cylinder_z))])
        self.cylinder_shift = np.zeros(3) if pb.cylinder_velocity is None else (
            pb.cylinder_velocity * pb.tau)
        self.goal = pb.targets
        if escape is not None and np.any(escape):  # a sub-goal turned about the vertical
            e = np.flatnonzero(escape)
            rel = pb.targets[e] - pos[e]
            size = np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
            side = portable.arctan2(rel[:, 1], rel[:, 0]) + np.sign(escape[e]) * config.escape_angle
            flat = np.hypot(rel[:, 0], rel[:, 1]) / size
            self.goal = pb.targets.copy()
            self.goal[e] = pos[e] + config.escape_reach * np.column_stack(
                [flat * portable.cos(side), flat * portable.sin(side), rel[:, 2] / size])
        rel = self.goal - pos
        self.goal_heading = wrap_heading(portable.arctan2(rel[:, 1], rel[:, 0]))
        self.goal_elevation = portable.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
        every = np.repeat(np.arange(self.n_levels)[:, None], n, axis=1)
        moved = self.moves(every, np.broadcast_to(self.goal_heading, every.shape),
                           np.broadcast_to(self.goal_elevation, every.shape))  # (L, N, 3)
        self.straight_level = np.argmin(np.linalg.norm(rel[None] - moved, axis=-1),
                                        axis=0).astype(np.int64)
        # The fan: `fan` headings about the goal direction at its elevation, half as many
        # on each of the rings TILT above and below it, and straight up and down; at every
        # level but hover.
        ring = np.arange(config.fan) * (TWO_PI / config.fan)
        half = np.arange(config.fan // 2) * (TWO_PI / max(config.fan // 2, 1))
        d_heading = np.concatenate([ring, half, half, [0.0, 0.0]])
        d_elevation = np.concatenate([np.zeros(len(ring)), np.full(len(half), TILT),
                                      np.full(len(half), -TILT), [np.nan, np.nan]])
        absolute = np.concatenate([np.full(len(d_heading) - 2, np.nan),
                                   [0.5 * math.pi, -0.5 * math.pi]])
        per_level = self.n_levels - 1
        self.fan_levels = np.repeat(np.arange(1, self.n_levels), len(d_heading))
        self.fan_headings = np.tile(d_heading, per_level)
        self.fan_relative = np.isnan(np.tile(absolute, per_level))  # else straight up, down
        self.fan_tilts = np.nan_to_num(np.tile(d_elevation, per_level))
        self.fan_absolute = np.nan_to_num(np.tile(absolute, per_level))
        self.n_candidates = 3 + len(self.fan_levels) + config.samples

    def moves(self, levels: np.ndarray, headings: np.ndarray, elevations: np.ndarray,
              uavs: np.ndarray | None = None) -> np.ndarray:
        """(..., 3) float, m: the displacements of controls (...) as flown; uavs: the UAV of
        each control, broadcast with them (default: the last axis is the swarm). Each UAV's
        own speed table and vertical limit (a mixed swarm)."""
        pb = self.pb
        return pb.tau * velocity(pb.speeds(levels, uavs), headings,
                                 pb.flown_elevations(levels, elevations, uavs))

    def candidate_elevations(self, rows: np.ndarray, elevations: np.ndarray,
                             sigma: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The context's, the goal direction's (straight and hover), the fan's and the
        mutations' (by the UAV's step size, reflected into [−π/2, π/2]) elevations."""
        e0, ge = elevations[rows][:, None], self.goal_elevation[rows][:, None]
        mut_e = reflect_elevations(e0 + sigma[:, None] * rng.standard_normal(
            (len(rows), self.config.samples)))
        fan_e = np.where(self.fan_relative, reflect_elevations(ge + self.fan_tilts),
                         self.fan_absolute)
        return np.concatenate([e0, ge, ge, fan_e, mut_e], axis=1)

    def local(self, rows: np.ndarray, cand_l: np.ndarray, cand_h: np.ndarray,
              cand_e: np.ndarray, levels: np.ndarray, headings: np.ndarray,
              elevations: np.ndarray):
        pb = self.pb
        move = self.moves(cand_l, cand_h, cand_e, rows[:, None])  # (r, C, 3)
        start = pb.positions[rows][:, None, :]
        end = start + move
        dist = np.linalg.norm(self.goal[rows][:, None, :] - end, axis=-1)
        low, high = pb.bounds[:, 0], pb.bounds[:, 1]
        vio = (np.maximum(low - end, 0.0) + np.maximum(end - high, 0.0)).sum(axis=-1)
        pen = np.zeros_like(vio)
        endpoint = pb.collision_check is CollisionCheck.ENDPOINT
        if self.nb.shape[1]:
            nb, ok = self.nb[rows], self.nb_valid[rows]  # (r, D)
            held = self.moves(levels[nb], headings[nb], elevations[nb], nb)  # (r, D, 3)
            need = (np.full(nb.shape, pb.d_uav) if pb.uav_radii is None else  # each pair's
                    pb.uav_radii[rows][:, None] + pb.uav_radii[nb] + pb.separation_margin)
            kernels.local_terms_3d(np.ascontiguousarray(start - pb.positions[nb]),
                                   np.ascontiguousarray(move), np.ascontiguousarray(held),
                                   np.ascontiguousarray(ok), need, need + pb.delta, endpoint,
                                   vio, pen)
        if self.no.shape[1]:
            ob, ok = self.no[rows], self.no_valid[rows]
            need = self.need_o[ob]
            kernels.local_terms_3d(np.ascontiguousarray(start - pb.obstacle_centers[ob]),
                                   np.ascontiguousarray(move),
                                   np.ascontiguousarray(pb.obstacle_velocities[ob] * pb.tau),
                                   np.ascontiguousarray(ok), need, need + pb.delta, endpoint,
                                   vio, pen)
        if self.nc.shape[1]:
            assert pb.cylinder_radii is not None and pb.cylinder_z is not None  # has cylinders
            cy, ok = self.nc[rows], self.nc_valid[rows]
            rel = (start - self.axes[cy])[:, None, :, :]
            rel_move = move[:, :, None, :] - self.cylinder_shift
            shape = (pb.cylinder_radii[cy][:, None, :], pb.cylinder_z[cy, 0][:, None, :],
                     pb.cylinder_z[cy, 1][:, None, :])
            swept = min_distance_to_cylinder(rel, rel_move, *shape)
            check = cylinder_distance(rel + rel_move, *shape) if endpoint else swept
            ok = ok[:, None, :]
            need = pb.cylinder_clearance
            vio += np.where(ok, np.maximum(need - check, 0.0), 0.0).sum(axis=2)
            warn = np.where(ok, np.maximum(need + pb.delta - swept, 0.0), 0.0)
            pen += (warn * warn).sum(axis=2)
        return dist, pen, vio

    def totals(self, levels: np.ndarray, headings: np.ndarray, elevations: np.ndarray
               ) -> tuple[float, float, float]:
        pb = self.pb
        _, vio, pen = pb.terms(levels[None, :], headings[None, :], elevations[None, :])
        end = pb.positions + self.moves(levels, headings, elevations)
        dist = np.linalg.norm(self.goal - end, axis=1)
        return (float(dist.mean()), float(vio[0]),
                0.0 if pen is None else float(pen[0]))
