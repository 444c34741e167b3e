"""The show safety report of a run (``safety.json``, ``safety.md``, ``safety.png``): the
minimum distance over the flown straight segments, horizontal and vertical speed and
acceleration against settable limits (`ShowLimits`), with the time and UAVs of each extreme,
and what the simulator recorded (a collision or a safety violation fails the show whatever
the limits).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from eospp.geometry.distance import closest_approach
from eospp.results.files import atomic_write_json, atomic_write_text, save_figure
from eospp.results.holds import hold_report, holds_markdown
from eospp.results.metrics import violations
from eospp.results.show_files import (
    DEFAULT_ALTITUDE,
    POSITION_DECIMALS,
    ShowLimits,
    run_title,
    show_positions,
    show_times,
)
from eospp.results.text import markdown_text
from eospp.results.touchdown import show_flight
from eospp.world.record import Outcome, RunResult


class Approaches(NamedTuple):
    """How close the drones come: at each sample time, and over each step's straight motion."""

    sample_distance: np.ndarray  # (K,) float, m, the nearest two drones at t = k·τ
    sample_pairs: np.ndarray  # (K, 2) int, which two (i < j)
    step_distance: np.ndarray  # (K−1,) float, m, the least distance over step k's motion
    step_pairs: np.ndarray  # (K−1, 2) int, which two (i < j)
    step_fraction: np.ndarray  # (K−1,) float, when in step k, as a fraction of τ


def _first_closest(distance: np.ndarray, pairs: np.ndarray, when: np.ndarray) -> int:
    """Index of the smallest distance; ties to the earliest `when`, then the lowest pair."""
    tied = np.flatnonzero(distance == distance.min())
    return int(tied[np.lexsort((pairs[tied, 1], pairs[tied, 0], when[tied]))[0]])


def _slack(radius: np.ndarray | float, scale: float) -> np.ndarray | float:
    """A search radius widened by far more than the rounding of distances between points
    whose coordinates are up to `scale` m."""
    return radius * (1.0 + 1e-12) + 1e-12 * (1.0 + scale)


def _step_candidates(start: np.ndarray, end: np.ndarray, within: float) -> np.ndarray:
    """Every pair of drones that may come within `within` m over one step's straight motion.

    start, end: (N, 3) float, m. At any time of the step drone i is within h_i (half its
    displacement) of its segment's midpoint, so a pair can only come within `within` if
    their midpoints are within `within` + h_i + h_j. One k-d tree of the midpoints finds the
    pairs of drones moving at most `cap` (twice the median h) within `within` + 2·cap; each
    faster drone finds its own within `within` + 2·h_i, so one fast drone does not widen
    everyone's search. Returns (P, 2) int, i < j (a pair may be listed twice).
    """
    mid = 0.5 * (start + end)
    half = 0.5 * np.linalg.norm(end - start, axis=1)
    cap = 2.0 * float(np.median(half))
    scale = float(np.abs(mid).max())
    tree = cKDTree(mid)
    found = [tree.query_pairs(_slack(within + 2.0 * cap, scale), output_type="ndarray")]
    fast = np.flatnonzero(half > cap)
    if fast.size:
        near = tree.query_ball_point(mid[fast], _slack(within + 2.0 * half[fast], scale),
                                     return_sorted=False)
        j = np.concatenate([np.asarray(r, dtype=int) for r in near])
        i = np.repeat(fast, [len(r) for r in near])
        found.append(np.sort(np.column_stack([i, j])[i != j], axis=1))
    return np.concatenate(found).astype(int, copy=False)


def closest_approaches(xyz: np.ndarray) -> Approaches:
    """The nearest two drones at every sample and over every step, in closed form.

    xyz: (K, N, 3) float, m. A show flies straight lines at constant velocity between its
    samples, so over step k the distance of a pair is that of two linearly moving points,
    whose minimum is exact (`geometry.distance.closest_approach`). Only the pairs that may
    come closer than the nearer of the step's two sample minima are examined
    (`_step_candidates`, a k-d tree broad phase): O(N log N) a step, never N×N. Distances
    are inf and pairs −1 for N < 2.
    """
    samples, n = xyz.shape[:2]
    steps = max(samples - 1, 0)
    dist, pairs = np.full(samples, np.inf), np.full((samples, 2), -1, dtype=int)
    step_dist, step_pairs = np.full(steps, np.inf), np.full((steps, 2), -1, dtype=int)
    step_s = np.zeros(steps)
    if n < 2:
        return Approaches(dist, pairs, step_dist, step_pairs, step_s)
    own = np.arange(n)
    for k in range(samples):
        d, idx = cKDTree(xyz[k]).query(xyz[k], k=2)
        other = np.where(idx[:, 0] == own, idx[:, 1], idx[:, 0])  # coincident drones
        nearest = np.where(idx[:, 0] == own, d[:, 1], d[:, 0])
        i = int(np.argmin(nearest))
        dist[k] = nearest[i]
        pairs[k] = sorted((i, int(other[i])))
    for k in range(steps):
        cand = np.concatenate([pairs[k:k + 2],  # the samples' nearest: never an empty list
                               _step_candidates(xyz[k], xyz[k + 1], min(dist[k], dist[k + 1]))])
        rel0 = xyz[k, cand[:, 0]] - xyz[k, cand[:, 1]]
        rel1 = xyz[k + 1, cand[:, 0]] - xyz[k + 1, cand[:, 1]]
        s, swept = closest_approach(rel0, rel1 - rel0)
        best = _first_closest(swept, cand, s)
        step_dist[k], step_pairs[k], step_s[k] = swept[best], cand[best], s[best]
    return Approaches(dist, pairs, step_dist, step_pairs, step_s)


def _extreme(values: np.ndarray, times: np.ndarray, limit: float, unit: str) -> dict[str, Any]:
    """The largest of `values` (K, N) with its time and UAV, against `limit` (an upper one)."""
    if values.size == 0:
        return {"value": 0.0, "limit": limit, "unit": unit, "ok": True, "t": None, "step": None,
                "uav": None, "violations": 0}
    k, uav = np.unravel_index(int(np.argmax(values)), values.shape)
    worst = float(values[k, uav])
    return {"value": worst, "limit": limit, "unit": unit, "ok": worst <= limit,
            "t": float(times[k]), "step": int(k), "uav": int(uav),
            "violations": int(np.count_nonzero(np.any(values > limit, axis=1)))}


def _distance_check(approaches: Approaches, t: np.ndarray, tau: float,
                    limit: float) -> dict[str, Any]:
    """The min_distance check: over the steps' straight motion (at the samples for a run of
    no step); `violations` counts the steps (or samples) that come closer than `limit`."""
    a = approaches
    if a.step_distance.size:
        k = _first_closest(a.step_distance, a.step_pairs,
                           np.arange(len(a.step_distance)) + a.step_fraction)
        value, when = float(a.step_distance[k]), float(t[k] + a.step_fraction[k] * tau)
        uavs, spans = a.step_pairs[k], a.step_distance
    else:
        k = 0
        value, when, uavs, spans = float(a.sample_distance[0]), float(t[0]), \
            a.sample_pairs[0], a.sample_distance
    return {"value": value, "limit": limit, "unit": "m", "ok": bool(value >= limit),
            "t": when, "step": k, "uavs": uavs.tolist(),
            "violations": int(np.count_nonzero(spans < limit))}


def safety_report(positions: np.ndarray, tau: float, limits: ShowLimits | None = None, *,
                  altitude: float = DEFAULT_ALTITUDE) -> dict[str, Any]:
    """The show safety checks of a flight, as a JSON-ready dict.

    positions: (T+1, N, 2 or 3) float, m; tau: s.
    - min_distance: smallest distance between two drones over the straight constant-velocity
      motion of every step (the show flies straight lines between its samples), in closed
      form (`closest_approaches`); `t` is the exact time of the closest approach and `step`
      the step holding it; `violations` counts the steps that come closer than the limit.
    - max_horizontal_speed, max_vertical_speed: |v_xy|, |v_z| of v = Δp/τ over each step,
      reported at the step's start time.
    - max_acceleration: |Δv|/τ at each sample time, the show starting and ending at rest.
    Each gives the extreme, its time, step and UAV ids (indices in the run), whether it keeps
    the limit (`ok`), and `violations`, the number of samples or steps that break it. Ties go
    to the earliest time, then the lowest UAV id. `series` holds the per-sample extremes and
    `min_distance_over_step` the least distance over each step (T,); `failures` a sentence
    for each check that breaks its limit, and `ok` whether there is none.
    """
    limits = limits or ShowLimits()
    xyz = show_positions(positions, altitude)
    t = show_times(len(xyz), tau)
    n = xyz.shape[1]
    approaches = closest_approaches(xyz)
    vel = np.diff(xyz, axis=0) / tau  # (T, N, 3), m/s
    horizontal = np.hypot(vel[..., 0], vel[..., 1])  # (T, N)
    vertical = np.abs(vel[..., 2])  # (T, N)
    rest = np.zeros((1, n, 3))
    acc = np.linalg.norm(np.diff(np.concatenate([rest, vel, rest]), axis=0), axis=2) / tau

    if n < 2:
        distance = {"value": None, "limit": limits.min_distance, "unit": "m", "ok": True,
                    "t": None, "step": None, "uavs": None, "violations": 0}
    else:
        distance = _distance_check(approaches, t, tau, limits.min_distance)
    checks = {
        "min_distance": distance,
        "max_horizontal_speed": _extreme(horizontal, t, limits.max_horizontal_speed, "m/s"),
        "max_vertical_speed": _extreme(vertical, t, limits.max_vertical_speed, "m/s"),
        "max_acceleration": _extreme(acc, t, limits.max_acceleration, "m/s²"),
    }

    def per_sample(values: np.ndarray) -> list[float]:
        return np.max(values, axis=1).tolist() if values.size else []

    report = {
        "ok": all(c["ok"] for c in checks.values()),
        "uavs": n,
        "steps": len(xyz) - 1,
        "tau": float(tau),
        "duration": float(t[-1]),
        "limits": asdict(limits),
        "checks": checks,
        "series": {
            "t": t.tolist(),
            "min_distance": approaches.sample_distance.tolist() if n >= 2 else [],
            "min_distance_over_step": approaches.step_distance.tolist() if n >= 2 else [],
            "max_horizontal_speed": per_sample(horizontal),
            "max_vertical_speed": per_sample(vertical),
            "max_acceleration": per_sample(acc),
        },
    }
    report["failures"] = check_failures(report)
    return report


_CHECK_ROWS = (  # key, label, comparison shown beside the limit
    ("min_distance", "minimum distance", "≥"),
    ("max_horizontal_speed", "horizontal speed", "≤"),
    ("max_vertical_speed", "vertical speed", "≤"),
    ("max_acceleration", "acceleration", "≤"),
)


def _who(check: dict[str, Any]) -> str:
    who = check.get("uavs", check.get("uav"))
    return "–" if who is None else ", ".join(map(str, who)) if isinstance(who, list) \
        else str(who)


def check_failures(report: dict[str, Any]) -> list[str]:
    """One sentence per check of `report` that breaks its limit (empty when all keep it)."""
    out = []
    for key, label, cmp in _CHECK_ROWS:
        c = report["checks"][key]
        if not c["ok"]:
            out.append(f"{label} {c['value']:.3f} {c['unit']} at t = {c['t']:.2f} s "
                       f"(UAV {_who(c)}) breaks the limit {cmp} {c['limit']:g} {c['unit']}")
    return out


def _touchdown(report: dict[str, Any]) -> str:
    steps = report.get("touchdown_steps", 0)
    return f"; the last {steps} the touch-down on the landing points" if steps else ""


def safety_markdown(report: dict[str, Any], title: str = "") -> str:
    """The safety report as a Markdown page: the verdict and why, one table row per check;
    `title` (a scenario's name may hold anything) is shown as text (`markdown_text`)."""
    lines = [f"# Show safety report{': ' + markdown_text(title) if title else ''}", "",
             f"{report['uavs']} UAVs, {report['steps']} steps of {report['tau']:g} s "
             f"({report['duration']:.1f} s{_touchdown(report)}). "
             f"Verdict: **{'PASS' if report['ok'] else 'FAIL'}**.",
             ""]
    if report["failures"]:
        lines += ["Why:", "", *(f"- {f}." for f in report["failures"]), ""]
    lines += ["| check | limit | worst | at t (s) | UAV | verdict |", "|---|---|---|---|---|---|"]
    samples = report["steps"] + 1
    for key, label, cmp in _CHECK_ROWS:
        c = report["checks"][key]
        worst = "–" if c["value"] is None else f"{c['value']:.3f} {c['unit']}"
        at = "–" if c["t"] is None else f"{c['t']:.2f}"
        total = {"min_distance": report["steps"] or samples,
                 "max_acceleration": samples}.get(key, report["steps"])
        verdict = "ok" if c["ok"] else f"**breaks it** ({c['violations']} of {total})"
        lines.append(f"| {label} | {cmp} {c['limit']:g} {c['unit']} | {worst} | {at} | "
                     f"{_who(c)} | {verdict} |")
    lines += ["", *holds_markdown(report.get("holds", {"holds": []}))]
    lines += ["Distances over the straight constant-velocity motion between the sample "
              "times t = step·τ (what the show flies), in closed form: the worst is the "
              "closest approach at any time, and the count is of steps; speeds v = Δp/τ over "
              "each step, at its start time; acceleration |Δv|/τ at each sample time, "
              "starting and ending at rest. A run that the simulator recorded as a collision "
              "or with safety violations (a step closer than d_uav to another UAV or d_obs "
              "to an obstacle) never passes, whatever these limits. UAV ids are indices in "
              "the run (drone_000, ...). The default limits are those of drone-show tools; "
              "the EOSPP scenarios fly with d_uav = 1.5 m, so a 3 m minimum distance flags "
              "them. Set `ShowLimits` to check against your own.", ""]
    return "\n".join(lines)


def show_safety(result: RunResult, limits: ShowLimits | None = None, *,
                altitude: float | None = None) -> dict[str, Any]:
    """The show safety checks of a run (see `safety_report`) and what the simulator
    recorded (`run`: outcome, collision, safety violations), on the flight its show files
    hold (`touchdown.show_flight`: a landed show's touch-down included). A run that ended in a
    collision or has a safety violation fails whatever the show limits; `failures` says
    why the verdict is FAIL, a sentence each."""
    flight = show_flight(result, limits, altitude)
    report = safety_report(flight.positions, result.tau, limits)
    report["touchdown_steps"] = flight.touchdown
    bad = violations(result)
    collided = result.outcome == Outcome.COLLISION
    report["run"] = {"outcome": str(result.outcome), "collision": result.collision or None,
                     "safety_violations": int(bad.sum()),
                     "first_violation_step": int(np.argmax(bad)) if bad.any() else None,
                     "d_uav": float(result.d_uav), "d_obs": float(result.d_obs)}
    report["holds"] = hold_report(result)
    homes = np.unique(np.round(result.positions[0, :, :2], POSITION_DECIMALS), axis=0)
    if len(homes) < result.positions.shape[1]:  # a run that starts stacked in the air
        report["failures"].append(
            f"{result.positions.shape[1] - len(homes)} drone(s) share a home (the ground "
            "point below the first position) with another: a show takes off from a home "
            "each ([show.takeoff])")
    if collided:
        report["failures"].insert(0, "the simulator recorded a collision: "
                                  f"{result.collision or 'no detail recorded'}")
    if bad.any():
        report["failures"].insert(int(collided), (
            f"the simulator recorded {int(bad.sum())} step(s) with safety violations, the "
            f"first at step {int(np.argmax(bad))} (closer than d_uav = {result.d_uav:g} m "
            f"to another UAV or d_obs = {result.d_obs:g} m to an obstacle)"))
    report["ok"] = not report["failures"]
    return report


def write_safety_report(result: RunResult, out_dir: str | Path,
                        limits: ShowLimits | None = None, *,
                        altitude: float | None = None) -> list[Path]:
    """Write ``safety.json``, ``safety.md`` and ``safety.png`` (the page a show team files:
    `figures.plot_safety`) into `out_dir`; returns their paths."""
    from eospp.results.figures import plot_safety

    report = show_safety(result, limits, altitude=altitude)
    out = Path(out_dir)
    atomic_write_json(out / "safety.json", report)
    atomic_write_text(out / "safety.md", safety_markdown(report, run_title(result)))
    save_figure(plot_safety(report, run_title(result)), out / "safety.png")
    return [out / "safety.json", out / "safety.md", out / "safety.png"]
