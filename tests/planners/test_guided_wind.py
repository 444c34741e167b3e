"""The guided preset in a steady wind keeps its margins: a 2D step's hard constraints
predict the disturbance observer's drift (`StepProblem.constraint_drift`)."""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.results.metrics import compute_metrics
from eospp.scenario import scenario_from_dict
from eospp.world.loop import run

D_OBS = 1.0  # m


def gap_in_a_cross_wind() -> dict:
    """One UAV through a wall of unit discs with a gap 0.2 m wider than its margins
    (r_o + d_obs = 2 m from each side's disc; the discs at y = ±2.1 m), a steady 0.5 m/s
    wind across it (0.1 m a step, towards the upper disc) from the first step."""
    obstacles = [{"center": [13.0, float(side * y)], "radius": 1.0}
                 for y in np.arange(2.1, 10.5, 2.0) for side in (1, -1)]
    return {
        "workspace": {"bounds": [[0.0, 30.0], [-10.0, 10.0]]},
        "swarm": {"start": {"kind": "points", "points": [[6.0, 0.0]]},
                  "target": {"kind": "points", "points": [[20.0, 0.0]]}},
        "limits": {"tau": 0.2, "speed_levels": [0.0, 0.75, 1.5, 2.0], "d_uav": 1.5,
                   "d_obs": D_OBS},
        "run": {"max_steps": 80},
        "obstacles": obstacles,
        "wind": {"velocity": [0.0, 0.5], "onset_step": 0},
    }


def test_a_uav_through_a_narrow_gap_in_a_cross_wind_keeps_d_obs() -> None:
    # Before the constraints predicted the drift, the step held the UAV at the upper
    # disc's margin and the wind took it 0.009 m inside (min clearance 0.991 m, 1 step).
    scenario = scenario_from_dict(gap_in_a_cross_wind(), default_name="gap-wind")
    result = run(scenario, "eospp", seed=0, budget=Budget(generations=10))
    m = compute_metrics(result)
    assert result.outcome == "success"
    assert m.safety_violations == 0
    assert m.min_clearance >= D_OBS - 1e-9, m.min_clearance
    assert m.min_clearance < D_OBS + 0.1  # it did fly the gap, at its margin
