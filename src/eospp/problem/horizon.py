"""Multi-step prediction: a step's candidate scored over a horizon.

A candidate is still one control per UAV for the coming step, judged for safety exactly as
the paper does (`StepProblem.evaluate`'s violation: separation, clearance and workspace over
that one step). What changes is what it is ranked by among the feasible ones: the first
control is followed by a *guided rollout* of H − 1 further steps, in which every UAV keeps
its speed level and steers for its anchor (`Guide`), and every observed obstacle moves on
at its observed velocity. The candidate's objective is

    J = (1/H) Σ_k [Σ_i cost_i(x_i(k)) + β max_i cost_i(x_i(k))]    stage costs, m
        + λ w_p P(1)                                              the paper's penalty, m²
        + Σ_{k=2..H} γ^(k−1) [λ w_p P(k) + κ D(k)]                 predicted conflicts
        + μ Σ_i s_i τ (1 − cos(α_i − α_i(t−1)))                    turning, m

where cost_i is UAV i's cost-to-go (the geodesic distance of `eospp.problem.guidance`, in
its local model `Guide`), P(k) the paper's warning penalty (docs/model.md, The problem) of the
predicted motion of step k, and D(k) the predicted *violation* (m) of step k: the amount by which a
UAV and an obstacle would come closer than r_o + clearance, swept over the step. A UAV that
races a crossing obstacle then scores a conflict a few steps ahead and one that slows down
does not, so it passes behind. Pairs of UAVs count in steps 2..H only with the weight ρ
(`HorizonWeights.peer`, default 0): every UAV re-plans at every step, so a conflict between
two straight rollouts is not one that will happen, and counting it made UAVs that would
merge into a queue at a gap wait. The stage costs (rather than the cost at the end only)
make arriving early better than arriving late, and make a UAV that has arrived stay rather
than wander off and come back; the β term (the largest stage cost: the swarm's makespan
to go) lets the UAV with the farthest to go pass first where two compete for a gap. With a
drift the turn is measured on the ground track (s_i τ h_i + τ ŵ), and a UAV within a step
of its target pays only a part of it: keeping station against a drift takes a new heading
every step.

With H = 1 the objective is the stage cost of the first step plus the paper's penalty: the
paper's problem, with the distance to the target replaced by the cost-to-go and ranked
linearly (the separable form; exp(mean d) of the paper hides the penalty behind a 25 m
distance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from eospp import portable
from eospp.geometry.distance import min_distance_xy
from eospp.problem.dynamics import Dynamics, achieved_velocity, stopping_distance
from eospp.problem.step import DENSE_PAIRS_UP_TO, Evaluation, StepProblem

ARRIVED = 0.1  # m: a UAV this close to its target is there (half the arrival tolerance)


@dataclass(frozen=True, eq=False)
class Guide:
    """A local model of each UAV's cost-to-go for one planning step.

    cost_i(p) = offsets[i] + |p − anchors[i]|. When UAV i sees its target, the anchor is the
    target and the offset 0 (exact). Otherwise the anchor is a point a few metres along the
    first leg of its shortest path around the static obstacles and the offset the rest of
    the path's length: exact at the UAV's position, with the exact gradient, and an upper
    bound nearby (the path through the anchor exists). Built once per step per UAV
    (`eospp.planners.stages.guide`), so the hot loop never queries the guidance field itself.
    """

    anchors: np.ndarray  # (N, 2) float, m
    offsets: np.ndarray  # (N,) float, m
    final: np.ndarray  # (N,) bool: the anchor is the UAV's target (a rollout stops there)

    @classmethod
    def straight(cls, targets: np.ndarray) -> Guide:
        """Every UAV in sight of its target: cost-to-go = Euclidean distance."""
        targets = np.asarray(targets, dtype=float)
        n = len(targets)
        return cls(targets, np.zeros(n), np.ones(n, dtype=bool))

    def plant_cost(self, points: np.ndarray) -> np.ndarray:
        """Cost-to-go (m) of points (..., N, 2) float, m, under acceleration limits: `cost`
        without the ARRIVED dead zone. A UAV's stopping point, not its position, is scored
        there, and a dead zone would let it drift (wind) or coast out of the tolerance."""
        gap = np.hypot(self.anchors[:, 0] - points[..., 0], self.anchors[:, 1] - points[..., 1])
        return self.offsets + gap

    def cost(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cost-to-go (m) of points (x, y), each (..., N) float, m, for UAV i in column i.

        Within ARRIVED of its target a UAV counts as there (cost 0): station keeping in wind
        then holds still until the drift takes it out, rather than chasing the last
        centimetres with a turn every step."""
        gap = np.hypot(self.anchors[:, 0] - x, self.anchors[:, 1] - y)
        return self.offsets + np.where(self.final, np.maximum(gap - ARRIVED, 0.0), gap)


@dataclass(frozen=True)
class HorizonWeights:
    """How predicted conflicts weigh against progress (see the module docstring)."""

    discount: float = 0.9  # γ, per step ahead
    penalty: float = 0.1  # times w_p: the warning penalty against progress (m² per m)
    conflict: float = 2.0  # κ, per metre of predicted violation of a later step
    peer: float = 0.0  # ρ, times the conflict terms of a later step between two UAVs: both
    # re-plan at every step, so the straight rollout's UAV-UAV conflicts are not ones that
    # will happen (obstacles keep theirs); 1 made a queue at a gap wait for conflicts
    # between UAVs that would merge, 0 passes `narrow-gap` in 107 steps instead of 158
    makespan: float = 1.0  # β, times the largest stage cost-to-go of the swarm (m): of two
    # UAVs in a queue the one with farther to go passes first
    turn: float = 0.25  # μ, per metre of first step times (1 − cos) of the turn from the
    # previous step's heading: among near-equal candidates the straighter flight wins
    pace: float = 10.0  # per metre of step beyond a UAV's pace (`HorizonProblem.pace`): more
    # than the stage costs gain from it over the horizon (about (H + 1) / 2 per metre)
    station_turn: float = 0.3  # times μ for a UAV within a step of its target: keeping
    # station against a drift needs a new heading each step; at full μ the turn outweighs
    # the drift off the target and the swarm waits for UAVs blown out of the arrival band


@dataclass(frozen=True, eq=False)
class HorizonProblem:
    """The step's problem with candidates ranked by a guided rollout over `steps` steps.

    `evaluate` returns an `Evaluation` whose `violation` is the step problem's own (the
    paper's hard constraints, unchanged) and whose `log_fitness` holds the objective J
    above (the optimiser only ranks by it; it is not a logarithm).
    """

    step: StepProblem
    guide: Guide
    steps: int = 5
    weights: HorizonWeights = field(default_factory=HorizonWeights)
    drift: np.ndarray | None = None  # (2,) float, m/s: a uniform drift every predicted step
    # adds (the disturbance observer's estimate); None: eq. (1). Never in the hard constraints
    pace: np.ndarray | None = None  # (N,) int, the highest level each UAV needs (a faster
    # one costs `HorizonWeights.pace` per metre of step beyond it); None: no pace
    previous: np.ndarray | None = None  # (N,) float, rad, the headings flown last step (with
    # a drift: of the ground track, which the turning cost is then measured on)
    _terms: _HorizonTerms = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"steps: must be >= 1, got {self.steps}")
        object.__setattr__(self, "_terms", _HorizonTerms.of(self))

    @property
    def size(self) -> int:
        return self.step.size

    def rollout(self, levels: np.ndarray, headings: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Predicted positions of P candidates over the horizon: x, y, each (H + 1, P, N)
        float, m (row 0: now). levels: (P, N) int; headings: (P, N) float, rad.

        Step 1 is eq. (1) with the candidate's controls. Steps 2..H: every UAV keeps its
        speed level and heads for its anchor; a UAV whose anchor is its target and that is
        nearer to it than one step takes the level whose step lands closest to it (what
        the planner itself does there), and so stops on it. With acceleration limits the
        plant's rollout (`plant_rollout`).
        """
        if self.step.dynamics is not None:
            xs, ys, _ = self.plant_rollout(levels, headings)
            return xs, ys
        pb = self.step
        levels = np.asarray(levels, dtype=np.int64)
        headings = np.asarray(headings, dtype=float)
        p, n = levels.shape
        every = np.broadcast_to(np.arange(len(pb.speed_levels))[:, None],
                                (len(pb.speed_levels), n))
        lengths = pb.speeds(every).T * pb.tau  # (N, L) m, each UAV's step at each level
        held = pb.speeds(levels) * pb.tau
        xs = np.empty((self.steps + 1, p, n))
        ys = np.empty((self.steps + 1, p, n))
        wx, wy = (0.0, 0.0) if self.drift is None else tuple(pb.tau * self.drift)
        xs[0], ys[0] = pb.positions[:, 0], pb.positions[:, 1]
        xs[1] = xs[0] + held * portable.cos(headings) + wx
        ys[1] = ys[0] + held * portable.sin(headings) + wy
        ax, ay = self.guide.anchors[:, 0], self.guide.anchors[:, 1]
        final = self.guide.final
        for k in range(2, self.steps + 1):
            gx, gy = ax - xs[k - 1], ay - ys[k - 1]
            gap = np.hypot(gx, gy)
            # commanded: the step along the way to the anchor, less the drift it will add
            scale = np.minimum(held, gap) / np.maximum(gap, 1e-12)
            cx, cy = gx * scale - wx, gy * scale - wy
            length = np.hypot(cx, cy)
            move = held
            short = final & (gap < held)
            if short.any():
                nearest = pb.speeds(np.argmin(np.abs(length[..., None] - lengths), axis=-1)
                                    ) * pb.tau
                move = np.where(short, nearest, held)
            scale = move / np.maximum(length, 1e-12)
            xs[k] = xs[k - 1] + cx * scale + wx
            ys[k] = ys[k - 1] + cy * scale + wy
        return xs, ys

    def plant_rollout(self, levels: np.ndarray, headings: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`rollout` under acceleration limits, flown through the plant map.

        Step 1 flies the candidate's command from each UAV's current velocity
        (`StepProblem.achieved_velocities`, the world's own map). Steps 2..H: every UAV
        commands its speed level towards its anchor, and, when the anchor is its target, no
        faster than `arrival_speed` (from which it can still stop on the target), less the
        drift; the plant flies v ← achieved_velocity(v, command). Positions move by
        τ (v + drift). Returns x, y (H + 1, P, N) float, m (row 0: now) and the stopping
        points (H, P, N, 2) float, m: where each UAV would come to rest braking at the full
        rate after step k (ground velocity v + drift, as `StepProblem._braking_terms`).
        """
        pb = self.step
        dyn, tau = pb.dynamics, pb.tau
        assert dyn is not None
        levels = np.asarray(levels, dtype=np.int64)
        headings = np.asarray(headings, dtype=float)
        p, n = levels.shape
        held = pb.speeds(levels)  # (P, N) m/s, each UAV's own (a mixed swarm's table)
        drift = np.zeros(2) if self.drift is None else np.asarray(self.drift, dtype=float)
        xs = np.empty((self.steps + 1, p, n))
        ys = np.empty((self.steps + 1, p, n))
        stops = np.empty((self.steps, p, n, 2))
        xs[0], ys[0] = pb.positions[:, 0], pb.positions[:, 1]
        velocity = pb.achieved_velocities(levels, headings)  # (P, N, 2), the step's v'
        anchors, final = self.guide.anchors, self.guide.final
        for k in range(1, self.steps + 1):
            if k > 1:
                gx, gy = anchors[:, 0] - xs[k - 1], anchors[:, 1] - ys[k - 1]
                gap = np.hypot(gx, gy)
                speed = np.where(final, np.minimum(held, arrival_speed(gap, dyn, tau)), held)
                scale = speed / np.maximum(gap, 1e-12)
                command = np.stack([gx * scale, gy * scale], axis=-1) - drift
                velocity = achieved_velocity(velocity, command, dyn, tau)
            ground = velocity + drift
            xs[k] = xs[k - 1] + tau * ground[..., 0]
            ys[k] = ys[k - 1] + tau * ground[..., 1]
            size = np.hypot(ground[..., 0], ground[..., 1])
            ahead = stopping_distance(size, dyn, tau) / np.maximum(size, 1e-12)
            stops[k - 1, ..., 0] = xs[k] + ahead * ground[..., 0]
            stops[k - 1, ..., 1] = ys[k] + ahead * ground[..., 1]
        return xs, ys, stops

    def obstacle_centers_at(self, k: int) -> np.ndarray:
        """(M, 2) float, m: where the horizon predicts the obstacles after k steps (their
        observed velocity held)."""
        pb = self.step
        return pb.obstacle_centers + pb.obstacle_velocities * (pb.tau * k)

    def evaluate(self, levels: np.ndarray, headings: np.ndarray) -> Evaluation:
        """Score P candidates. levels: (P, N) int; headings: (P, N) float, rad."""
        pb, t, w = self.step, self._terms, self.weights
        _, violation, penalty = pb.terms(levels, headings)
        if pb.dynamics is not None:  # the hard constraints above include the braking check
            xs, ys, stops = self.plant_rollout(levels, headings)
            each = self.guide.plant_cost(stops)  # (H, P, N)
        else:
            xs, ys = self.rollout(levels, headings)
            each = self.guide.cost(xs[1:], ys[1:])  # (H, P, N)
        stage = each.sum(axis=2)  # (H, P)
        objective = stage.mean(axis=0)
        if w.makespan > 0.0:
            objective = objective + w.makespan * each.max(axis=2).mean(axis=0)
        if self.previous is not None and w.turn > 0.0:
            step = pb.speeds(levels) * pb.tau * t.steering
            if self.drift is None:
                turn = step * (1.0 - portable.cos(headings - self.previous))
            else:  # on the ground track, drift included: |d| (1 − cos) = |d| − d · u_prev
                gx = step * portable.cos(headings) + pb.tau * self.drift[0]
                gy = step * portable.sin(headings) + pb.tau * self.drift[1]
                turn = np.hypot(gx, gy) - (gx * portable.cos(self.previous)
                                           + gy * portable.sin(self.previous))
            objective = objective + w.turn * turn.sum(axis=1)
        if self.pace is not None:
            excess = (pb.speeds(levels) - pb.speeds(self.pace[None, :])) * pb.tau
            objective = objective + w.pace * np.maximum(excess, 0.0).sum(axis=1)
        weight = w.penalty * pb.penalty_weight
        if penalty is not None:
            objective = objective + weight * penalty
        factor = 1.0
        for k in range(2, self.steps + 1):
            factor *= w.discount
            pen, deficit = t.conflicts(xs[k - 1], ys[k - 1], xs[k], ys[k],
                                       self.obstacle_centers_at(k - 1)[t.near_obstacle],
                                       peer=w.peer)
            objective = objective + factor * (weight * pen + w.conflict * deficit)
        return Evaluation(log_fitness=objective, violation=violation,
                          mean_distance=stage[0] / pb.size)


def arrival_speed(gap: np.ndarray, dynamics: Dynamics, tau: float) -> np.ndarray:
    """The fastest speed (m/s) a UAV can fly one step at and still stop within `gap` (m)
    braking at the full rate after it: the largest s with τ s + stopping_distance(s) ≤ gap;
    any shape.

    At s = m a τ the step and the braking fly a τ² m (m + 1) / 2, and in between the
    distance is linear in s, so s = (gap / τ + a τ m (m + 1) / 2) / (m + 1) for the m with
    a τ² m (m + 1) / 2 ≤ gap < a τ² (m + 1) (m + 2) / 2.
    """
    step = dynamics.change(tau)
    g = np.maximum(np.asarray(gap, dtype=float), 0.0)
    m = np.floor((np.sqrt(1.0 + 8.0 * g / (step * tau)) - 1.0) / 2.0)
    return (g / tau + step * m * (m + 1.0) / 2.0) / (m + 1.0)


@dataclass(frozen=True, eq=False)
class _HorizonTerms:
    """The pairs that can interact within the horizon and their thresholds."""

    steering: np.ndarray  # (N,) float, 1: the turning cost applies; 0: a UAV within a step
    # of its target, which keeps station against the drift with whatever heading lands it
    pair_i: np.ndarray  # (K,) int, UAV pairs within reach of each other over the horizon
    pair_j: np.ndarray
    near_uav: np.ndarray  # (Ko,) int, UAV/obstacle pairs within reach over the horizon
    near_obstacle: np.ndarray  # (Ko,) int
    velocities: np.ndarray  # (Ko, 2) float, m/s
    need_o: np.ndarray  # (Ko,) float, m, radius + clearance
    need_p: np.ndarray | float  # (K,) float, m, each pair's separation (d_uav for one class)
    delta: float
    tau: float

    @classmethod
    def of(cls, hp: HorizonProblem) -> _HorizonTerms:
        pb = hp.step
        pos = pb.positions
        n = len(pos)
        reach = float(pb.speed_levels.max()) * pb.tau * hp.steps
        if hp.steps < 2:
            i = j = u = o = np.zeros(0, dtype=np.intp)
        else:
            radius = pb.max_separation + pb.delta + 2.0 * reach
            if hp.weights.peer == 0.0:  # no UAV-UAV term of a later step to compute
                i = j = np.zeros(0, dtype=np.intp)
            elif n <= DENSE_PAIRS_UP_TO:
                i, j = np.triu_indices(n, k=1)
                keep = np.hypot(*(pos[i] - pos[j]).T) < radius
                i, j = i[keep], j[keep]
            else:
                pairs = cKDTree(pos).query_pairs(radius, output_type="ndarray")
                i, j = pairs[:, 0].copy(), pairs[:, 1].copy()
            m = len(pb.obstacle_radii)
            if m:
                gap = np.linalg.norm(pos[:, None, :] - pb.obstacle_centers[None, :, :], axis=2)
                speed = np.hypot(*pb.obstacle_velocities.T) if m else np.zeros(0)
                limit = (pb.obstacle_radii + pb.obstacle_clearance + pb.delta + reach
                         + speed * pb.tau * hp.steps)
                u, o = np.nonzero(gap < limit[None, :])
            else:
                u = o = np.zeros(0, dtype=np.intp)
        to_go = np.hypot(*(hp.guide.anchors - pos).T)
        steering = np.where(hp.guide.final & (to_go <= float(pb.speed_levels.max()) * pb.tau),
                            hp.weights.station_turn, 1.0)
        return cls(steering=steering, pair_i=i, pair_j=j, near_uav=u, near_obstacle=o,
                   velocities=pb.obstacle_velocities[o],
                   need_o=(pb.obstacle_radii + pb.obstacle_clearance)[o],
                   need_p=pb.d_uav if pb.uav_radii is None else pb.pair_separation(i, j),
                   delta=pb.delta, tau=pb.tau)

    def conflicts(self, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray,
                  centers: np.ndarray, peer: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Penalty (m²) and violation (m) of the predicted motion of one step, from (x0, y0)
        to (x1, y1), each (P, N) float, m, with the near obstacles starting the step at
        centers (Ko, 2) m: (P,) each, summed over pairs and obstacles."""
        p = x0.shape[0]
        pen, deficit = np.zeros(p), np.zeros(p)
        i, j = self.pair_i, self.pair_j
        if len(i) and peer > 0.0:
            rx, ry = x0[:, i] - x0[:, j], y0[:, i] - y0[:, j]
            dx, dy = (x1[:, i] - x1[:, j]) - rx, (y1[:, i] - y1[:, j]) - ry
            self._add(pen, deficit, min_distance_xy(rx, ry, dx, dy), self.need_p, peer)
        u = self.near_uav
        if len(u):
            rx, ry = x0[:, u] - centers[:, 0], y0[:, u] - centers[:, 1]
            dx = (x1[:, u] - x0[:, u]) - self.velocities[:, 0] * self.tau
            dy = (y1[:, u] - y0[:, u]) - self.velocities[:, 1] * self.tau
            self._add(pen, deficit, min_distance_xy(rx, ry, dx, dy), self.need_o)
        return pen, deficit

    def _add(self, pen: np.ndarray, deficit: np.ndarray, distance: np.ndarray,
             need: np.ndarray | float, weight: float = 1.0) -> None:
        warn = np.maximum(need + self.delta - distance, 0.0)
        pen += weight * (warn * warn).sum(axis=1)
        deficit += weight * np.maximum(need - distance, 0.0).sum(axis=1)
