"""The step terms of a 2D problem by its own compiled kernel and by the 3D one, side by side.

`StepProblem._terms` keeps two compiled kernels, `kernels.step_terms` (2D, the paper's
arithmetic) and `kernels.step_terms_3d`; this measures what one kernel for both would cost a
2D run. Each 2D problem (the paper's first step, N = 9, and the first step of scale-100) is
posed again in 3D at z = 0 (its discs as spheres, a workspace tall enough never to bind),
and P = λ = 60 candidates are scored by both, level flight in 3D (the same motion, so the
same terms up to rounding: the largest difference is printed). Rounds alternate the two, in
one process; prints the best of the rounds (evaluations of P candidates per second) and the
ratio 3D kernel / 2D kernel.

    python benchmarks/terms_2d_in_3d.py [--rounds 5] [--calls 400]
"""

from __future__ import annotations

import argparse

import numpy as np

from eospp.bench.common import clock, paper_problem, scale_problem
from eospp.problem.step import StepProblem

P = 60  # candidates a call, the ES's λ


def in_3d(pb: StepProblem) -> StepProblem:
    """`pb` (2D) posed in 3D at z = 0, its discs as spheres."""
    def lift(a: np.ndarray) -> np.ndarray:
        return np.column_stack([a, np.zeros(len(a))])
    return StepProblem.build(
        lift(pb.positions), lift(pb.targets), speed_levels=pb.speed_levels, tau=pb.tau,
        d_uav=pb.d_uav, bounds=np.vstack([pb.bounds, [[-1e3, 1e3]]]),
        obstacle_centers=lift(pb.obstacle_centers), obstacle_radii=pb.obstacle_radii,
        obstacle_velocities=lift(pb.obstacle_velocities),
        obstacle_clearance=pb.obstacle_clearance, collision_check=pb.collision_check,
        penalty_weight=pb.penalty_weight, delta=pb.delta)


def rate(pb: StepProblem, levels: np.ndarray, headings: np.ndarray,
         elevations: np.ndarray | None, calls: int) -> float:
    """Calls of `pb.terms` on P candidates per second."""
    t = clock()
    for _ in range(calls):
        pb.terms(levels, headings, elevations)
    return calls / (clock() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=400)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for name, flat in (("paper N=9", paper_problem()), ("scale-100", scale_problem(100))):
        solid = in_3d(flat)
        levels = rng.integers(0, len(flat.speed_levels), (P, flat.size))
        headings = rng.uniform(0.0, 2.0 * np.pi, (P, flat.size))
        level = np.zeros((P, flat.size))
        a, b = flat.terms(levels, headings), solid.terms(levels, headings, level)
        gap = max(float(np.abs(x - y).max()) for x, y in zip(a, b, strict=True)
                  if x is not None and y is not None)
        best2 = best3 = 0.0
        for _ in range(args.rounds):
            best2 = max(best2, rate(flat, levels, headings, None, args.calls))
            best3 = max(best3, rate(solid, levels, headings, level, args.calls))
        print(f"{name}: 2D kernel {best2:,.0f} calls/s, 3D kernel {best3:,.0f} calls/s, "
              f"ratio {best3 / best2:.2f} (terms differ by at most {gap:.1e})")


if __name__ == "__main__":
    main()
