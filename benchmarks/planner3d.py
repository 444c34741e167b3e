"""Plan time per step of the EOSPP planners in 3D (issue 12), without the world: a closed
loop that flies each plan exactly (positions += τ v, no wind) on a 3D built-in.

    PYTHONPATH=src python -m benchmarks.planner3d --scenario 3d-calm --preset guided \
        --seconds 0.2 --steps 40

Prints per step: generations, evaluations, wall time (s) of plan(), and at the end the
median / p99 / max plan time (wall and process CPU; --cpu measures the budget in CPU time,
for a loaded machine), arrival and the smallest separation and clearance flown
(measured with eospp.geometry, independently of the planner's own check).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import eospp
from eospp.geometry.distance import min_distance_over_step, min_distance_to_cylinder
from eospp.observation import Limits, Observation
from eospp.optimizers.budget import Budget
from eospp.planners.presets import eospp_planner
from eospp.planners.settings import PlannerSettings
from eospp.problem.assignment import assign_targets


def observation_of(scenario: eospp.Scenario, instance, positions: np.ndarray,
                   targets: np.ndarray, step: int, velocities: np.ndarray) -> Observation:
    lim = scenario.limits
    return Observation(
        step=step, positions=positions, targets=targets,
        obstacle_centers=instance.obstacle_centers, obstacle_radii=instance.obstacle_radii,
        obstacle_velocities=instance.obstacle_velocities,
        obstacle_clearance=np.full(len(instance.obstacle_radii), lim.d_obs),
        limits=Limits(tau=lim.tau, speed_levels=tuple(lim.speed_levels), d_uav=lim.d_uav,
                      d_obs=lim.d_obs, max_vertical_speed=lim.max_vertical_speed),
        bounds=scenario.bounds if hasattr(scenario, "bounds") else scenario.workspace.bounds,
        velocities=velocities, cylinder_centers=instance.cylinder_centers,
        cylinder_radii=instance.cylinder_radii, cylinder_z=instance.cylinder_z)


def fly(scenario: eospp.Scenario, preset: str, budget: Budget, steps: int, seed: int = 0,
        verbose: bool = True, save: str | None = None, squared: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    instance = scenario.instantiate(rng)
    positions = np.array(instance.start, dtype=float)
    targets = instance.targets[assign_targets(positions, instance.targets, squared=squared)]
    planner = eospp_planner(PlannerSettings(preset=preset), budget, np.random.default_rng(seed))
    lim = scenario.limits
    velocities = np.zeros_like(positions)
    times, cpu, gens, worst_sep, worst_clear, vz = [], [], [], np.inf, np.inf, 0.0
    arrived_at = None
    for step in range(steps):
        obs = observation_of(scenario, instance, positions, targets, step, velocities)
        t0, c0 = time.perf_counter(), time.process_time()
        plan = planner.plan(obs)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        gens.append(plan.generations)
        v = plan.velocities_in(3)
        vz = max(vz, float(np.abs(v[:, 2]).max()))
        move = lim.tau * v
        n = len(positions)
        i, j = np.triu_indices(n, 1)
        if n <= 1500:
            worst_sep = min(worst_sep, float(min_distance_over_step(
                positions[i] - positions[j], move[i] - move[j]).min(initial=np.inf)))
        if len(instance.obstacle_radii):
            c = instance.obstacle_centers  # static spheres in the built-ins measured here
            gap = min_distance_over_step(positions[:, None] - c[None], move[:, None]
                                         ) - instance.obstacle_radii[None]
            worst_clear = min(worst_clear, float(gap.min()))
        if len(instance.cylinder_radii):
            axis = np.column_stack([instance.cylinder_centers,
                                    np.zeros(len(instance.cylinder_radii))])
            gap = min_distance_to_cylinder(positions[:, None] - axis[None], move[:, None],
                                           instance.cylinder_radii[None],
                                           instance.cylinder_z[None, :, 0],
                                           instance.cylinder_z[None, :, 1])
            worst_clear = min(worst_clear, float(gap.min()))
        positions = positions + move
        velocities = v
        dist = np.linalg.norm(targets - positions, axis=1)
        if verbose:
            print(f"step {step:3d} gens {plan.generations:4d} evals {plan.evaluations:6d} "
                  f"t {times[-1]:.4f} s feasible {plan.feasible} max dist {dist.max():.2f} "
                  f"{plan.message[:40]}")
        if arrived_at is None and dist.max() < 0.5:
            arrived_at = step + 1
            break
    t = np.array(times[1:] or times)
    c = np.array(cpu[1:] or cpu)
    out = dict(n=len(positions), steps=len(times), median=float(np.median(t)),
               p99=float(np.quantile(t, 0.99)), max=float(t.max()),
               cpu_median=float(np.median(c)), cpu_p99=float(np.quantile(c, 0.99)),
               cpu_max=float(c.max()), away=int((dist >= 0.5).sum()),
               median_dist=float(np.median(dist)), generations=float(np.median(gens)),
               arrived=arrived_at,
               separation=worst_sep, clearance=worst_clear, max_vz=vz)
    print(out)
    if save:
        np.savez(save, positions=positions, targets=targets, start=instance.start)
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", default="3d-calm")
    p.add_argument("--preset", default="guided")
    p.add_argument("--seconds", type=float, default=None)
    p.add_argument("--generations", type=int, default=None)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--squared", action="store_true",
                   help="assign on squared distances (CAPT's rule) instead of the paper's")
    p.add_argument("--save", default=None, help="an .npz for the final positions and targets")
    p.add_argument("--cpu", action="store_true",
                   help="measure --seconds in process CPU time (a shared machine)")
    a = p.parse_args()
    budget = Budget(seconds=a.seconds, generations=a.generations, cpu_time=a.cpu) if (
        a.seconds is not None or a.generations is not None) else Budget(seconds=0.2,
                                                                         cpu_time=a.cpu)
    fly(eospp.builtin_scenario(a.scenario), a.preset, budget, a.steps, verbose=not a.quiet,
        save=a.save, squared=a.squared)


if __name__ == "__main__":
    main()
