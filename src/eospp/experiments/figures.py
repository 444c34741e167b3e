"""Figures of a sweep: anytime curves per scenario (paper Figs. 3-4) and the trajectories of
one representative run per scenario × planner (Figs. 5-8), drawn with `eospp.results.figures`.

Choices, stated in the figures' titles and docs/reproduction.md:
- Anytime curves: the median over runs with the interquartile band, per planner. A
  successful run is held at its final value until the last run of its planner ends (the
  swarm stays at its targets); a run that collided stops at its collision step.
- Wind onsets differ per run (uniform in 5-30): the curves are not aligned; the range of
  onsets drawn from is shaded, and each run's onset is a tick on the time axis.
- Representative run: among the cell's runs with its most common outcome, the one with the
  median number of steps (the lower median; ties go to the lowest run index).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eospp.experiments.runner import is_finished
from eospp.world.record import RunResult


def representative(records: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The run that stands for a cell: median steps within its most common outcome."""
    ran = [r for r in records if is_finished(r)]
    if not ran:
        return None
    counts = Counter(r["outcome"] for r in ran)
    order = ("success", "collision", "timeout")
    common = max(counts, key=lambda o: (counts[o], -order.index(o) if o in order else -9))
    pool = sorted((r for r in ran if r["outcome"] == common),
                  key=lambda r: (int(r["steps"]), int(r["run"])))
    return pool[(len(pool) - 1) // 2]


@dataclass(frozen=True)
class AnytimeRun:
    """What the anytime figure needs of a run, without its trajectory (a sweep's figure
    reads every run of a scenario).

    sum_distance: (T,) float, m; the sum of distances to the assigned targets per step.
    """

    sum_distance: np.ndarray
    success: bool
    wind_onset: int | None

    @classmethod
    def of(cls, result: RunResult) -> AnytimeRun:
        return cls(result.sum_distance, result.success, result.wind_onset)


def held_curve(run: AnytimeRun, length: int) -> np.ndarray:
    """The run's sum of distances per step; a successful run held at its last value."""
    curve = run.sum_distance
    if run.success and 0 < len(curve) < length:
        curve = np.concatenate([curve, np.full(length - len(curve), curve[-1])])
    return curve


def anytime_figure(results: Mapping[str, Sequence[AnytimeRun]], title: str) -> Any:
    """Median and IQR of the sum of distances per planner; wind onsets marked."""
    from eospp.results.figures import plot_anytime

    curves = {}
    for planner, runs in reversed(list(results.items())):  # the first planner drawn on top
        length = max((len(r.sum_distance) for r in runs), default=0)
        curves[planner] = [held_curve(r, length) for r in runs]
    onsets = sorted({r.wind_onset for runs in results.values() for r in runs
                     if r.wind_onset is not None})
    return plot_anytime(curves, title=title, onsets=onsets, band="iqr", onset_ticks=True,
                        legend_loc="best")


def trajectory_figure(result: RunResult, run: int, title_prefix: str = "") -> Any:
    from eospp.results.figures import plot_trajectory

    title = (f"{title_prefix}{result.scenario}, {result.planner}\n"
             f"run {run} (representative): {result.outcome}, {result.steps} steps")
    return plot_trajectory(result, title=title)


def write_figures(out: str | Path, sweep: Any, records: Sequence[Mapping[str, Any]],
                  fmt: str = "png", names: Mapping[tuple[str, ...], str] | None = None
                  ) -> list[Path]:
    """Anytime figure per scenario and trajectory figure per scenario × planner.

    sweep: the `runner.Sweep` whose per-run NPZ files hold the trajectories.
    names: optional file stems, keyed ("anytime", scenario) or ("trajectory", scenario,
    planner); default `anytime_<scenario>` and `trajectory_<scenario>_<planner>`.
    Returns the paths written.
    """
    from eospp.results.files import save_figure
    from eospp.results.storage import load_result

    out = Path(out)
    names = names or {}
    by_cell: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        by_cell.setdefault((r["scenario"], r["planner"]), []).append(r)

    def load(record: Mapping[str, Any]) -> RunResult | None:
        spec = sweep.spec_of(record)
        path = sweep.npz_path(spec) if spec is not None else None
        return load_result(path) if path is not None and path.exists() else None

    written = []
    scenarios = list(dict.fromkeys(s for s, _ in by_cell))
    for scenario in scenarios:
        results: dict[str, list[AnytimeRun]] = {}
        for (s, planner), rows in by_cell.items():
            if s == scenario:
                loaded = (load(r) for r in rows if is_finished(r))
                results[planner] = [AnytimeRun.of(x) for x in loaded if x is not None]
        stem = names.get(("anytime", scenario), f"anytime_{scenario}")
        title = f"{_label(stem)}{scenario} scenario"
        path = out / f"{stem}.{fmt}"
        save_figure(anytime_figure(results, title), path)
        written.append(path)
    for (scenario, planner), rows in by_cell.items():
        rep = representative(rows)
        result = load(rep) if rep is not None else None
        if rep is None or result is None:
            continue
        stem = names.get(("trajectory", scenario, planner), f"trajectory_{scenario}_{planner}")
        path = out / f"{stem}.{fmt}"
        save_figure(trajectory_figure(result, int(rep["run"]), _label(stem)), path)
        written.append(path)
    return written


def _label(stem: str) -> str:
    """ "fig5_…" -> "Fig. 5 · " for titles; nothing for unnumbered figures."""
    head = stem.split("_", 1)[0]
    return f"Fig. {head[3:]} · " if head.startswith("fig") and len(head) > 3 else ""
