"""CBF safety filter peer: single-integrator barrier certificates (Wang, Ames, Egerstedt 2017).

As the Robotarium filters its robots' velocities: a nominal velocity towards each target,
then one QP per step over all UAVs,

    min_u  Σ_i ‖u_i − u_nom,i‖²
    s.t.   2 (p_i − p_j)·(u_i − u_j) ≥ −γ h_ij,   h_ij = ‖p_i − p_j‖² − d_uav²      (pairs)
           2 (p_i − c_o)·(u_i − v_o) ≥ −γ h_io,   h_io = ‖p_i − c_o‖² − (r_o + d_o)²  (obstacles)
           a_k·u_i ≤ s_max cos(π/K), k = 1..K                                      (speed)

Form and gain, chosen for this scale: the Robotarium's cubic α(h) = γ h³ (gain 100 at a
0.17 m safety radius) explodes at metre scale, so α is linear, α(h) = γ h with
γ = 0.5 / τ = 2.5 s⁻¹. Because h is quadratic in the relative position, for a motion held
over one step h(s) = h + 2 s r·Δu + s² ‖Δu‖² ≥ (1 − γ s) h ≥ 0 for all s ∈ [0, τ]: with
γ τ = 0.5 < 1 a feasible solution keeps every pair and obstacle safe over the whole predicted
step (the swept check of docs/model.md, The problem), not just at its end, and h at most halves per
step. The speed limit ‖u_i‖ ≤ s_max is a cone, not a QP constraint: it is the regular K-gon
(K = 16) inscribed in the speed circle, so the filter never exceeds s_max and loses at most
2 % of it. The wind is unobserved, as for EOSPP.

A mixed swarm: each pair's barrier uses its own separation,
h_ij = ‖p_i − p_j‖² − required_separation(r_i, r_j)², and each UAV's nominal velocity and
speed polygon its own top speed.

In 3D the same QP in (vx, vy, vz): pairs and spheres as above with 3-vectors;
each static vertical cylinder (a building) by the point q_ic of it nearest to UAV i
(`cylinder_nearest_points`, side or caps), h_ic = ‖p_i − q_ic‖² − d_obs², as a static
sphere of radius 0 at q_ic. The cylinder is convex and lies behind the plane through q_ic
normal to p_i − q_ic, so the bound on h over the step above keeps the distance to that plane,
and so to the cylinder, at least d_obs. The speed limit is the polyhedron of
SPEED_RINGS × K faces (and the two poles) inscribed in the sphere of radius s_max (scaled by
its circumradius, so it loses at most 3.7 % of s_max); the workspace in z (floor and ceiling,
α(h) = γ h on h = z − z_min and z_max − z) and `max_vertical_speed` are bounds on v_z. The
nominal velocity is scaled down along itself to the vertical speed limit first (as CAPT
does), so a UAV that must climb more than it must fly flies its straight line slower.
A mixed swarm's vertical limit is each UAV's class's (`Observation.vertical_speeds`).

Infeasible QP (a pair or obstacle already inside its barrier, e.g. pushed there by wind,
or a moving obstacle too fast to escape): the barrier constraints become soft, each with a
slack s ≥ 0 weighted SLACK_WEIGHT ≫ 1, which is always feasible (u = 0 with large slack);
should even that fail the UAVs hover (u = 0). Either way the plan says feasible = False.
Solved with `qpsolvers` and the Clarabel interior-point backend.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
from scipy import sparse

from eospp import portable
from eospp.geometry.distance import cylinder_nearest_points
from eospp.observation import Observation, Plan, required_separation
from eospp.planners.velocity import preferred_velocities, velocity_plan

BARRIER_STEP = 0.5  # γ τ: h may at most halve in one step (γ = 2.5 1/s at τ = 0.2 s)
SPEED_SIDES = 16  # K, sides of the inscribed speed polygon (3D: faces per ring)
SPEED_RINGS = (0.0, 22.5, -22.5, 45.0, -45.0, 67.5, -67.5)  # deg, 3D: the elevations of
# the speed polyhedron's rings of face normals (plus straight up and down)
SLACK_WEIGHT = 1.0e4  # weight of the squared slack in the relaxed QP
SOLVER = "clarabel"


def _require_qpsolvers():
    from eospp.planners.base import require_extra

    module = require_extra("qpsolvers", "cbf")
    if SOLVER not in module.available_solvers:
        from eospp.planners.errors import PlannerUnavailable

        raise PlannerUnavailable(f"planner 'cbf' needs the {SOLVER} QP solver: "
                                 'pip install "eospp[peers]"')
    return module


def barrier_rows(pos: np.ndarray, centers: np.ndarray, keep: np.ndarray,
                 velocities: np.ndarray, d_uav: float, s_max: float, gamma: float,
                 radii: np.ndarray | None = None, nearest: np.ndarray | None = None,
                 clearance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Barrier constraints as G u ≤ h over u = (u_1x, u_1y(, u_1z), …): pairs first, then
    obstacles, then (3D) cylinders; G sparse (CSR, two or one UAV's D entries a row).

    pos: (N, D) m; centers: (M, D) m; keep: (M,) m, r_o + clearance; velocities: (M, D) m/s;
    radii: (N,) m, a mixed swarm's (pairs keep required_separation(r_i, r_j), not d_uav;
    s_max is then the fastest UAV's); nearest: (N, C, 3) m, 3D, the point of each static
    cylinder nearest to each UAV, kept `clearance` (d_obs) clear. Rows that no control
    within the speed limit could make active are left out.
    """
    n, dim = pos.shape
    rows: list[tuple[list[int], np.ndarray]] = []  # (columns, values) of each row
    rhs: list[float] = []
    i, j = np.triu_indices(n, k=1)
    r = pos[i] - pos[j]
    dist = np.linalg.norm(r, axis=1)
    need = d_uav if radii is None else required_separation(radii[i], radii[j])
    h = dist**2 - need**2
    # inactive when 2 |r| (2 s_max) ≤ γ h for every admissible u: skip those pairs
    live = 4.0 * s_max * dist > gamma * h
    for a, b, rr, hh in zip(i[live], j[live], r[live], h[live], strict=True):
        rows.append(([*range(dim * a, dim * a + dim), *range(dim * b, dim * b + dim)],
                     np.concatenate([-2.0 * rr, 2.0 * rr])))
        rhs.append(gamma * hh)
    if len(centers):
        ro = pos[:, None, :] - centers[None, :, :]  # (N, M, D)
        _obstacle_rows(ro, keep, velocities, s_max, gamma, rows, rhs)
    if nearest is not None and nearest.shape[1]:
        c = nearest.shape[1]  # static points of radius 0
        _obstacle_rows(pos[:, None, :] - nearest, np.full(c, clearance), np.zeros((c, dim)),
                       s_max, gamma, rows, rhs)
    return _sparse_rows(rows, dim * n), np.array(rhs, dtype=float)


def _sparse_rows(rows: list[tuple[list[int], np.ndarray]], width: int) -> sparse.csr_matrix:
    """The CSR matrix of `rows` ((columns, values) each), exact zeros dropped."""
    columns = [c for c, _ in rows]
    g = sparse.csr_matrix((np.concatenate([v for _, v in rows]) if rows else np.zeros(0),
                           np.concatenate(columns).astype(np.intp) if rows
                           else np.zeros(0, np.intp),
                           np.concatenate([[0], np.cumsum([len(c) for c in columns])])
                           .astype(np.intp)), shape=(len(rows), width))
    g.eliminate_zeros()
    return g


def _obstacle_rows(ro: np.ndarray, keep: np.ndarray, velocities: np.ndarray, s_max: float,
                   gamma: float, rows: list[tuple[list[int], np.ndarray]],
                   rhs: list[float]) -> None:
    """Append the live barrier rows of UAV/obstacle pairs: ro (N, M, D) m, each UAV minus
    each obstacle's centre; keep (M,) m; velocities (M, D) m/s."""
    dim = ro.shape[2]
    dist_o = np.linalg.norm(ro, axis=2)
    h_o = dist_o**2 - keep[None, :] ** 2
    reach = s_max + np.linalg.norm(velocities, axis=1)[None, :]
    live_o = 2.0 * dist_o * reach > gamma * h_o
    for a, o in zip(*np.nonzero(live_o), strict=True):
        rows.append(([*range(dim * a, dim * a + dim)], -2.0 * ro[a, o]))
        # 2 r·u ≥ −γ h + 2 r·v_o
        rhs.append(gamma * h_o[a, o] - 2.0 * float(ro[a, o] @ velocities[o]))


def speed_rows(n: int, s_max: float | np.ndarray, sides: int = SPEED_SIDES
               ) -> tuple[np.ndarray, np.ndarray]:
    """a_k·u_i ≤ s_max cos(π/K): the K-gon inscribed in the circle of radius s_max (a
    number, or (N,) m/s: each UAV's own); G sparse (CSR)."""
    angles = 2.0 * np.pi * (np.arange(sides) + 0.5) / sides
    faces = np.column_stack([portable.cos(angles), portable.sin(angles)])  # (K, 2)
    g = _block_rows(faces, n)
    if np.ndim(s_max):
        return g, np.repeat(np.asarray(s_max, dtype=float) * portable.cos(math.pi / sides), sides)
    return g, np.full(n * sides, s_max * portable.cos(math.pi / sides))


@functools.cache
def speed_faces_3d() -> tuple[np.ndarray, float]:
    """The 3D speed polyhedron: (F, 3) unit face normals (SPEED_RINGS × SPEED_SIDES, then
    up and down) and the offset, as a fraction of s_max, at which every vertex lies on or
    inside the sphere of radius s_max (1 / the circumradius of the faces at offset 1)."""
    from scipy.spatial import HalfspaceIntersection

    azimuth = 2.0 * np.pi * (np.arange(SPEED_SIDES) + 0.5) / SPEED_SIDES
    rings = [np.column_stack([portable.cos(e) * portable.cos(azimuth),
                              portable.cos(e) * portable.sin(azimuth),
                              np.full(SPEED_SIDES, portable.sin(e))])
             for e in np.radians(SPEED_RINGS)]
    normals = np.vstack([*rings, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    corners = HalfspaceIntersection(np.column_stack([normals, -np.ones(len(normals))]),
                                    np.zeros(3)).intersections
    return normals, 1.0 / float(np.linalg.norm(corners, axis=1).max())


def speed_rows_3d(n: int, s_max: float | np.ndarray, low: np.ndarray, high: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The 3D speed limit and the bounds on v_z as G u ≤ h over u = (u_1x, u_1y, u_1z, …),
    G sparse (CSR):
    each UAV's polyhedron inscribed in the sphere of radius s_max (a number, or (N,) m/s),
    then low_i ≤ u_iz ≤ high_i (low, high: (N,) m/s, low ≤ 0 ≤ high)."""
    faces, inscribed = speed_faces_3d()
    vertical = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    g = sparse.vstack([_block_rows(faces, n), _block_rows(vertical, n)], format="csr")
    top = np.broadcast_to(np.asarray(s_max, dtype=float), (n,))
    return g, np.concatenate([np.repeat(top * inscribed, len(faces)),
                              np.column_stack([high, -low]).ravel()])


def _block_rows(block: np.ndarray, n: int) -> sparse.csr_matrix:
    """(n K, n D) CSR: `block` (K, D) on the diagonal once per UAV, exact zeros dropped."""
    g = sparse.block_diag([block] * n, format="csr") if n else sparse.csr_matrix(
        (0, 0))
    g.eliminate_zeros()
    return g


class CBFPlanner:
    """Nominal go-to-target velocities filtered by one barrier-certificate QP per step."""

    name = "cbf"
    mixed_swarms = True  # per-pair barriers and per-UAV speed polygons
    dimensions = (2, 3)  # the QP in (vx, vy), or in (vx, vy, vz)

    def __init__(self, *, gamma: float | None = None):
        self._qp = _require_qpsolvers()
        self.gamma = gamma

    def plan(self, observation: Observation) -> Plan:
        lim = observation.limits
        pos = observation.positions
        n = len(pos)
        levels = np.asarray(lim.speed_levels, dtype=float)
        s_max, tau = float(levels.max()), lim.tau
        gamma = self.gamma if self.gamma is not None else BARRIER_STEP / tau
        top: float | np.ndarray = s_max
        if observation.mixed:  # each UAV's own top speed
            top = observation.speed_table().max(axis=1)
            s_max = float(top.max())
        nominal = preferred_velocities(pos, observation.targets, top, tau)
        keep = observation.obstacle_radii + observation.obstacle_clearance
        # 3D adds constraints, not only a column: the vertical speed bounds (low, high) and
        # the buildings' barriers at their nearest points; a 2D step has neither.
        nearest, vertical = None, None
        if observation.dimension == 3:
            nominal, low, high = _vertical_limits(observation, nominal, gamma)
            vertical = (low, high)
            assert observation.cylinder_centers is not None and observation.cylinder_z is not None
            assert observation.cylinder_radii is not None  # empty arrays when none
            axis = np.column_stack([observation.cylinder_centers,
                                    np.zeros(len(observation.cylinder_radii))])
            z = observation.cylinder_z
            nearest = axis[None, :, :] + cylinder_nearest_points(
                pos[:, None, :] - axis[None, :, :], observation.cylinder_radii, z[:, 0],
                z[:, 1])
        gb, hb = barrier_rows(pos, observation.obstacle_centers, keep,
                              observation.obstacle_velocities, lim.d_uav, s_max, gamma,
                              radii=observation.uav_radii, nearest=nearest,
                              clearance=lim.d_obs)
        gs, hs = speed_rows(n, top) if vertical is None else speed_rows_3d(n, top, *vertical)
        u, feasible, message = self._solve(nominal.ravel(), gb, hb, gs, hs)
        u = u.reshape(n, pos.shape[1])
        if vertical is not None:  # within the solver's tolerance, the bounds hold exactly
            u[:, 2] = np.clip(u[:, 2], *vertical)
        return velocity_plan(u, observation, feasible=feasible, message=message)

    def _solve(self, nominal: np.ndarray, gb: sparse.csr_matrix, hb: np.ndarray,
               gs: sparse.csr_matrix, hs: np.ndarray) -> tuple[np.ndarray, bool, str]:
        """The hard QP; else the slack-relaxed one; else hover (gb, gs sparse: a 3D swarm
        of 1,000 UAVs has 116,000 speed rows)."""
        dim = len(nominal)
        p = sparse.eye(dim, format="csc")
        with warnings.catch_warnings():  # an infeasible QP is expected here, and handled
            warnings.simplefilter("ignore", UserWarning)
            u = self._qp.solve_qp(p, -nominal, _csc(sparse.vstack([gb, gs])),
                                  np.concatenate([hb, hs]), solver=SOLVER)
        if u is not None and np.all(np.isfinite(u)):
            return u, True, f"cbf: {len(hb)} barrier rows"
        m = len(hb)
        # variables (u, s): min ‖u − u_nom‖² + W ‖s‖², G_b u − s ≤ h_b, G_s u ≤ h_s, s ≥ 0
        big_p = sparse.diags(np.concatenate([np.ones(dim), np.full(m, SLACK_WEIGHT)]),
                             format="csc")
        q = np.concatenate([-nominal, np.zeros(m)])
        slack = -sparse.eye(m, format="csr")
        g = sparse.bmat([[gb, slack], [gs, None], [None, slack]]) if m else sparse.vstack(
            [gb, gs])
        h = np.concatenate([hb, hs, np.zeros(m)])
        x = self._qp.solve_qp(big_p, q, _csc(g), h, solver=SOLVER)
        if x is not None and np.all(np.isfinite(x)):
            return x[:dim], False, "cbf: QP infeasible, barrier constraints relaxed with slack"
        return np.zeros(dim), False, "cbf: relaxed QP failed too, hovering"


def _csc(g: sparse.spmatrix) -> sparse.csc_matrix:
    """g in canonical CSC (sorted indices, no explicit zeros): the matrix a dense array's
    `csc_matrix` would give, so the solver sees the same problem either way."""
    g = sparse.csc_matrix(g)
    g.eliminate_zeros()
    g.sum_duplicates()
    g.sort_indices()
    return g


def _vertical_limits(observation: Observation, nominal: np.ndarray, gamma: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3D: the nominal velocities (N, 3) m/s scaled down along themselves to each UAV's
    vertical speed limit, and the bounds low ≤ v_z ≤ high, (N,) m/s each: the vertical
    speed limit and the floor's and ceiling's barriers γ (z − z_min), γ (z_max − z), with
    low ≤ 0 ≤ high so that hovering is always admissible."""
    z = observation.positions[:, 2]
    z_min, z_max = observation.bounds[2]
    n = len(z)
    climb = observation.vertical_speeds()
    limit = np.full(n, np.inf) if climb is None else np.broadcast_to(
        np.asarray(climb, dtype=float), (n,))
    vertical = np.abs(nominal[:, 2])
    steep = vertical > limit
    nominal = nominal.copy()
    nominal[steep] *= (limit[steep] / vertical[steep])[:, None]
    high = np.maximum(np.minimum(limit, gamma * (z_max - z)), 0.0)
    low = np.minimum(np.maximum(-limit, -gamma * (z - z_min)), 0.0)
    return nominal, low, high
