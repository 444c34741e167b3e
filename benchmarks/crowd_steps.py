"""Where the crowd family's steps go: per run of a families sweep, the steps' worth of
progress the last UAV to arrive loses (0.4 m a step at 2 m/s, τ = 0.2 s, less its progress
towards its target), split into the steps it spends near a disc (within 2 m plus d_obs plus
the largest radius of a disc's edge) and elsewhere.

    python benchmarks/crowd_steps.py [out/crowd20/runs/crowd/runs]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

NEAR = 2.0  # m beyond d_obs and the largest radius
STEP = 0.4  # m, s_max τ


def lost(path: Path) -> tuple[int, float, float]:
    """(steps, lost near a disc, lost elsewhere) of one eospp run's trajectory.npz."""
    d = np.load(path, allow_pickle=True)
    positions, centers, radii = d["positions"], d["obstacle_centers"], d["obstacle_radii"]
    targets = d["target_points"][d["assignment"]]  # (T + 1, N, 2) m
    remaining = np.linalg.norm(positions - targets, axis=2)
    last = int(np.argmax((remaining > d["arrival_tolerance"]).sum(axis=0)))
    edge = np.linalg.norm(positions[:-1, last, None] - centers[:-1], axis=2) - radii
    near = edge.min(axis=1) < radii.max() + float(d["d_obs"]) + NEAR
    short = np.clip(STEP + np.diff(remaining[:, last]), 0.0, None) / STEP
    return len(positions) - 1, float(short[near].sum()), float(short[~near].sum())


def main() -> None:
    runs = Path(sys.argv[1] if len(sys.argv) > 1 else "out/crowd20/runs/crowd/runs")
    rows = [lost(p) for p in sorted(runs.glob("crowd-*__eospp__*.npz"))]
    for path, (steps, near, elsewhere) in zip(sorted(runs.glob("crowd-*__eospp__*.npz")),
                                              rows, strict=True):
        print(f"{path.name.split('__')[0]:10s} {steps:4d} steps, lost {near:5.1f} near a "
              f"disc, {elsewhere:5.1f} elsewhere")
    mean = np.mean(rows, axis=0)
    print(f"mean       {mean[0]:.1f} steps, lost {mean[1]:.1f} near a disc, {mean[2]:.1f} "
          "elsewhere")


if __name__ == "__main__":
    main()
