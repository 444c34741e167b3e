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

from eospp.experiments.request import DEFAULT_PLANNERS as DEFAULT_PLANNERS
from eospp.experiments.request import DEFAULT_SCENARIOS as DEFAULT_SCENARIOS
from eospp.experiments.request import check_planners as check_planners
from eospp.experiments.request import load_scenarios as load_scenarios
from eospp.experiments.runner import Sweep, is_finished
from eospp.experiments.table import _g, _pm, summarize, wilson_interval
from eospp.results.text import counted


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
    congestion_lower_bound: float = math.nan  # steps, mean over runs
    lower_bound: float = math.nan  # steps, the larger of the two bounds, mean over runs
    steps_over_bound: float = math.nan  # steps / lower_bound, mean over the successful runs
    successes: int = 0  # of runs + errors attempted
    successes_with_violations: int = 0  # successful runs with a safety violation
    success_ci_low: float = math.nan  # 95 % Wilson interval of success_rate
    success_ci_high: float = math.nan
    applicable: bool = True  # False: the planner does not fly the scenario (its dimension
    # or its mixed swarm): n/a

    @property
    def attempted(self) -> int:
        """Runs attempted: finished ones and those that failed with an error."""
        return self.runs + self.errors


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
        low, high = wilson_interval(c.successes, c.runs + c.errors)
        rows.append(Row(
            scenario=c.scenario, planner=c.planner, runs=c.runs, errors=c.errors,
            success_rate=c.success_rate, collisions=c.collisions, timeouts=c.timeouts,
            steps_mean=c.steps_mean, steps_std=c.steps_std,
            path_length_mean=c.path_length_mean, path_length_std=c.path_length_std,
            min_separation=c.min_separation, min_clearance=c.min_clearance,
            safety_violations=c.safety_violations,
            runs_with_violations=sum(_violated(r) for r in ran),
            workspace_violations=c.workspace_violations,
            plan_time_ms_median=float(np.median(t)) if len(t) else math.nan,
            plan_time_ms_p99=float(np.percentile(t, 99)) if len(t) else math.nan,
            makespan_lower_bound=c.makespan_lower_bound,
            mean_heading_change=c.mean_heading_change, mean_speed_change=c.mean_speed_change,
            congestion_lower_bound=c.congestion_lower_bound, lower_bound=c.lower_bound,
            steps_over_bound=c.steps_over_bound, successes=c.successes,
            successes_with_violations=sum(_violated(r) for r in ran
                                          if r["outcome"] == "success"),
            success_ci_low=low, success_ci_high=high,
        ))
    return rows


def _violated(record: Mapping[str, Any]) -> bool:
    """Did the run have a step with separation < d_uav or clearance < d_obs?"""
    return float(record.get("safety_violations") or 0) > 0


def _ms(value: float) -> str:
    if math.isnan(value):
        return "–"
    return f"{value:.3g}" if value < 100 else f"{value:.0f}"


def comparison_markdown(rows: Sequence[Row], notes: Sequence[str] = ()) -> str:
    head = ("| Scenario | Planner | Runs | Success | Success 95 % CI | "
            "Successes with violations | Collisions | Timeouts | Steps | Makespan bound | "
            "Congestion bound | Steps / bound | "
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
        rate = ("–" if math.isnan(r.success_rate)
                else f"{r.success_rate:.2f} ({r.successes}/{r.attempted})")
        ci = ("–" if math.isnan(r.success_ci_low)
              else f"[{r.success_ci_low:.2f}, {r.success_ci_high:.2f}]")
        lines.append(" | ".join([
            f"| {r.scenario}", r.planner, str(r.attempted),
            rate + (f" ({counted(r.errors, 'error')})" if r.errors else ""), ci,
            str(r.successes_with_violations),
            str(r.collisions), str(r.timeouts), _pm(r.steps_mean, r.steps_std),
            _g(r.makespan_lower_bound, 0), _g(r.congestion_lower_bound, 0),
            _g(r.steps_over_bound, 2),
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


def steps_over_bound(records: Sequence[Mapping[str, Any]]) -> dict[str, list[float]]:
    """Per planner, the successful runs' steps over their makespan bound (≥ 1 for a run that
    keeps the hard constraints), pooled over the scenarios; runs without a positive bound
    are left out."""
    ratios: dict[str, list[float]] = {}
    for r in records:
        if not is_finished(r) or r["outcome"] != "success":
            continue
        steps, bound = float(r.get("steps") or 0), float(r.get("makespan_lower_bound") or 0)
        if bound > 0 and math.isfinite(bound):
            ratios.setdefault(r["planner"], []).append(steps / bound)
    return ratios


def path_over_bound(records: Sequence[Mapping[str, Any]]) -> dict[str, list[float]]:
    """Per planner, the successful runs' path length over the straight lines of their
    first assignment, pooled over the scenarios; runs without a positive bound left out."""
    ratios: dict[str, list[float]] = {}
    for r in records:
        if not is_finished(r) or r["outcome"] != "success":
            continue
        length, bound = r.get("path_length"), r.get("lower_bound_path_length")
        if (length is not None and bound is not None and _finite(length) and _finite(bound)
                and float(bound) > 0):
            ratios.setdefault(r["planner"], []).append(float(length) / float(bound))
    return ratios


def separation_over_d_uav(sweep: Sweep, records: Sequence[Mapping[str, Any]]
                          ) -> dict[str, list[float]]:
    """Per planner, every finished run's minimum separation over its scenario's d_uav
    (below 1: a safety violation), pooled over the scenarios."""
    ratios: dict[str, list[float]] = {}
    for r in records:
        spec = sweep.spec_of(r)
        if spec is None or not is_finished(r) or not _finite(r.get("min_separation")):
            continue
        d_uav = spec.scenario.limits.d_uav
        ratios.setdefault(r["planner"], []).append(float(r["min_separation"]) / d_uav)
    return ratios


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class Distributions:
    """Per planner, the per-run values the comparison figure draws as box plots."""

    steps: Mapping[str, Sequence[float]]  # steps / makespan bound, successful runs
    path: Mapping[str, Sequence[float]]  # path length / straight lines, successful runs
    separation: Mapping[str, Sequence[float]]  # min separation / d_uav, finished runs

    @classmethod
    def of(cls, sweep: Sweep, records: Sequence[Mapping[str, Any]]) -> Distributions:
        return cls(steps_over_bound(records), path_over_bound(records),
                   separation_over_d_uav(sweep, records))


def _box_panel(ax: Any, planners: Sequence[str], values: Mapping[str, Sequence[float]],
               ylabel: str, empty: str) -> None:
    """Box plots per planner of `values`, a dashed line at 1; a planner without values
    says `empty`."""
    data = [list(values.get(p, ())) for p in planners]
    where = [i for i, d in enumerate(data) if d]
    if where:
        ax.boxplot([data[i] for i in where], positions=where, widths=0.5)
    ax.axhline(1.0, color="0.5", linewidth=0.6, linestyle="--")
    for i, d in enumerate(data):
        if not d:
            ax.text(i, 0.5, empty, transform=ax.get_xaxis_transform(), ha="center",
                    va="center", rotation=90, color="0.4")
    ax.set_xlim(-0.5, len(planners) - 0.5)
    ax.set_xticks(range(len(planners)), planners, rotation=30, ha="right")
    ax.set_ylabel(ylabel)


def comparison_figure(rows: Sequence[Row],
                      distributions: Distributions | None = None) -> Any:
    """Success rate per scenario × planner (clean successes solid, successes with safety
    violations hatched on top, the 95 % Wilson interval as a line); box plots per planner
    of the steps over the makespan bound and the path length over the straight lines (the
    successful runs) and of the minimum separation over d_uav (every finished run: below
    the dashed line, a violation); per-step compute time (median, line to p99). A cell not
    run is written "n/a"; a panel without data says so."""
    import matplotlib as mpl
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from eospp.results.figures import _STYLE

    distributions = distributions or Distributions({}, {}, {})
    scenarios = list(dict.fromkeys(r.scenario for r in rows))
    planners = list(dict.fromkeys(r.planner for r in rows))
    cell = {(r.scenario, r.planner): r for r in rows}
    colors = mpl.colormaps["tab10"]
    width = 0.8 / max(len(planners), 1)
    x = np.arange(len(scenarios))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(max(7.0, 1.1 * len(scenarios)), 9.0), dpi=200,
                     layout="constrained")
        axes = fig.subplot_mosaic([["success"] * 3, ["steps", "path", "separation"],
                                   ["compute"] * 3], height_ratios=[1.0, 1.0, 0.9])
        top, bottom = axes["success"], axes["compute"]
        timed = False
        for k, planner in enumerate(planners):
            got = [cell.get((s, planner)) for s in scenarios]
            got = [r if r is not None and r.applicable else None for r in got]  # None: n/a
            offset = x - 0.4 + width * (k + 0.5)
            n = np.array([r.attempted if r else 0 for r in got], dtype=float)
            dirty = np.array([r.successes_with_violations if r else 0 for r in got], dtype=float)
            clean = np.array([r.successes if r else 0 for r in got], dtype=float) - dirty
            share = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
            top.bar(offset, clean * share, width, color=colors(k), label=planner)
            top.bar(offset, dirty * share, width, bottom=clean * share, color="white",
                    edgecolor=colors(k), hatch="////", linewidth=0.6)
            med = np.array([r.plan_time_ms_median if r else np.nan for r in got])
            p99 = np.array([r.plan_time_ms_p99 if r else np.nan for r in got])
            shown = np.isfinite(med) & (med > 0)
            timed |= bool(shown.any())
            bottom.bar(offset[shown], med[shown], width, color=colors(k))
            bottom.vlines(offset[shown], med[shown], p99[shown], color="black", linewidth=0.8)
            for j, r in enumerate(got):
                if r is None:
                    for ax in (top, bottom):
                        ax.text(offset[j], 0.5, NOT_APPLICABLE, transform=ax.get_xaxis_transform(),
                                ha="center", va="center", rotation=90, color="0.4")
                elif not math.isnan(r.success_ci_low):
                    top.vlines(offset[j], r.success_ci_low, r.success_ci_high,
                               color="black", linewidth=0.8)
                    top.text(offset[j], r.success_rate, f"{r.successes}/{r.attempted}",
                             ha="center", va="bottom", fontsize=5)
        handles, _ = top.get_legend_handles_labels()
        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="////",
                             label="success with safety violations"))
        top.set_ylabel("success rate\n(line: 95 % Wilson)")
        top.set_ylim(0.0, 1.05)
        top.set_xticks(x, scenarios, rotation=20, ha="right")
        top.legend(handles=handles, ncols=min(len(planners) + 1, 6), loc="lower left",
                   bbox_to_anchor=(0, 1.0))
        _box_panel(axes["steps"], planners, distributions.steps,
                   "steps / makespan bound\n(successful runs)", "no successful run")
        _box_panel(axes["path"], planners, distributions.path,
                   "path length / straight lines\n(successful runs)", "no successful run")
        _box_panel(axes["separation"], planners, distributions.separation,
                   "min separation / d_uav\n(every run; < 1: violation)", "no finished run")
        if timed:
            bottom.set_yscale("log")
        else:
            bottom.text(0.5, 0.5, "no step timed", transform=bottom.transAxes,
                        ha="center", va="center", color="0.4")
            bottom.set_yticks([])
        bottom.set_xlim(-0.5, len(scenarios) - 0.5)
        bottom.set_ylabel("compute per step (ms)\nmedian, line to p99")
        bottom.set_xticks(x, scenarios, rotation=20, ha="right")
    return fig


def comparison_files(fmt: str = "png", tables: Sequence[str] = ("md",),
                     sized: bool = False) -> list[str]:
    """The files `write_comparison` writes in DIR, besides runs/, runs.csv and the
    manifest: the tables, the figure and, for a sweep over sizes, `sizes.<fmt>`."""
    return ["comparison.md", "comparison.csv", *(["comparison.tex"] if "tex" in tables else []),
            f"comparison.{fmt}", *([f"sizes.{fmt}"] if sized else [])]


def write_comparison(out: str | Path, sweep: Sweep, records: Sequence[Mapping[str, Any]],
                     manifest: Mapping[str, Any], fmt: str = "png",
                     tables: Sequence[str] = ("md",)) -> list[Row]:
    """comparison.md, comparison.csv, comparison.tex (with "tex" in `tables`), the figure
    and, when the manifest's config has `sizes` ({scenario: N}), the size figure, from the
    sweep's files."""
    from eospp.results.files import atomic_write_text, save_figure

    out = Path(out)
    cfg = manifest["config"]
    cells = [(s, p) for s in cfg["scenarios"] for p in cfg["planners"]]
    rows = summarize_comparison(records, step_times(sweep, records), cells)
    notes = [
        f"{cfg['runs']} runs per scenario × planner, root seed {cfg['root_seed']}; run k of "
        "every planner flies the same world. Budget of the ES planners (eospp, baseline): "
        f"{manifest['budget_mode']}; the peers do a fixed computation per step.",
        "Runs: attempted, those that failed with an error included. Success: successes over "
        "runs attempted, with its 95 % Wilson score interval; successes with violations: "
        "successful runs that had a safety violation (counted in Success too; drawn apart in "
        "the figure). "
        "Steps and path length: mean ± sample std over the successful runs. Min separation "
        "and clearance: smallest over all runs, over the executed motion. Safety violations: "
        "steps with separation < d_uav or clearance < d_obs, summed over runs / runs with any.",
        "Makespan bound: steps no run keeping the hard constraints can beat, whatever its "
        "assignment (bottleneck assignment's longest way, geodesic round static obstacles, "
        "less the tolerance, over s_max τ; in a wind also each UAV's progress along its "
        "straight line, at most τ (s_max + w · d) a step; in 3D also each climb or descent "
        "at max_vertical_speed). Congestion bound: steps no such run can beat because the "
        "UAVs that must pass one gap share it (a flow cut) or cross a moving obstacle's way "
        "only where and when it leaves it free (a swept cut); 0: neither applies, and in 3D. "
        "Steps / bound: the successful runs' steps over the larger of the two bounds. "
        "Δheading, Δspeed: mean change "
        "between consecutive steps of a UAV on the executed motion (mean over runs).",
        "Compute: wall time of each plan() call, pooled over all steps of all runs.",
    ]
    if not all(r.applicable for r in rows):
        notes.append("n/a: the planner does not fly the scenario (a 2D-only planner on a 3D "
                     "scenario, a planner without classes on a mixed swarm); not run.")
    atomic_write_text(out / "comparison.csv", comparison_csv(rows))
    atomic_write_text(out / "comparison.md", "# EOSPP and its peers\n\n"
                      + comparison_markdown(rows, notes))
    save_figure(comparison_figure(rows, Distributions.of(sweep, records)),
                out / f"comparison.{fmt}")
    if "tex" in tables:
        atomic_write_text(out / "comparison.tex", comparison_latex(rows))
    sizes = cfg.get("sizes") or {}
    if sizes:
        save_figure(size_figure(rows, sizes), out / f"sizes.{fmt}")
    return rows


def _tex(text: str) -> str:
    """Text escaped for LaTeX."""
    for char, escaped in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"),
                          ("$", r"\$"), ("#", r"\#"), ("_", r"\_"), ("{", r"\{"),
                          ("}", r"\}"), ("~", r"\textasciitilde{}"),
                          ("^", r"\textasciicircum{}")):
        text = text.replace(char, escaped)
    return text


def _tex_pm(mean: float, std: float, digits: int = 1) -> str:
    if math.isnan(mean):
        return "--"
    if math.isnan(std):
        return f"${mean:.{digits}f}$"
    return f"${mean:.{digits}f} \\pm {std:.{digits}f}$"


def comparison_latex(rows: Sequence[Row]) -> str:
    """A LaTeX tabular (booktabs) of the comparison: runs, successes, steps and path length
    (mean ± sample std over the successful runs), min separation, compute per step; n/a
    cells say so."""
    head = ("Scenario & Planner & Runs & Success & Steps & Path length (m) & "
            "Min sep. (m) & ms/step (median) \\\\")
    lines = [r"\begin{tabular}{llrrrrrr}", r"\toprule", head, r"\midrule"]
    for r in rows:
        name = f"{_tex(r.scenario)} & {_tex(r.planner)}"
        if not r.applicable:
            lines.append(f"{name} & \\multicolumn{{6}}{{c}}{{{NOT_APPLICABLE}}} \\\\")
            continue
        success = "--" if math.isnan(r.success_rate) else f"{r.successes}/{r.attempted}"
        lines.append(" & ".join([
            name, str(r.attempted), success, _tex_pm(r.steps_mean, r.steps_std),
            _tex_pm(r.path_length_mean, r.path_length_std),
            "--" if math.isnan(r.min_separation) else f"{r.min_separation:.2f}",
            "--" if math.isnan(r.plan_time_ms_median) else _ms(r.plan_time_ms_median),
        ]) + " \\\\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def base_name(scenario: str) -> str:
    """The scenario a sized one was made from: `scale-100@400` -> `scale-100`."""
    return scenario.rpartition("@")[0] or scenario


def size_figure(rows: Sequence[Row], sizes: Mapping[str, int]) -> Any:
    """Makespan (steps of the successful runs, mean with sample std; the makespan bound
    dotted) and compute per step (median, line to p99) against the swarm size N, log-log,
    a line per planner and base scenario. A point without a successful run (or a timed
    step) is left out and listed on the panel; a panel without any point says so."""
    import matplotlib as mpl
    from matplotlib.figure import Figure

    from eospp.results.figures import _STYLE

    cells = [r for r in rows if r.scenario in sizes]
    planners = list(dict.fromkeys(r.planner for r in cells))
    bases = list(dict.fromkeys(base_name(r.scenario) for r in cells))
    colors = mpl.colormaps["tab10"]
    markers = "os^vD<>"
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(7.0, 3.2), dpi=200, layout="constrained")
        left, right = fig.subplots(1, 2)
        missing: dict[str, list[str]] = {"steps": [], "time": []}
        drawn = {"steps": False, "time": False}
        for k, planner in enumerate(planners):
            for b, base in enumerate(bases):
                own = sorted((r for r in cells if r.planner == planner
                              and base_name(r.scenario) == base),
                             key=lambda r: sizes[r.scenario])
                label = planner if len(bases) == 1 else f"{planner}, {base}"
                style = {"color": colors(k % 10), "marker": markers[b % len(markers)],
                         "markersize": 3, "linewidth": 0.9}
                steps = [r for r in own if r.applicable and r.steps_mean > 0]
                missing["steps"] += [f"{label} N={sizes[r.scenario]}" for r in own
                                     if r not in steps]
                if steps:
                    n = [sizes[r.scenario] for r in steps]
                    std = [0.0 if math.isnan(r.steps_std) else r.steps_std for r in steps]
                    left.errorbar(n, [r.steps_mean for r in steps], yerr=std, label=label,
                                  capsize=2, **style)
                    bound = [(sizes[r.scenario], r.makespan_lower_bound) for r in steps
                             if r.makespan_lower_bound > 0]
                    if bound:
                        left.plot(*zip(*bound, strict=True), color=colors(k % 10),
                                  linestyle=":", linewidth=0.7)
                    drawn["steps"] = True
                timed = [r for r in own if r.applicable and r.plan_time_ms_median > 0]
                missing["time"] += [f"{label} N={sizes[r.scenario]}" for r in own
                                    if r not in timed]
                if timed:
                    n = [sizes[r.scenario] for r in timed]
                    med = np.array([r.plan_time_ms_median for r in timed])
                    p99 = np.array([r.plan_time_ms_p99 for r in timed])
                    right.errorbar(n, med, yerr=[np.zeros_like(med), np.maximum(p99 - med, 0)],
                                   label=label, capsize=2, **style)
                    drawn["time"] = True
        for ax, key, ylabel in ((left, "steps", "makespan (steps)\nsuccessful runs, "
                                 "dotted: bound"),
                                (right, "time", "compute per step (ms)\nmedian, bar to p99")):
            ax.set_xlabel("UAVs (N)")
            ax.set_ylabel(ylabel)
            if drawn[key]:
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.legend(loc="best")
            else:
                ax.text(0.5, 0.5, "no successful run" if key == "steps" else "no step timed",
                        transform=ax.transAxes, ha="center", va="center", color="0.4")
                ax.set_xticks([])
                ax.set_yticks([])
            if missing[key] and drawn[key]:
                ax.text(0.02, 0.02, "not shown: " + "; ".join(missing[key][:4])
                        + (" …" if len(missing[key]) > 4 else ""), transform=ax.transAxes,
                        fontsize=5, color="0.4", va="bottom")
    return fig
