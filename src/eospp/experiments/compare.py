"""`eospp compare`: EOSPP side by side with the planners people use instead.

The same runner as `eospp reproduce` (`reproduce.run_experiment`): every scenario × planner
× seed is one run spec, and run k of every planner gets the same world (seed). Outputs in
DIR: `runs.csv` (the reproduce columns, `planner` = the peer's name), `comparison.md` and
`comparison.csv` (one row a scenario × planner), `comparison.png`, and `manifest.json`.

The budget options bound the ES planners (eospp, baseline) only; ORCA, CBF and CAPT are not
anytime algorithms and do one fixed computation per step, whose wall time is reported.
The constraint check of the ES is each scenario's own (swept for the built-ins).

A planner that does not fly a scenario (ORCA, CBF and navground on a 3D scenario; a planner
without per-UAV speed levels and radii on a mixed swarm: `world.registry.applicable`) is not
run there: its cell is "n/a" in comparison.md and comparison.csv.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eospp.experiments.runner import Sweep, SweepError, is_finished
from eospp.experiments.table import _g, _pm, summarize
from eospp.scenario import Scenario

DEFAULT_PLANNERS = ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt")
DEFAULT_SCENARIOS = ("obstacle", "obstacle-blocking", "wind", "dense-field", "narrow-gap",
                     "crossing", "swap")


@dataclass(frozen=True)
class Row:
    """One scenario × planner of the comparison. Steps and path length are over the
    successful runs (mean ± sample std); compute time is pooled over every step of every
    run of the cell (the per-run files hold each step's plan() wall time)."""

    scenario: str
    planner: str
    runs: int
    errors: int
    success_rate: float
    collisions: int
    timeouts: int
    steps_mean: float
    steps_std: float
    path_length_mean: float  # m
    path_length_std: float  # m
    min_separation: float  # m, smallest over all runs
    min_clearance: float  # m, smallest over all runs (inf: no obstacle)
    safety_violations: int  # steps, summed over all runs
    runs_with_violations: int
    workspace_violations: int  # steps ending with a UAV outside the workspace, summed
    plan_time_ms_median: float
    plan_time_ms_p99: float
    makespan_lower_bound: float = math.nan  # steps, mean over runs
    mean_heading_change: float = math.nan  # rad per UAV-step, mean over runs
    mean_speed_change: float = math.nan  # m/s per UAV-step, mean over runs
    applicable: bool = True  # False: the planner does not fly the scenario (its dimension
    # or its mixed swarm): n/a


NOT_APPLICABLE = "n/a"


def not_applicable_row(scenario: str, planner: str) -> Row:
    """The cell of a planner that does not fly the scenario (no run): n/a throughout."""
    nan = math.nan
    return Row(scenario=scenario, planner=planner, runs=0, errors=0, success_rate=nan,
               collisions=0, timeouts=0, steps_mean=nan, steps_std=nan,
               path_length_mean=nan, path_length_std=nan, min_separation=nan,
               min_clearance=nan, safety_violations=0, runs_with_violations=0,
               workspace_violations=0, plan_time_ms_median=nan, plan_time_ms_p99=nan,
               applicable=False)


def load_scenarios(names: Sequence[str]) -> list[Scenario]:
    """Built-in names or TOML files; raises ScenarioError naming the bad one."""
    from eospp.scenario import builtin_scenario, load_scenario

    return [load_scenario(n) if n.endswith(".toml") else builtin_scenario(n) for n in names]


def check_planners(names: Sequence[str], scenario: Scenario) -> None:
    """Every planner known and installed, before any run starts; raises SweepError for an
    unknown one and PlannerUnavailable for one whose extra is missing (a planner that does
    not fly `scenario`'s dimension passes: its cells are n/a)."""
    from eospp.world.registry import applicable, lookup

    for name in names:
        try:
            lookup(name)
        except ValueError as exc:
            raise SweepError(f"--planners: {exc}") from None
        applicable(name, scenario)


def step_times(sweep: Sweep, records: Sequence[Mapping[str, Any]]
               ) -> dict[tuple[str, str], np.ndarray]:
    """Per-step plan() wall times in ms, pooled per (scenario, planner), from the NPZ files."""
    from eospp.results.storage import load_trajectory

    pooled: dict[tuple[str, str], list[np.ndarray]] = {}
    for r in records:
        spec = sweep.spec_of(r)
        if spec is None or not is_finished(r):
            continue
        path = sweep.npz_path(spec)
        if path.exists():
            times = load_trajectory(path)["plan_time"] * 1000.0
            pooled.setdefault((r["scenario"], r["planner"]), []).append(times)
    return {k: np.concatenate(v) for k, v in pooled.items()}


def summarize_comparison(records: Sequence[Mapping[str, Any]],
                         times: Mapping[tuple[str, str], np.ndarray],
                         cells: Sequence[tuple[str, str]] = ()) -> list[Row]:
    """Rows grouped by scenario, planners in the order they were asked for. cells: every
    (scenario, planner) asked for, in order; one with no record is n/a (not run: the planner
    does not fly the scenario, `world.registry.applicable`). Empty: the cells of the records."""
    rows = _summary_rows(records, times)
    if not cells:
        return rows
    ran = {(r.scenario, r.planner): r for r in rows}
    return [ran.get(c) or not_applicable_row(*c) for c in cells]


def _summary_rows(records: Sequence[Mapping[str, Any]],
                  times: Mapping[tuple[str, str], np.ndarray]) -> list[Row]:
    rows = []
    for c in summarize(records, reference={}):
        t = times.get((c.scenario, c.planner), np.zeros(0))
        ran = [r for r in records if r["scenario"] == c.scenario
               and r["planner"] == c.planner and is_finished(r)]
        rows.append(Row(
            scenario=c.scenario, planner=c.planner, runs=c.runs, errors=c.errors,
            success_rate=c.success_rate, collisions=c.collisions, timeouts=c.timeouts,
            steps_mean=c.steps_mean, steps_std=c.steps_std,
            path_length_mean=c.path_length_mean, path_length_std=c.path_length_std,
            min_separation=c.min_separation, min_clearance=c.min_clearance,
            safety_violations=c.safety_violations,
            runs_with_violations=sum(float(r.get("safety_violations") or 0) > 0 for r in ran),
            workspace_violations=c.workspace_violations,
            plan_time_ms_median=float(np.median(t)) if len(t) else math.nan,
            plan_time_ms_p99=float(np.percentile(t, 99)) if len(t) else math.nan,
            makespan_lower_bound=c.makespan_lower_bound,
            mean_heading_change=c.mean_heading_change, mean_speed_change=c.mean_speed_change,
        ))
    return rows


def _ms(value: float) -> str:
    if math.isnan(value):
        return "–"
    return f"{value:.3g}" if value < 100 else f"{value:.0f}"


def comparison_markdown(rows: Sequence[Row], notes: Sequence[str] = ()) -> str:
    head = ("| Scenario | Planner | Success | Collisions | Timeouts | Steps | Makespan bound | "
            "Path length (m) | Min separation (m) | Min clearance (m) | "
            "Safety violations (steps / runs) | Workspace exits (steps) | Δheading (rad) | "
            "Δspeed (m/s) | "
            "Compute ms/step median | p99 |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for r in rows:
        if not r.applicable:
            lines.append(f"| {r.scenario} | {r.planner} | "
                         + " | ".join([NOT_APPLICABLE] * (head.count(" | ") - 1)) + " |")
            continue
        rate = "–" if math.isnan(r.success_rate) else f"{r.success_rate:.2f}"
        lines.append(" | ".join([
            f"| {r.scenario}", r.planner,
            rate + (f" ({r.errors} errors)" if r.errors else ""),
            str(r.collisions), str(r.timeouts), _pm(r.steps_mean, r.steps_std),
            _g(r.makespan_lower_bound, 0),
            _pm(r.path_length_mean, r.path_length_std), _g(r.min_separation, 2),
            _g(r.min_clearance, 2), f"{r.safety_violations} / {r.runs_with_violations}",
            str(r.workspace_violations),
            _g(r.mean_heading_change, 3), _g(r.mean_speed_change, 3),
            _ms(r.plan_time_ms_median), _ms(r.plan_time_ms_p99),
        ]) + " |")
    text = "\n".join(lines) + "\n"
    if notes:
        text += "\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    return text


def comparison_csv(rows: Sequence[Row]) -> str:
    buf = io.StringIO()
    names = [k for k in Row.__dataclass_fields__ if k != "applicable"]  # n/a cells say it
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(names)
    for r in rows:
        d = asdict(r)
        if not r.applicable:
            writer.writerow([d[k] if k in ("scenario", "planner") else NOT_APPLICABLE
                             for k in names])
            continue
        writer.writerow(["" if isinstance(d[k], float) and math.isnan(d[k]) else d[k]
                         for k in names])
    return buf.getvalue()


def comparison_figure(rows: Sequence[Row]) -> Any:
    """Success rate (top) and per-step compute time, median with a bar to p99 (bottom)."""
    import matplotlib as mpl
    from matplotlib.figure import Figure

    from eospp.results.figures import _STYLE

    scenarios = list(dict.fromkeys(r.scenario for r in rows))
    planners = list(dict.fromkeys(r.planner for r in rows))
    cell = {(r.scenario, r.planner): r for r in rows}
    colors = mpl.colormaps["tab10"]
    width = 0.8 / max(len(planners), 1)
    x = np.arange(len(scenarios))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(max(7.0, 1.1 * len(scenarios)), 5.0), dpi=200,
                     layout="constrained")
        top, bottom = fig.subplots(2, 1, sharex=True)
        for k, planner in enumerate(planners):
            got = [cell.get((s, planner)) for s in scenarios]
            rate = [r.success_rate if r else np.nan for r in got]
            med = np.array([r.plan_time_ms_median if r else np.nan for r in got])
            p99 = np.array([r.plan_time_ms_p99 if r else np.nan for r in got])
            offset = x - 0.4 + width * (k + 0.5)
            top.bar(offset, rate, width, label=planner, color=colors(k))
            bottom.bar(offset, med, width, color=colors(k))
            bottom.vlines(offset, med, p99, color="black", linewidth=0.8)
        top.set_ylabel("success rate")
        top.set_ylim(0.0, 1.05)
        top.legend(ncols=min(len(planners), 6), loc="lower left", bbox_to_anchor=(0, 1.0))
        bottom.set_yscale("log")
        bottom.set_ylabel("compute per step (ms)\nmedian, line to p99")
        bottom.set_xticks(x, scenarios, rotation=20, ha="right")
    return fig


def comparison_files(fmt: str = "png") -> list[str]:
    """The files `write_comparison` writes in DIR, besides runs/, runs.csv and the
    manifest."""
    return ["comparison.md", "comparison.csv", f"comparison.{fmt}"]


def write_comparison(out: str | Path, sweep: Sweep, records: Sequence[Mapping[str, Any]],
                     manifest: Mapping[str, Any], fmt: str = "png") -> list[Row]:
    """comparison.md, comparison.csv and the figure, from the sweep's files."""
    from eospp.results.files import atomic_write_text, save_figure

    out = Path(out)
    cfg = manifest["config"]
    cells = [(s, p) for s in cfg["scenarios"] for p in cfg["planners"]]
    rows = summarize_comparison(records, step_times(sweep, records), cells)
    notes = [
        f"{cfg['runs']} runs per scenario × planner, root seed {cfg['root_seed']}; run k of "
        "every planner flies the same world. Budget of the ES planners (eospp, baseline): "
        f"{manifest['budget_mode']}; the peers do a fixed computation per step.",
        "Steps and path length: mean ± sample std over the successful runs. Min separation "
        "and clearance: smallest over all runs, over the executed motion. Safety violations: "
        "steps with separation < d_uav or clearance < d_obs, summed over runs / runs with any.",
        "Makespan bound: steps no run keeping the hard constraints can beat, whatever its "
        "assignment (bottleneck assignment's longest way, geodesic round static obstacles, "
        "less the tolerance, over s_max τ; in a wind also each UAV's progress along its "
        "straight line, at most τ (s_max + w · d) a step; in 3D also each climb or descent "
        "at max_vertical_speed). Δheading, Δspeed: mean change "
        "between consecutive steps of a UAV on the executed motion (mean over runs).",
        "Compute: wall time of each plan() call, pooled over all steps of all runs.",
    ]
    if not all(r.applicable for r in rows):
        notes.append("n/a: the planner does not fly the scenario (a 2D-only planner on a 3D "
                     "scenario, a planner without classes on a mixed swarm); not run.")
    atomic_write_text(out / "comparison.csv", comparison_csv(rows))
    atomic_write_text(out / "comparison.md", "# EOSPP and its peers\n\n"
                      + comparison_markdown(rows, notes))
    save_figure(comparison_figure(rows), out / f"comparison.{fmt}")
    return rows
