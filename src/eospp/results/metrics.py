"""What a run is judged by (docs/model.md, A run), and the lower bounds reported beside it.

Two things are judged on every planner alike:

- `makespan_lower_bound` (steps): no run that keeps the hard constraints can arrive sooner,
  whatever assignment a planner makes (`makespan_way`, `steps_to_cover`).
- `congestion_lower_bound` (steps): neither, because the UAVs that must pass one gap share
  it (a flow cut, `eospp.results.bounds`) or must cross a moving obstacle's way where and
  when it leaves it free (a swept cut, `eospp.results.moving_cut`); `lower_bound` is the
  larger of the two.
- Smoothness: mean |Δheading| (rad) and mean |Δspeed| (m/s) between consecutive steps of
  each UAV, on the executed motion (`smoothness`).

A mixed swarm (`RunResult.top_speeds`) is bounded in time, not distance: each
UAV's steps at its own top speed, and the makespan bound over the assignment least in the
longest time (`_mixed_makespan_lower_bound`; in 3D with each UAV's vertical limit too).

In 3D every distance is a 3D one: the lower bounds' straight lines, the makespan
way (straight lines in 3D: the geodesic round obstacles is planar, and a straight line is
never longer than any way round spheres or cylinders, so it stays a valid, weaker bound;
the makespan bound also covers each UAV's climb or descent at `max_vertical_speed`,
`_makespan_lower_bound_3d`),
min clearance (the record's, to spheres and cylinders alike), the workspace in z, and
the heading change is the angle between consecutive 3D velocities, which holds the change
of elevation as well as of heading (in 2D it is |Δheading|, wrapped to [0, π]).

The makespan and path-length bounds are computed in `eospp.results.makespan`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from eospp import portable
from eospp.geometry.heading import wrap_signed
from eospp.results.bounds import congestion_lower_bound
from eospp.results.makespan import _fewest_steps_3d as _fewest_steps_3d  # importable here too
from eospp.results.makespan import _leg_bounds, lower_bounds, makespan_lower_bound
from eospp.results.makespan import _makespan_lower_bound_3d as _makespan_lower_bound_3d
from eospp.results.makespan import _steps_3d as _steps_3d
from eospp.results.makespan import along_wind_bound as along_wind_bound
from eospp.results.makespan import makespan_way as makespan_way
from eospp.results.makespan import static_obstacles as static_obstacles
from eospp.results.makespan import steps_to_cover as steps_to_cover
from eospp.world.record import RunResult

HEADING_SPEED_FLOOR = 0.05  # × s_max: slower executed motion has no heading to compare


@dataclass(frozen=True)
class Metrics:
    success: bool
    outcome: str
    steps: int
    flight_time: float  # s
    path_length: float  # m, summed over UAVs
    min_separation: float  # m, over the executed motion
    min_clearance: float  # m, to obstacle boundaries (inf without obstacles)
    safety_violations: int  # steps with separation < d_uav or clearance < d_obs
    workspace_violations: int  # steps that end with a UAV outside the workspace bounds
    mean_generations: float
    plan_time_ms_p50: float
    plan_time_ms_p99: float
    plan_time_ms_max: float
    infeasible_steps: int  # steps whose plan satisfied no hard constraint set
    lower_bound_steps: int
    lower_bound_path_length: float  # m
    makespan_lower_bound: int  # steps, whatever the assignment
    congestion_lower_bound: int  # steps, a flow or swept cut (results/bounds.py)
    lower_bound: int  # steps, the larger of the two
    mean_heading_change: float  # rad, mean |Δheading| per UAV-step (nan: none to compare)
    mean_speed_change: float  # m/s, mean |Δspeed| per UAV-step (nan: none to compare)

    def to_dict(self) -> dict[str, Any]:
        return {k: _jsonable(v) for k, v in asdict(self).items()}


def _jsonable(value: Any) -> Any:
    """JSON has no inf: report an unbounded distance as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def smoothness(result: RunResult) -> tuple[float, float]:
    """(rad, m/s): mean |Δheading| and mean |Δspeed| between consecutive steps of each UAV
    (in 3D the angle between consecutive velocities, see the module docstring).

    On the executed velocities Δp / τ, wind included, so every planner is judged on what
    it flew, continuous or level speeds alike (a speed-level planner's commanded heading at
    level 0 is arbitrary). Over the UAV-steps flown in both steps; the heading change
    (wrapped to [0, π]) only where both speeds are at least HEADING_SPEED_FLOOR × s_max.
    nan when there is no such pair.
    """
    if result.steps < 2:
        return math.nan, math.nan
    velocity = np.diff(result.positions, axis=0) / result.tau  # (T, N, D) m/s
    speed = np.linalg.norm(velocity, axis=2)  # (T, N)
    flown = result.active[1:]  # (T, N): UAV flying during step t
    both = flown[1:] & flown[:-1]
    speed_change = np.abs(np.diff(speed, axis=0))[both]
    if result.dimension == 2:
        heading = portable.arctan2(velocity[..., 1], velocity[..., 0])
        turn = np.abs(wrap_signed(np.diff(heading, axis=0)))
    else:  # the angle between consecutive velocities: heading and elevation change
        a, b = velocity[:-1], velocity[1:]
        turn = portable.arctan2(np.linalg.norm(np.cross(a, b), axis=2), np.sum(a * b, axis=2))
    moving = speed >= HEADING_SPEED_FLOOR * result.s_max
    turning = both & moving[1:] & moving[:-1]
    return _mean_or_nan(turn[turning]), _mean_or_nan(speed_change)


def _mean_or_nan(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else math.nan
def leg_metrics(result: RunResult) -> list[dict[str, Any]]:
    """Per leg of a show sequence (one entry without waypoints): the steps flown in it
    (until its formation was reached and held, or the run ended), the steps to reach it,
    its lower bound from where the leg began (from rest), path length, min separation and
    clearance, and safety violations."""
    legs = result.legs()
    bad = violations(result)
    moves = np.linalg.norm(np.diff(result.positions, axis=0), axis=2).sum(axis=1)  # (T,)
    out = []
    for leg in np.unique(legs):
        steps = np.flatnonzero(legs == leg)
        first = int(steps[0])
        lb_steps, lb_path = _leg_bounds(result, result.positions[first],
                                        result.assignment[first + 1])
        targets = result.target_points[result.assignment[steps + 1]]
        gaps = np.linalg.norm(result.positions[steps + 1] - targets, axis=2)
        gaps = np.where(result.active[steps + 1], gaps, 0.0).max(axis=1)
        reached = np.flatnonzero(gaps <= result.arrival_tolerance)
        out.append(_jsonable_dict({
            "leg": int(leg), "steps": len(steps),
            "arrival_steps": int(reached[0]) + 1 if len(reached) else None,
            "lower_bound_steps": lb_steps, "lower_bound_path_length": lb_path,
            "path_length": float(moves[steps].sum()),
            "min_separation": float(result.min_separation[steps].min()),
            "min_clearance": float(result.min_clearance[steps].min()),
            "safety_violations": int(bad[steps].sum()),
        }))
    return out


def plant_metrics(result: RunResult) -> dict[str, Any]:
    """How the plant followed the set-points: tracking error (m/s) mean and max
    over the steps, and the largest shortfall of separation and clearance (m) of the flown
    paths below the straight-line motion of eq. (2) for the same set-points."""
    def stat(values: np.ndarray | None, how: str) -> float | None:
        if values is None or not len(values):
            return None
        return float(values.mean() if how == "mean" else values.max())

    return _jsonable_dict({
        "plant": result.plant,
        "max_acceleration": result.max_acceleration,
        "tracking_error_mean": stat(result.tracking_error, "mean"),
        "tracking_error_max": stat(result.tracking_error, "max"),
        "separation_shortfall_max": stat(result.separation_shortfall, "max"),
        "clearance_shortfall_max": stat(result.clearance_shortfall, "max"),
    })


def _jsonable_dict(d: dict[str, Any]) -> dict[str, Any]:
    return {k: _jsonable(v) for k, v in d.items()}


def violations(result: RunResult) -> np.ndarray:
    """(T,) bool: the steps whose executed motion came closer than d_uav to another UAV or
    than d_obs to an obstacle boundary (docs/model.md, A run, `Metrics.safety_violations`)."""
    return (result.min_separation < result.d_uav) | (result.min_clearance < result.d_obs)


def workspace_violations(result: RunResult) -> int:
    """Steps whose executed end positions put some UAV outside the workspace bounds.

    The planner keeps its predicted motion inside (a hard constraint), but the unobserved
    wind executes another one (eq. 2): a UAV hovering by a wall is blown out of it."""
    end = result.positions[1:]  # (T, N, D) float, m
    bounds = np.asarray(result.bounds, dtype=float)
    outside = np.any((end < bounds[:, 0]) | (end > bounds[:, 1]), axis=2)  # (T, N) bool
    return int(np.any(outside, axis=1).sum())


def compute_metrics(result: RunResult) -> Metrics:
    """Summarise a run. An empty run (interrupted before its first step) gives zeros."""
    moves = np.diff(result.positions, axis=0)
    path_length = float(np.linalg.norm(moves, axis=2).sum())
    ms = result.plan_time * 1000.0
    lb_steps, lb_path = lower_bounds(result)
    turn, speed_change = smoothness(result)
    makespan, congestion = makespan_lower_bound(result), congestion_lower_bound(result)
    has = result.steps > 0
    if has and result.legs().max() > 0:  # a show sequence: the legs' bounds added up
        legs = leg_metrics(result)
        lb_steps = sum(leg["lower_bound_steps"] for leg in legs)
        lb_path = sum(leg["lower_bound_path_length"] for leg in legs)
    return Metrics(
        success=result.success,
        outcome=result.outcome,
        steps=result.steps,
        flight_time=result.steps * result.tau,
        path_length=path_length,
        min_separation=float(result.min_separation.min()) if has else math.inf,
        min_clearance=float(result.min_clearance.min()) if has else math.inf,
        safety_violations=int(violations(result).sum()),
        workspace_violations=workspace_violations(result),
        mean_generations=float(result.generations.mean()) if has else 0.0,
        plan_time_ms_p50=float(np.percentile(ms, 50)) if has else 0.0,
        plan_time_ms_p99=float(np.percentile(ms, 99)) if has else 0.0,
        plan_time_ms_max=float(ms.max()) if has else 0.0,
        infeasible_steps=int((~result.feasible).sum()),
        lower_bound_steps=lb_steps,
        lower_bound_path_length=lb_path,
        makespan_lower_bound=makespan,
        congestion_lower_bound=congestion,
        lower_bound=max(makespan, congestion),
        mean_heading_change=turn,
        mean_speed_change=speed_change,
    )


def result_summary(result: RunResult) -> dict[str, Any]:
    """The JSON object of `eospp run --json` (docs/model.md, Interfaces)."""
    out: dict[str, Any] = {"scenario": result.scenario, "planner": result.planner,
                           "seed": result.seed}
    out.update(compute_metrics(result).to_dict())
    out["interrupted"] = result.interrupted
    out["collision"] = result.collision or None
    out["wind_onset"] = result.wind_onset
    out["plant"] = result.plant
    if result.plant != "kinematic":
        out["plant_metrics"] = plant_metrics(result)
    if result.steps and result.legs().max() > 0:
        out["legs"] = leg_metrics(result)
    if result.comms:
        out["comms"] = json.loads(result.comms)
    if result.escalation:
        out["escalation"] = json.loads(result.escalation)
    out["per_step"] = {
        "sum_distance": result.sum_distance.tolist(),
        "generations": result.generations.tolist(),
        "plan_time_ms": (result.plan_time * 1000.0).tolist(),
        "feasible": result.feasible.tolist(),
    }
    return out
