"""Table II: success rate, path length and #timesteps per scenario × planner, beside the
paper's values and the lower bounds no run can beat (docs/model.md, The paper's Table II
and A run)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eospp.experiments.runner import is_finished
from eospp.results.files import atomic_write_text
from eospp.results.text import counted


@dataclass(frozen=True)
class Reference:
    """A published row: success rate, path length (m) and #timesteps, mean ± std."""

    success_rate: float
    path_length_mean: float
    path_length_std: float
    steps_mean: float
    steps_std: float


#: Paper Table II (EOSPP over 30 runs), as docs/model.md quotes it.
PAPER_TABLE2: dict[tuple[str, str], Reference] = {
    ("obstacle", "eospp"): Reference(1.0, 232.3, 8.2, 38.3, 1.6),
    ("wind", "eospp"): Reference(1.0, 384.7, 19.4, 104.0, 5.1),
}


@dataclass(frozen=True)
class Cell:
    """One scenario × planner over its runs. Path length and steps are over the successful
    runs (mean ± sample std, ddof = 1). A run that failed with an error (an exception in the
    worker) counts in `errors`, not in `runs`, and as a failure in `success_rate`, which is
    successes over every run attempted (runs + errors)."""

    scenario: str
    planner: str
    runs: int
    errors: int
    successes: int
    collisions: int
    timeouts: int
    success_rate: float
    path_length_mean: float
    path_length_std: float
    steps_mean: float
    steps_std: float
    lower_bound_path_length: float  # m, mean over runs (one value in the paper's setup)
    lower_bound_steps: float
    min_separation: float  # m, smallest over all runs
    min_clearance: float  # m, smallest over all runs (inf: no obstacle)
    safety_violations: int  # summed over runs
    workspace_violations: int  # steps ending with a UAV outside the workspace, summed
    mean_generations: float  # per step, mean over runs
    plan_time_ms_p99: float  # largest per-run p99
    paper: Reference | None
    makespan_lower_bound: float = math.nan  # steps, mean over runs
    mean_heading_change: float = math.nan  # rad per UAV-step, mean over runs
    mean_speed_change: float = math.nan  # m/s per UAV-step, mean over runs
    congestion_lower_bound: float = math.nan  # steps, mean over runs
    lower_bound: float = math.nan  # steps, the larger of the two bounds, mean over runs
    steps_over_bound: float = math.nan  # steps / lower_bound, mean over the successful runs


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else math.nan


def _num(record: Mapping[str, Any], key: str, default: float = math.nan) -> float:
    v = record.get(key)
    return default if v is None or v == "" else float(v)


def summarize(records: Sequence[Mapping[str, Any]],
              reference: Mapping[tuple[str, str], Reference] | None = None) -> list[Cell]:
    """Cells in order of first appearance of (scenario, planner) in `records`."""
    reference = PAPER_TABLE2 if reference is None else reference
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["scenario"], r["planner"]), []).append(r)
    cells = []
    for (scenario, planner), rows in groups.items():
        ran = [r for r in rows if is_finished(r)]
        ok = [r for r in ran if r["outcome"] == "success"]
        path = _mean_std([_num(r, "path_length") for r in ok])
        steps = _mean_std([_num(r, "steps") for r in ok])
        n = len(ran)
        cells.append(Cell(
            scenario=scenario, planner=planner, runs=n, errors=len(rows) - n,
            successes=len(ok),
            collisions=sum(r["outcome"] == "collision" for r in ran),
            timeouts=sum(r["outcome"] == "timeout" for r in ran),
            success_rate=len(ok) / len(rows) if rows else math.nan,
            path_length_mean=path[0], path_length_std=path[1],
            steps_mean=steps[0], steps_std=steps[1],
            lower_bound_path_length=_mean([_num(r, "lower_bound_path_length") for r in ran]),
            lower_bound_steps=_mean([_num(r, "lower_bound_steps") for r in ran]),
            min_separation=min((_num(r, "min_separation", math.inf) for r in ran),
                               default=math.nan),
            min_clearance=min((_num(r, "min_clearance", math.inf) for r in ran),
                              default=math.nan),
            safety_violations=int(sum(_num(r, "safety_violations", 0) for r in ran)),
            workspace_violations=int(sum(_num(r, "workspace_violations", 0) for r in ran)),
            mean_generations=_mean([_num(r, "mean_generations") for r in ran]),
            plan_time_ms_p99=max((_num(r, "plan_time_ms_p99") for r in ran),
                                 default=math.nan),
            paper=reference.get((scenario, planner)),
            makespan_lower_bound=_mean([_num(r, "makespan_lower_bound") for r in ran]),
            mean_heading_change=_mean_measured([_num(r, "mean_heading_change") for r in ran]),
            mean_speed_change=_mean_measured([_num(r, "mean_speed_change") for r in ran]),
            congestion_lower_bound=_mean([_num(r, "congestion_lower_bound") for r in ran]),
            lower_bound=_mean([_num(r, "lower_bound") for r in ran]),
            steps_over_bound=_mean_measured([_num(r, "steps") / _num(r, "lower_bound")
                                             for r in ok if _num(r, "lower_bound", 0) > 0]),
        ))
    return cells


#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate: `successes` of `n` runs (nan, nan for
    n = 0). Unlike the normal approximation it stays inside [0, 1] and is not empty at
    0 or n successes."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def _mean_measured(values: Sequence[float]) -> float:
    """Mean over the runs that measured it (smoothness is nan for a run of < 2 steps)."""
    return _mean([v for v in values if not math.isnan(v)])


def _pm(mean: float, std: float, digits: int = 1) -> str:
    if math.isnan(mean):
        return "–"
    return f"{mean:.{digits}f}" if math.isnan(std) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def _g(value: float, digits: int = 1) -> str:
    if math.isnan(value):
        return "–"
    return "∞" if math.isinf(value) else f"{value:.{digits}f}"


def table_csv(cells: Sequence[Cell]) -> str:
    """One row a cell; the paper's values in `paper_*` columns (empty where it has none)."""
    buf = io.StringIO()
    names = [k for k in Cell.__dataclass_fields__ if k != "paper"]
    paper_names = [f"paper_{k}" for k in Reference.__dataclass_fields__]
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(names + paper_names)
    for c in cells:
        d = asdict(c)
        paper = d.pop("paper") or {}
        row = [_csv_value(d[k]) for k in names]
        row += [_csv_value(paper.get(k)) for k in Reference.__dataclass_fields__]
        writer.writerow(row)
    return buf.getvalue()


def _csv_value(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return str(v)


def table_markdown(cells: Sequence[Cell], notes: Sequence[str] = ()) -> str:
    """Our Table II beside the paper's, with the lower bounds, as GitHub markdown."""
    head = ("| Scenario | Planner | Success | Path length (m) | #Timesteps | "
            "Collisions / timeouts | Workspace exits (steps) | Lower bound path (m) | "
            "Lower bound steps | Makespan bound (steps) | Δheading (rad) | Δspeed (m/s) | "
            "Paper success | Paper path length (m) | Paper #timesteps |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for c in cells:
        p = c.paper
        rate = ("–" if math.isnan(c.success_rate)
                else f"{c.success_rate:.2f} ({c.successes}/{c.runs + c.errors})")
        lines.append(" | ".join([
            f"| {c.scenario}", c.planner, rate,
            _pm(c.path_length_mean, c.path_length_std),
            _pm(c.steps_mean, c.steps_std),
            f"{c.collisions} / {c.timeouts}"
            + (f" ({counted(c.errors, 'error')})" if c.errors else ""),
            str(c.workspace_violations),
            _g(c.lower_bound_path_length), _g(c.lower_bound_steps, 0),
            _g(c.makespan_lower_bound, 0), _g(c.mean_heading_change, 3),
            _g(c.mean_speed_change, 3),
            f"{p.success_rate:.1f}" if p else "–",
            _pm(p.path_length_mean, p.path_length_std) if p else "–",
            _pm(p.steps_mean, p.steps_std) if p else "–",
        ]) + " |")
    text = "\n".join(lines) + "\n"
    if notes:
        text += "\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    return text


def standard_notes(cells: Sequence[Cell]) -> list[str]:
    """What every reader of the table needs to know to read it right."""
    notes = [
        "Success: runs that put every UAV within the arrival tolerance of its target before "
        "`max_steps`, without collision. Path length (summed over the UAVs) and #timesteps: "
        "mean ± sample standard deviation (ddof = 1) over the successful runs only.",
        "Lower bounds: path length ≥ Σ assigned distances − N·tolerance; "
        "steps ≥ ⌈(max assigned distance − tolerance) / (s_max τ)⌉.",
        "Makespan bound: the steps no run keeping the hard constraints can beat "
        "whatever its assignment: the bottleneck assignment's longest way (geodesic round the "
        "static obstacles' clearance discs) less the tolerance, over s_max τ (plus the wind). "
        "Δheading, Δspeed: mean change between consecutive steps of a UAV, executed motion.",
    ]
    bounds = [c.lower_bound_steps for c in cells if not math.isnan(c.lower_bound_steps)]
    below = [c for c in cells if c.paper and bounds and c.paper.steps_mean < min(bounds)]
    if below:
        assert below[0].paper is not None  # `below` has only cells with paper figures
        quoted = ", ".join(f"{c.paper.steps_mean:g} ({c.scenario})" for c in below
                           if c.paper is not None)
        notes.append(
            f"The paper's #timesteps ({quoted}) are kinematically impossible under its own "
            f"stated setup: one step moves a UAV at most s_max τ = 2.0 m/s × 0.2 s "
            f"= 0.4 m and the centre UAV starts 25 m from its target, so no run can take "
            f"fewer than {min(bounds):g} steps. Nor do the paper's path lengths fit its step "
            f"counts: {below[0].paper.path_length_mean:g} m over 9 UAVs in "
            f"{below[0].paper.steps_mean:g} steps of 0.2 s is a mean speed of "
            f"{below[0].paper.path_length_mean / (9 * below[0].paper.steps_mean * 0.2):.2f} m/s, "
            "above s_max. We report our numbers beside the paper's and tuned nothing to "
            "match them.")
    notes.append("The paper reports no numbers for the baseline, and none for "
                 "`obstacle-blocking`, which is ours.")
    return notes


def write_tables(out: str | Path, records: Sequence[Mapping[str, Any]],
                 stem: str = "table2", notes: Sequence[str] = (),
                 reference: Mapping[tuple[str, str], Reference] | None = None) -> list[Cell]:
    """`<stem>.md` and `<stem>.csv` in `out`, atomically."""
    cells = summarize(records, reference)
    out = Path(out)
    atomic_write_text(out / f"{stem}.csv", table_csv(cells))
    title = "# Table II: performance over independent runs per scenario and planner\n\n"
    atomic_write_text(out / f"{stem}.md",
                      title + table_markdown(cells, [*notes, *standard_notes(cells)]))
    return cells
