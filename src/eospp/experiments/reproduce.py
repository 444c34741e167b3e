"""`eospp reproduce`: the paper's experiments (§IV), Table II and Figures 3-8.

30 runs per scenario (`obstacle`, `wind`, and our `obstacle-blocking`) × planner (`eospp`,
`baseline`), with the paper's settings: Table I and the endpoint constraint check, the
real-time budget of one planning interval (0.2 s) unless `--generations` or `--budget-ms`
says otherwise. `run_experiment` is the generic part (sweep + manifest) that other
experiment commands reuse with their own scenarios and planners;
the command line (`eospp.cli`) gives them the same options.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eospp.experiments.executors import available_cores, open_executor
from eospp.experiments.manifest import (
    MANIFEST,
    budget_mode,
    config_difference,
    machine,
    now,
    read_manifest,
    sweep_config,
    versions,
    write_manifest,
)
from eospp.experiments.request import FIGURE_FORMATS as FIGURE_FORMATS
from eospp.experiments.request import PAPER_COLLISION_CHECK
from eospp.experiments.runner import (
    IN_FLIGHT_PER_WORKER,
    RUNS_CSV,
    Progress,
    Sweep,
    SweepError,
    is_finished,
    make_specs,
    run_sweep,
)
from eospp.optimizers.budget import Budget
from eospp.scenario import Scenario

PAPER_SCENARIOS = ("obstacle", "wind", "obstacle-blocking")
PAPER_PLANNERS = ("eospp", "baseline")

#: File stems of the paper's figures; obstacle-blocking (ours) gets unnumbered ones.
PAPER_FIGURES = {
    ("anytime", "obstacle"): "fig3_anytime_obstacle",
    ("anytime", "wind"): "fig4_anytime_wind",
    ("trajectory", "obstacle", "eospp"): "fig5_trajectory_obstacle_eospp",
    ("trajectory", "obstacle", "baseline"): "fig6_trajectory_obstacle_baseline",
    ("trajectory", "wind", "eospp"): "fig7_trajectory_wind_eospp",
    ("trajectory", "wind", "baseline"): "fig8_trajectory_wind_baseline",
    ("anytime", "obstacle-blocking"): "ours_anytime_obstacle-blocking",
    ("trajectory", "obstacle-blocking", "eospp"): "ours_trajectory_obstacle-blocking_eospp",
    ("trajectory", "obstacle-blocking", "baseline"):
        "ours_trajectory_obstacle-blocking_baseline",
}


def paper_scenarios(collision_check: str = PAPER_COLLISION_CHECK) -> list[Scenario]:
    """The built-in scenarios of the reproduction, with the constraint check set."""
    from eospp.scenario import builtin_scenario

    return [builtin_scenario(name).with_planner(collision_check=collision_check,
                                                preset="paper")
            for name in PAPER_SCENARIOS]


def run_experiment(out: str | Path, scenarios: Sequence[Scenario], planners: Sequence[str],
                   *, runs: int, root_seed: int = 0, budget: Budget | None = None,
                   backend: str = "local", workers: int | None = None,
                   scheduler: str | None = None, resume: bool = False,
                   progress: Progress | None = None, command: str = "",
                   extra_config: dict[str, Any] | None = None, outputs: Sequence[str] = ()
                   ) -> tuple[Sweep, list[dict[str, Any]], dict[str, Any]]:
    """Run (or resume) the sweep scenarios × planners × runs into `out` and keep its
    manifest.json up to date; returns the sweep, its records and the manifest.

    outputs: the files the caller writes into `out` from the records (tables, figures).
    Without `resume`, a DIR already holding any file of a sweep (runs/ with anything in it,
    runs.csv, manifest.json or one of `outputs`) is refused: nothing in it is overwritten.

    Raises SweepError when `out` holds another sweep, ExecutorError when the backend cannot
    be had, KeyboardInterrupt (after writing what finished) when interrupted.
    """
    out = Path(out)
    specs = make_specs(scenarios, planners, root_seed, runs, budget)
    sweep = Sweep(out, specs)
    config = sweep_config(list(scenarios), list(planners), runs, root_seed, budget,
                          **(extra_config or {}))
    old = read_manifest(out)
    finished = [r for r in sweep.records() if is_finished(r)]
    if not resume:
        if finished or (sweep.runs_dir.is_dir() and any(sweep.runs_dir.iterdir())):
            raise SweepError(f"{out} already holds runs; pass --resume to continue that "
                             "sweep, or choose another --out")
        held = [name for name in (RUNS_CSV, MANIFEST, *outputs)
                if os.path.lexists(out / name)]
        if held:
            raise SweepError(f"{out} already holds {held[0]}, which this sweep would "
                             "overwrite; pass --resume to continue the sweep there, or "
                             "choose another --out")
    if resume and old is not None:
        diff = config_difference(old.get("config", {}), config)
        if diff is not None:
            raise SweepError(f"--resume: {out} holds a sweep with a different {diff!r}; "
                             "resume it with the options it was started with")
    sessions = list(old.get("sessions", [])) if (resume and old) else []
    session: dict[str, Any] = {"started": now(), "command": command, "backend": backend,
                               "workers": workers, "scheduler": scheduler,
                               "runs_before": len(finished), "status": "running"}
    manifest: dict[str, Any] = {
        "config": config, "budget_mode": budget_mode(budget, list(scenarios))["description"],
        "machine": machine(), "versions": versions(("dask", "distributed")
                                                   if backend == "dask" else ()),
        "git": _git(), "sessions": [*sessions, session], "status": "running",
    }
    out.mkdir(parents=True, exist_ok=True)
    write_manifest(out, manifest)
    t0 = time.perf_counter()

    def close(status: str, records: list[dict[str, Any]]) -> None:
        session.update(status=status, finished=now(),
                       wall_time_s=round(time.perf_counter() - t0, 3),
                       runs_after=sum(is_finished(r) for r in records),
                       failed_runs=sum(not is_finished(r) for r in records))
        manifest["status"] = status
        manifest["wall_time_s"] = round(sum(s.get("wall_time_s") or 0.0
                                            for s in manifest["sessions"]), 3)
        write_manifest(out, manifest)

    try:
        with open_executor(backend, workers, scheduler) as executor:
            if backend == "dask":
                from eospp.experiments.executors import describe_dask

                session.update(describe_dask(executor))
            elif workers is None:
                session["workers"] = available_cores()
            in_flight = IN_FLIGHT_PER_WORKER * (session.get("workers") or available_cores())
            records = run_sweep(specs, out, executor, resume=resume, progress=progress,
                                in_flight=in_flight)
    except KeyboardInterrupt:
        close("interrupted", sweep.records())
        raise
    except BaseException:
        close("failed", sweep.records())  # e.g. the executor could not start
        raise
    done = sum(is_finished(r) for r in records)
    close("complete" if done == len(specs) else "incomplete", records)
    return sweep, records, manifest


def _git() -> dict[str, Any] | None:
    from eospp.experiments.manifest import git_commit

    return git_commit()


def reproduction_files(fmt: str = "png") -> list[str]:
    """The files `write_reproduction` writes in DIR, besides runs/, runs.csv and the
    manifest."""
    return ["table2.md", "table2.csv", *(f"{stem}.{fmt}" for stem in PAPER_FIGURES.values())]


def write_reproduction(out: str | Path, sweep: Sweep, records: list[dict[str, Any]],
                       manifest: dict[str, Any], fmt: str = "png") -> list[Path]:
    """table2.md, table2.csv and the figures; returns the figure paths."""
    from eospp.experiments.figures import write_figures
    from eospp.experiments.table import write_tables

    cfg = manifest["config"]
    notes = [f"{cfg['runs']} runs per scenario × planner, root seed {cfg['root_seed']}; "
             f"budget: {manifest['budget_mode']}; constraint check: "
             f"{cfg.get('collision_check', '?')}."]
    write_tables(out, records, notes=notes)
    return write_figures(out, sweep, records, fmt=fmt, names=PAPER_FIGURES)
