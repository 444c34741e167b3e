"""The closed loop of paper Fig. 1: observe, plan, execute with wind, record.

The planner predicts with eq. (1); the world executes eq. (2), adding the unobserved wind.
Every executed motion is checked for collisions over the whole step (swept), and the run
ends on success, collision or after `max_steps`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from eospp.assignment import assign_targets
from eospp.es import Budget
from eospp.geometry import min_distance_over_step
from eospp.planners import Observation, Planner, make_planner
from eospp.scenario import Instance, Scenario

DENSE_CHECK_UP_TO = 64  # UAVs; above this the executed-motion check uses a k-d tree


@dataclass(frozen=True, eq=False)
class RunResult:
    """Everything one run recorded. T = steps executed, N UAVs, M obstacles."""

    scenario: str
    planner: str
    seed: int | None
    outcome: str  # "success" | "collision" | "timeout" | "interrupted"
    steps: int
    tau: float  # s
    positions: np.ndarray  # (T+1, N, 2) float, m, executed
    obstacle_centers: np.ndarray  # (T+1, M, 2) float, m
    obstacle_radii: np.ndarray  # (M,) float, m
    target_points: np.ndarray  # (N, 2) float, m, the target formation
    assignment: np.ndarray  # (T+1, N) int, target index of each UAV (−1 once dropped out)
    active: np.ndarray  # (T+1, N) bool, still flying
    levels: np.ndarray  # (T, N) int, commanded speed levels
    headings: np.ndarray  # (T, N) float, rad
    wind: np.ndarray  # (T, 2) float, m/s, executed wind
    sum_distance: np.ndarray  # (T,) float, m, after each step (paper Fig. 3-4)
    generations: np.ndarray  # (T,) int
    evaluations: np.ndarray  # (T,) int
    plan_time: np.ndarray  # (T,) float, s, wall time of each plan() call
    feasible: np.ndarray  # (T,) bool
    min_separation: np.ndarray  # (T,) float, m, over the executed motion
    min_clearance: np.ndarray  # (T,) float, m, to obstacle boundaries (inf: no obstacle)
    wind_onset: int | None
    collision: str = ""  # what collided, when outcome == "collision"
    d_uav: float = 1.5
    d_obs: float = 1.0
    s_max: float = 2.0
    arrival_tolerance: float = 0.25
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    @property
    def interrupted(self) -> bool:
        return self.outcome == "interrupted"


def _pair_candidates(start: np.ndarray, within: float) -> tuple[np.ndarray, np.ndarray]:
    n = len(start)
    if n <= DENSE_CHECK_UP_TO:
        i, j = np.triu_indices(n, k=1)
        return i, j
    pairs = cKDTree(start).query_pairs(within, output_type="ndarray")
    return pairs[:, 0], pairs[:, 1]


def executed_separation(start: np.ndarray, end: np.ndarray, horizon: float) -> float:
    """Minimum distance between any two UAVs over the executed straight-line motion.

    start, end: (N, 2) float, m. For large swarms only pairs that start within `horizon`
    plus twice the largest displacement are examined; a minimum above `horizon` is then
    reported as the smallest such pair distance found (or inf), which is all that matters
    for safety.
    """
    if len(start) < 2:
        return float("inf")
    reach = float(np.max(np.linalg.norm(end - start, axis=1)))
    i, j = _pair_candidates(start, horizon + 2.0 * reach)
    if len(i) == 0:
        return float("inf")
    rel0 = start[i] - start[j]
    d = min_distance_over_step(rel0, (end[i] - end[j]) - rel0)
    return float(d.min())


def executed_clearance(start: np.ndarray, end: np.ndarray, centers0: np.ndarray,
                       centers1: np.ndarray, radii: np.ndarray) -> tuple[float, int, int]:
    """Minimum distance from any UAV to any obstacle boundary over the step, and who."""
    if len(centers0) == 0 or len(start) == 0:
        return float("inf"), -1, -1
    rel0 = start[:, None, :] - centers0[None, :, :]
    rel1 = end[:, None, :] - centers1[None, :, :]
    gap = min_distance_over_step(rel0, rel1 - rel0) - radii[None, :]
    u, o = np.unravel_index(int(np.argmin(gap)), gap.shape)
    return float(gap[u, o]), int(u), int(o)


def simulate(instance: Instance, planner: Planner, *, rng: np.random.Generator | None = None,
             seed: int | None = None) -> RunResult:
    """Fly one run of `instance` with `planner`; `rng` drives the observation faults.

    A KeyboardInterrupt ends the run early with outcome "interrupted" and everything
    recorded up to the last completed step.
    """
    sc = instance.scenario
    lim, run, faults = sc.limits, sc.run, sc.faults
    rng = rng if rng is not None else np.random.default_rng()
    n = len(instance.start)
    tau = lim.tau
    bounds = np.asarray(sc.bounds, dtype=float)
    targets = instance.targets
    radii = instance.obstacle_radii
    dropouts: dict[int, list[int]] = {}
    for d in faults.dropouts:
        dropouts.setdefault(d.step, []).append(d.uav)

    pos = instance.start.copy()
    active = np.ones(n, dtype=bool)
    assignment = _assign(sc.assignment, planner, pos, targets, active)
    first = (pos.copy(), instance.obstacles_at(0), assignment.copy(), active.copy())
    # One tuple per completed step, appended in a single call: a Ctrl-C between two steps
    # or in the middle of one leaves a consistent record of the completed steps.
    frames: list[tuple] = []
    outcome, collision = "timeout", ""
    separation_horizon = 2.0 * lim.d_uav

    try:
        for step in range(run.max_steps):
            if step in dropouts:
                active = active.copy()
                active[dropouts[step]] = False
                assignment = np.full(n, -1)
                if active.any():
                    assignment[active] = _assign(sc.assignment, planner, pos, targets, active)
            if not active.any():
                break  # every UAV has dropped out: nothing left to fly (outcome timeout)
            centers = instance.obstacles_at(step)
            obs = _observe(instance, step, pos, active, assignment, centers, rng)
            t0 = time.perf_counter()
            plan = planner.plan(obs)
            elapsed = time.perf_counter() - t0

            velocity = np.zeros((n, 2))
            velocity[active] = plan.velocities  # dropped-out UAVs hover for good
            wind = instance.wind_at(step)
            moving = np.where(active[:, None], velocity + wind, 0.0)
            new_pos = pos + tau * moving  # eq. (2)
            new_centers = instance.obstacles_at(step + 1)

            sep = executed_separation(pos, new_pos, separation_horizon)
            clear, cu, co = executed_clearance(pos, new_pos, centers, new_centers, radii)
            levels = np.full(n, -1)
            levels[active] = plan.levels
            headings = np.full(n, np.nan)
            headings[active] = plan.headings

            pos = new_pos
            goal = np.where(active, np.linalg.norm(pos - targets[assignment], axis=1), 0.0)
            frames.append((levels, headings, wind, float(goal.sum()), plan.generations,
                           plan.evaluations, elapsed, plan.feasible, sep, clear,
                           pos.copy(), new_centers, assignment.copy(), active.copy()))

            if sep < run.collision_distance:
                outcome, collision = "collision", (
                    f"two UAVs came {sep:.3f} m apart at step {step}")
                break
            if clear < 0.0:
                outcome, collision = "collision", (
                    f"UAV {cu} entered obstacle {co} at step {step}")
                break
            if np.all(goal[active] <= run.arrival_tolerance):
                outcome = "success"
                break
    except KeyboardInterrupt:
        outcome = "interrupted"

    steps = len(frames)
    m = len(radii)
    cols = list(zip(*frames, strict=True)) if frames else [()] * 14
    rec = dict(zip(("levels", "headings", "wind", "sum_distance", "generations",
                    "evaluations", "plan_time", "feasible", "min_separation",
                    "min_clearance"), cols[:10], strict=True))
    rec_pos, rec_obs, rec_assign, rec_active = (
        [first[k], *cols[10 + k]] for k in range(4))
    return RunResult(
        scenario=sc.name,
        planner=getattr(planner, "name", type(planner).__name__),
        seed=seed,
        outcome=outcome,
        steps=steps,
        tau=tau,
        positions=np.array(rec_pos),
        obstacle_centers=np.array(rec_obs).reshape(steps + 1, m, 2),
        obstacle_radii=radii,
        target_points=targets,
        assignment=np.array(rec_assign),
        active=np.array(rec_active),
        levels=np.array(rec["levels"], dtype=int).reshape(steps, n),
        headings=np.array(rec["headings"], dtype=float).reshape(steps, n),
        wind=np.array(rec["wind"], dtype=float).reshape(steps, 2),
        sum_distance=np.array(rec["sum_distance"], dtype=float),
        generations=np.array(rec["generations"], dtype=int),
        evaluations=np.array(rec["evaluations"], dtype=int),
        plan_time=np.array(rec["plan_time"], dtype=float),
        feasible=np.array(rec["feasible"], dtype=bool),
        min_separation=np.array(rec["min_separation"], dtype=float),
        min_clearance=np.array(rec["min_clearance"], dtype=float),
        wind_onset=instance.wind_onset,
        collision=collision,
        d_uav=lim.d_uav,
        d_obs=lim.d_obs,
        s_max=lim.s_max,
        arrival_tolerance=run.arrival_tolerance,
        extra={"bounds": bounds.tolist()},
    )


def _assign(rule: str, planner: Planner, pos: np.ndarray, targets: np.ndarray,
            active: np.ndarray) -> np.ndarray:
    """Target index of each active UAV: by index under the scenario's "fixed" assignment,
    else the planner's own rule if it has one (CAPT: squared distances), else SPEC §1's."""
    if rule == "fixed":
        return np.flatnonzero(active)
    assign = getattr(planner, "assign", assign_targets)
    return assign(pos[active], targets)


def _observe(instance: Instance, step: int, pos: np.ndarray, active: np.ndarray,
             assignment: np.ndarray, centers: np.ndarray, rng: np.random.Generator
             ) -> Observation:
    """O(t) and the swarm state as the planner sees them (faults applied)."""
    sc = instance.scenario
    faults = sc.faults
    seen = pos[active]
    if faults.position_noise > 0.0:
        seen = seen + rng.normal(0.0, faults.position_noise, size=seen.shape)
    radii = instance.obstacle_radii
    velocities = instance.obstacle_velocities
    clearance = np.full(len(radii), sc.limits.d_obs)
    if faults.sensing_range is not None and len(radii):
        gap = np.linalg.norm(pos[active][:, None, :] - centers[None, :, :], axis=2) - radii
        visible = (gap <= faults.sensing_range).any(axis=0)
        centers, radii = centers[visible], radii[visible]
        velocities, clearance = velocities[visible], clearance[visible]
    hovering = pos[~active]
    if len(hovering):
        centers = np.vstack([centers, hovering])
        radii = np.concatenate([radii, np.zeros(len(hovering))])
        velocities = np.vstack([velocities, np.zeros((len(hovering), 2))])
        clearance = np.concatenate([clearance, np.full(len(hovering), sc.limits.d_uav)])
    return Observation(
        step=step,
        positions=seen,
        targets=instance.targets[assignment[active]],
        obstacle_centers=centers,
        obstacle_radii=radii,
        obstacle_velocities=velocities,
        obstacle_clearance=clearance,
        limits=sc.limits,
        bounds=np.asarray(sc.bounds, dtype=float),
        uav_ids=np.flatnonzero(active),
    )


def run(scenario: Scenario, planner: str = "eospp", seed: int = 0,
        budget: Budget | None = None) -> RunResult:
    """One run by name: the world, the planner and the faults each get their own stream
    spawned from `seed`, so the same seed gives the same world for every planner."""
    world_ss, planner_ss, fault_ss = np.random.SeedSequence(seed).spawn(3)
    instance = scenario.instantiate(np.random.default_rng(world_ss))
    p = make_planner(planner, scenario, np.random.default_rng(planner_ss), budget)
    return simulate(instance, p, rng=np.random.default_rng(fault_ss), seed=seed)
