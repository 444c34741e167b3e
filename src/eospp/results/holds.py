"""How well a show's holds held: drift and speed of every UAV in every hold of a run.

A hold is a run of consecutive steps the record marks `holding` in one leg. Over it each
UAV's drift is its largest distance from where the hold began, and its speed |Δp| / τ over
each step; a hold keeps the goal when every UAV stays within `HOLD_DRIFT` of its point and
flies no faster than `HOLD_SPEED` (`eospp.planners.hold`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eospp.planners.hold import HOLD_DRIFT, HOLD_SPEED
from eospp.world.record import RunResult


def hold_spans(result: RunResult) -> list[tuple[int, int, int]]:
    """(leg, first step, last step) of every hold of `result`, in order (none in a record
    without `holding`)."""
    if result.holding is None or not result.holding.any():
        return []
    legs = result.legs()
    spans = []
    start = None
    for k, held in enumerate(result.holding.tolist()):
        if held and start is None:
            start = k
        if start is not None and (not held or legs[k] != legs[start]):
            spans.append((int(legs[start]), start, k - 1))
            start = k if held else None
    if start is not None:
        spans.append((int(legs[start]), start, len(result.holding) - 1))
    return spans


def hold_report(result: RunResult) -> dict[str, Any]:
    """The `holds` section of a show's report, JSON-ready: per hold its leg, start and end
    time (s), steps, the largest drift (m) and speed (m/s) with the UAV of each, how many
    UAVs moved faster than HOLD_SPEED, and whether it keeps the goal (`ok`)."""
    tau = float(result.tau)
    holds = []
    for leg, first, last in hold_spans(result):
        p = result.positions[first:last + 2]  # (S+1, N, D), m: the hold's frames
        flying = result.active[first:last + 2].all(axis=0)  # (N,) bool
        drift = np.linalg.norm(p - p[0], axis=2)[:, flying]  # (S+1, n)
        speed = np.linalg.norm(np.diff(p, axis=0), axis=2)[:, flying] / tau  # (S, n)
        ids = np.flatnonzero(flying)
        worst_drift = drift.max(axis=0)
        worst_speed = speed.max(axis=0)
        i, j = int(np.argmax(worst_drift)), int(np.argmax(worst_speed))
        entry = {"leg": leg, "t_start": first * tau, "t_end": (last + 1) * tau,
                 "steps": last - first + 1,
                 "max_drift": float(worst_drift[i]), "drift_uav": int(ids[i]),
                 "max_speed": float(worst_speed[j]), "speed_uav": int(ids[j]),
                 "moving_uavs": int(np.count_nonzero(worst_speed > HOLD_SPEED))}
        entry["ok"] = entry["max_drift"] <= HOLD_DRIFT and entry["max_speed"] <= HOLD_SPEED
        holds.append(entry)
    return {"drift_limit": HOLD_DRIFT, "speed_limit": HOLD_SPEED,
            "ok": all(h["ok"] for h in holds), "holds": holds}


def holds_markdown(section: dict[str, Any]) -> list[str]:
    """The holds as Markdown lines (none without holds)."""
    if not section["holds"]:
        return []
    lines = [f"Holds (goal: drift ≤ {section['drift_limit']:g} m, speed ≤ "
             f"{section['speed_limit']:g} m/s):", "",
             "| leg | t (s) | worst drift | worst speed | UAVs moving | verdict |",
             "|---|---|---|---|---|---|"]
    for h in section["holds"]:
        lines.append(f"| {h['leg']} | {h['t_start']:.1f}–{h['t_end']:.1f} | "
                     f"{h['max_drift']:.3f} m (UAV {h['drift_uav']}) | {h['max_speed']:.3f} "
                     f"m/s (UAV {h['speed_uav']}) | {h['moving_uavs']} | "
                     f"{'ok' if h['ok'] else '**misses it**'} |")
    return [*lines, ""]
