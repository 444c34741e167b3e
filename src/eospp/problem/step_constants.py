"""What a step problem's evaluation needs that does not change within the step: the pair
terms, thresholds and step lengths laid out as the compiled kernels take them
(`eospp.problem.step.StepProblem` builds one on construction; `kernels.step_terms` and
`kernels.step_terms_3d` read it). `of(pb)` takes the `StepProblem`; it is duck-typed here,
since step.py imports this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from eospp import portable


@dataclass(frozen=True, eq=False)
class Step3Constants:
    """What the 3D evaluation needs that does not change within a step.

    Pair terms as in 2D (`StepConstants`): K UAV pairs then Ko UAV/sphere pairs, with
    their relative start rel (K + Ko, 3), the sphere's shift over the step (zero for UAV
    pairs), need and warn; then the UAV/cylinder pairs (cylinder_uav; start relative to
    the axis at z = 0), evaluated in numpy.
    """

    step_length: np.ndarray  # (N, L) float, m, each UAV's speed levels times tau
    elevation_limit: np.ndarray  # (N, L) float, rad: arcsin(min(1, v_z,max,i / s_iℓ))
    positions: np.ndarray  # (N, 3) float, m, C-contiguous
    targets: np.ndarray  # (N, 3) float, m
    bounds: np.ndarray  # (3, 2) float, m
    inside: bool  # every UAV is more than one step from every face of the workspace
    terms: int  # K + Ko + Kc
    first: np.ndarray  # (K,) int
    second: np.ndarray
    near: np.ndarray  # (Ko,) int
    rel: np.ndarray  # (K + Ko, 3) float, m
    shift: np.ndarray  # (K + Ko, 3) float, m
    need: np.ndarray  # (K + Ko,) float, m, d_uav or radius + clearance
    warn: np.ndarray  # (K + Ko,) float, m, need + delta
    cylinder_uav: np.ndarray  # (Kc,) int
    cylinder_start: np.ndarray  # (Kc, 3) float, m
    cylinder_shift: np.ndarray  # (3,) float, m, every cylinder's displacement over the step
    cylinder_shape: tuple[np.ndarray, np.ndarray, np.ndarray]  # (Kc,) radius, bottom, top
    cylinder_need: float  # m, the clearance
    cylinder_warn: float

    @classmethod
    def of(cls, pb: Any) -> Step3Constants:
        pos = np.ascontiguousarray(pb.positions, dtype=float)
        levels = pb.speed_levels
        table = (np.repeat(levels[None, :], len(pos), axis=0) if pb.speed_table is None
                 else pb.speed_table)  # (N, L) m/s, each UAV's levels
        if pb.max_vertical_speed is None:
            limit = np.full(table.shape, 0.5 * np.pi)
        else:
            climb = np.asarray(pb.max_vertical_speed, dtype=float)
            ratio = np.divide(climb if climb.ndim == 0 else climb[:, None], table,
                              out=np.ones(table.shape), where=table > 0.0)
            limit = portable.arcsin(np.minimum(ratio, 1.0))
        reach = float(np.max(levels)) * pb.tau if len(levels) else 0.0
        bounds, velocities, cylinder_velocity = judged_frame(pb)
        margin = 1e-9 * (1.0 + float(np.abs(bounds).max()))
        inside = bool(len(pos) == 0 or (np.all(pos - reach > bounds[:, 0] + margin)
                                        and np.all(pos + reach < bounds[:, 1] - margin)))
        i = np.ascontiguousarray(pb.pair_i, dtype=np.intp)
        j = np.ascontiguousarray(pb.pair_j, dtype=np.intp)
        u = np.ascontiguousarray(pb.near_uav, dtype=np.intp)
        o = np.asarray(pb.near_obstacle, dtype=np.intp)
        cu = np.zeros(0, np.intp) if pb.near_cylinder_uav is None else np.asarray(
            pb.near_cylinder_uav, dtype=np.intp)
        c = np.zeros(0, np.intp) if pb.near_cylinder is None else np.asarray(
            pb.near_cylinder, dtype=np.intp)
        kp = len(i)
        need_o = pb.obstacle_radii[o] + pb.obstacle_clearance[o]
        cyl_c = np.zeros((0, 2)) if pb.cylinder_centers is None else pb.cylinder_centers
        cyl_r = np.zeros(0) if pb.cylinder_radii is None else pb.cylinder_radii
        cyl_z = np.zeros((0, 2)) if pb.cylinder_z is None else pb.cylinder_z
        axis = np.column_stack([cyl_c[c], np.zeros(len(c))])
        need_p = np.full(kp, pb.d_uav) if pb.uav_radii is None else pb.pair_separation(i, j)
        return cls(
            step_length=np.ascontiguousarray(table * pb.tau, dtype=float),
            elevation_limit=np.ascontiguousarray(limit, dtype=float),
            positions=pos,
            targets=np.ascontiguousarray(pb.targets, dtype=float),
            bounds=np.ascontiguousarray(bounds, dtype=float),
            inside=inside,
            terms=kp + len(u) + len(cu),
            first=i,
            second=j,
            near=u,
            rel=np.ascontiguousarray(np.vstack([pos[i] - pos[j],
                                                pos[u] - pb.obstacle_centers[o]])),
            shift=np.ascontiguousarray(np.vstack([np.zeros((kp, 3)),
                                                  velocities[o] * pb.tau])),
            need=np.concatenate([need_p, need_o]),
            warn=np.concatenate([need_p + pb.delta, need_o + pb.delta]),
            cylinder_uav=cu,
            cylinder_start=np.ascontiguousarray(pos[cu] - axis),
            cylinder_shift=np.zeros(3) if cylinder_velocity is None
            else cylinder_velocity * pb.tau,
            cylinder_shape=(np.ascontiguousarray(cyl_r[c]), np.ascontiguousarray(cyl_z[c, 0]),
                            np.ascontiguousarray(cyl_z[c, 1])),
            cylinder_need=pb.cylinder_clearance,
            cylinder_warn=pb.cylinder_clearance + pb.delta,
        )


@dataclass(frozen=True, eq=False)
class StepConstants:
    """What `StepProblem.evaluate` needs that does not change within a step.

    Pair terms are laid out as K UAV pairs followed by Ko UAV/obstacle pairs: relative start
    position (rx, ry), the obstacle's displacement over the step (sx, sy; zero for UAV
    pairs and static obstacles), the thresholds of the violation (need) and of the penalty
    (warn), and the UAVs of each term (first − second for pairs, near for obstacles).
    """

    step_length: np.ndarray  # (N, L) float, m, each UAV's speed levels times tau
    bounds: np.ndarray  # (2, 2) float, m, C-contiguous (what the kernel is compiled for)
    x: np.ndarray  # (N,) float, m
    y: np.ndarray
    tx: np.ndarray  # (N,) float, m, targets
    ty: np.ndarray
    inside: bool  # every UAV is more than one step from the workspace boundary
    n_pairs: int  # K
    n_near: int  # Ko
    terms: int  # K + Ko
    rx: np.ndarray  # (K + Ko,) float, m
    ry: np.ndarray
    need: np.ndarray  # (K + Ko,) float, m, the pair's separation or r_o + clearance
    warn: np.ndarray  # (K + Ko,) float, m, need + delta
    sx: np.ndarray  # (K + Ko,) float, m
    sy: np.ndarray
    first: np.ndarray  # (K,) int
    second: np.ndarray  # (K,) int
    near: np.ndarray  # (Ko,) int

    @classmethod
    def of(cls, pb: Any) -> StepConstants:
        pos, tgt = pb.positions, pb.targets
        n = len(pos)
        # Contiguous index arrays (the k-d tree's pairs are column views): the kernels are
        # compiled for contiguous arrays, and any other layout would compile anew mid-flight.
        i = np.ascontiguousarray(pb.pair_i, dtype=np.intp)
        j = np.ascontiguousarray(pb.pair_j, dtype=np.intp)
        u = np.ascontiguousarray(pb.near_uav, dtype=np.intp)
        o = np.ascontiguousarray(pb.near_obstacle, dtype=np.intp)
        kp, ko = len(i), len(u)
        reach = float(np.max(pb.speed_levels)) * pb.tau if len(pb.speed_levels) else 0.0
        bounds, velocities, _ = judged_frame(pb)
        (x0, x1), (y0, y1) = bounds
        margin = 1e-9 * (1.0 + max(abs(x0), abs(x1), abs(y0), abs(y1)))
        inside = bool(n == 0 or (
            np.all(pos[:, 0] - reach > x0 + margin) and np.all(pos[:, 0] + reach < x1 - margin)
            and np.all(pos[:, 1] - reach > y0 + margin)
            and np.all(pos[:, 1] + reach < y1 - margin)))
        need_o = pb.obstacle_radii[o] + pb.obstacle_clearance[o]
        if pb.uav_radii is None:
            need_p, warn_p = np.full(kp, pb.d_uav), np.full(kp, pb.d_uav + pb.delta)
        else:
            need_p = pb.pair_separation(i, j)
            warn_p = need_p + pb.delta
        # writable and C-contiguous, the one layout the kernel is compiled for
        step_length = (np.repeat((pb.speed_levels * pb.tau)[None, :], n, axis=0)
                       if pb.speed_table is None
                       else np.ascontiguousarray(pb.speed_table * pb.tau, dtype=float))
        return cls(
            step_length=step_length,
            bounds=np.ascontiguousarray(bounds, dtype=float),
            x=np.ascontiguousarray(pos[:, 0]),
            y=np.ascontiguousarray(pos[:, 1]),
            tx=np.ascontiguousarray(tgt[:, 0]),
            ty=np.ascontiguousarray(tgt[:, 1]),
            inside=inside,
            n_pairs=kp,
            n_near=ko,
            terms=kp + ko,
            rx=np.concatenate([pos[i, 0] - pos[j, 0], pos[u, 0] - pb.obstacle_centers[o, 0]]),
            ry=np.concatenate([pos[i, 1] - pos[j, 1], pos[u, 1] - pb.obstacle_centers[o, 1]]),
            need=np.concatenate([need_p, need_o]),
            warn=np.concatenate([warn_p, need_o + pb.delta]),
            sx=np.concatenate([np.zeros(kp), velocities[o, 0] * pb.tau]),
            sy=np.concatenate([np.zeros(kp), velocities[o, 1] * pb.tau]),
            first=i,
            second=j,
            near=u,
        )


def judged_frame(pb: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The workspace bounds (D, 2) m, the obstacles' velocities (M, D) m/s and the
    cylinders' velocity (3,) m/s (None: static) the hard constraints are checked with: the
    problem's own, or with a `constraint_drift` w those of the frame that drifts with the
    UAVs (bounds less τ w, every obstacle and cylinder moving at its velocity − w but other
    UAVs' discs, which drift as the UAVs do)."""
    w = pb.constraint_drift
    if w is None:
        return pb.bounds, pb.obstacle_velocities, pb.cylinder_velocity
    cylinder = None if pb.dimension == 2 else (
        (np.zeros(3) if pb.cylinder_velocity is None else pb.cylinder_velocity) - w)
    velocities = np.array(pb.obstacle_velocities, dtype=float)
    solid = slice(None) if pb.obstacle_uavs is None else ~pb.obstacle_uavs
    velocities[solid] -= w
    return pb.bounds - pb.tau * w[:, None], velocities, cylinder
