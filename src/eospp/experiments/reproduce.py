"""`eospp reproduce`: the paper's experiments (§IV), Table II and Figures 3-8.

30 runs per scenario (`obstacle`, `wind`, and our `obstacle-blocking`) × planner (`eospp`,
`baseline`), with the paper's settings: Table I and the endpoint constraint check, the
real-time budget of one planning interval (0.2 s) unless `--generations` or `--budget-ms`
says otherwise. `run_experiment` is the generic part (sweep + manifest) that other
experiment commands reuse with their own scenarios and planners; `add_sweep_options` and
`sweep_options` give them the same command-line options.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eospp.es import Budget
from eospp.experiments.executors import BACKENDS, ExecutorError, available_cores, open_executor
from eospp.experiments.manifest import (
    budget_mode,
    config_difference,
    machine,
    now,
    read_manifest,
    sweep_config,
    versions,
    write_manifest,
)
from eospp.experiments.runner import Progress, Sweep, SweepError, make_specs, run_sweep
from eospp.scenario import Scenario

PAPER_SCENARIOS = ("obstacle", "wind", "obstacle-blocking")
PAPER_PLANNERS = ("eospp", "baseline")
PAPER_COLLISION_CHECK = "endpoint"  # the paper's formulation checks predicted end points
FIGURE_FORMATS = ("png", "svg", "pdf")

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

    return [builtin_scenario(name).with_planner(collision_check=collision_check)
            for name in PAPER_SCENARIOS]


def run_experiment(out: str | Path, scenarios: Sequence[Scenario], planners: Sequence[str],
                   *, runs: int, root_seed: int = 0, budget: Budget | None = None,
                   backend: str = "local", workers: int | None = None,
                   scheduler: str | None = None, resume: bool = False,
                   progress: Progress | None = None, command: str = "",
                   extra_config: dict[str, Any] | None = None
                   ) -> tuple[Sweep, list[dict[str, Any]], dict[str, Any]]:
    """Run (or resume) the sweep scenarios × planners × runs into `out` and keep its
    manifest.json up to date; returns the sweep, its records and the manifest.

    Raises SweepError when `out` holds another sweep, ExecutorError when the backend cannot
    be had, KeyboardInterrupt (after writing what finished) when interrupted.
    """
    out = Path(out)
    specs = make_specs(scenarios, planners, root_seed, runs, budget)
    sweep = Sweep(out, specs)
    config = sweep_config(list(scenarios), list(planners), runs, root_seed, budget,
                          **(extra_config or {}))
    old = read_manifest(out)
    finished = [r for r in sweep.records() if r.get("error") is None]
    if not resume and (finished or (sweep.runs_dir.is_dir() and any(sweep.runs_dir.iterdir()))):
        raise SweepError(f"{out} already holds runs; pass --resume to continue that sweep, "
                         "or choose another --out")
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
                       runs_after=sum(r.get("error") is None for r in records),
                       failed_runs=sum(r.get("error") is not None for r in records))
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
            records = run_sweep(specs, out, executor, resume=resume, progress=progress)
    except KeyboardInterrupt:
        close("interrupted", sweep.records())
        raise
    except BaseException:
        close("failed", sweep.records())  # e.g. the executor could not start
        raise
    finished = sum(r.get("error") in (None, "") for r in records)
    close("complete" if finished == len(specs) else "incomplete", records)
    return sweep, records, manifest


def _git() -> dict[str, Any] | None:
    from eospp.experiments.manifest import git_commit

    return git_commit()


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


# --------------------------------------------------------------------------- command line


def add_sweep_options(p: argparse.ArgumentParser, runs: int = 30,
                      out: str = "reproduction") -> None:
    """Options every sweep command shares: runs, output, executor, seed, budget, resume."""
    from eospp.cli import _nonneg_int, _positive_int, add_budget_options

    p.add_argument("--runs", type=_positive_int, default=runs, metavar="N",
                   help=f"runs per scenario and planner (default {runs})")
    p.add_argument("--out", default=out, metavar="DIR",
                   help=f"output directory (default ./{out})")
    p.add_argument("--workers", type=_positive_int, metavar="N",
                   help="worker processes (default: the available cores)")
    p.add_argument("--backend", choices=BACKENDS,
                   help="local process pool (default) or dask (pip install 'eospp[dask]')")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://host:8786 (implies "
                        "--backend dask); without it --backend dask starts a LocalCluster")
    p.add_argument("--seed", type=_nonneg_int, default=0, metavar="ROOT",
                   help="root seed; run k uses child k of SeedSequence(ROOT) (default 0)")
    add_budget_options(p)
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR: skip finished runs, redo the rest")
    p.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                   help="figure format (default png)")


def sweep_options(args: argparse.Namespace) -> dict[str, Any]:
    """The executor/budget part of `add_sweep_options`, checked; raises UsageError."""
    from eospp.cli import UsageError, _check_out_dir, budget_from_args

    backend = args.backend or ("dask" if args.scheduler else "local")
    if args.scheduler is not None and backend != "dask":
        raise UsageError("--scheduler needs --backend dask")
    if backend == "dask" and args.scheduler is None and args.workers is None:
        args.workers = available_cores()
    out = _check_out_dir(args.out)
    return {"out": out, "runs": args.runs, "root_seed": args.seed,
            "budget": budget_from_args(args), "backend": backend, "workers": args.workers,
            "scheduler": args.scheduler, "resume": args.resume}


def command_line(command: str, args: argparse.Namespace) -> str:
    """The command as it could be retyped, from the parsed options (for the manifest)."""
    words = ["eospp", command]
    for key, value in sorted(vars(args).items()):
        if key in ("func", "command", "version") or value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        words += [flag] if value is True else [flag, str(value)]
    return " ".join(words)


def add_reproduce_parser(sub: Any) -> argparse.ArgumentParser:
    """Register `eospp reproduce` on the CLI's subparsers."""
    p = sub.add_parser("reproduce", help="the paper's experiments: Table II and Figs. 3-8",
                       description=__doc__.split("\n\n")[0])
    add_sweep_options(p)
    p.add_argument("--collision-check", choices=("endpoint", "swept"),
                   default=PAPER_COLLISION_CHECK,
                   help="planner constraint check (default endpoint, as in the paper)")
    p.set_defaults(func=cmd_reproduce)
    return p


def cmd_reproduce(args: argparse.Namespace) -> int:
    from eospp.cli import EXIT_INTERRUPTED, EXIT_OK, UsageError

    opts = sweep_options(args)
    out = opts.pop("out")
    fmt = args.format
    try:
        sweep, records, manifest = run_experiment(
            out, paper_scenarios(args.collision_check), PAPER_PLANNERS,
            progress=Progress(), command=command_line("reproduce", args),
            extra_config={"collision_check": args.collision_check}, **opts)
    except (SweepError, ExecutorError) as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        kept = sum(r.get("error") is None
                   for r in Sweep(out, make_specs(paper_scenarios(args.collision_check),
                                                  PAPER_PLANNERS, opts["root_seed"],
                                                  opts["runs"], opts["budget"])).records())
        print(f"eospp: interrupted; {kept} finished runs kept in {out} "
              "(continue with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    t0 = time.perf_counter()
    figures = write_reproduction(out, sweep, records, manifest, fmt)
    manifest["outputs"] = {"tables_and_figures_s": round(time.perf_counter() - t0, 3),
                           "figures": [f.name for f in figures]}
    write_manifest(out, manifest)
    failed = sum(r.get("error") is not None for r in records)
    ok = sum(bool(r.get("success")) for r in records)
    print(f"{len(records)} runs ({ok} successful, {failed} failed with an error) in "
          f"{manifest['wall_time_s']:.0f} s; wrote {out}/runs.csv, table2.md, table2.csv, "
          f"manifest.json and {len(figures)} figures", file=sys.stderr)
    from eospp.experiments.table import summarize, table_markdown

    print(table_markdown(summarize(records)), end="")
    return EXIT_OK
