"""What every command shares: exit codes, the one-line usage error, argument types, the
budget and sweep options."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from eospp.results.text import terminal_safe as terminal_safe  # what every command prints

EXIT_OK, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 130, 143


class UsageError(Exception):
    """Bad input from the user: reported as one line, exit status 2."""


class CliParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def _count(text: str, minimum: int, maximum: int | None = None) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise argparse.ArgumentTypeError(f"must be at most {maximum}, got {value}")
    return value


def nonneg_int(text: str) -> int:
    return _count(text, 0)


def positive_int(text: str) -> int:
    return _count(text, 1)


def run_count(text: str) -> int:
    """--runs of a sweep: 1 … `MAX_RUNS`."""
    from eospp.experiments.request import MAX_RUNS

    return _count(text, 1, MAX_RUNS)


def add_budget_options(p: argparse.ArgumentParser) -> None:
    """--budget-ms MS | --generations G, shared by every command that plans."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--budget-ms", type=positive_float, metavar="MS",
                   help="wall-clock budget per planning step (default: tau, 200 ms)")
    g.add_argument("--generations", type=nonneg_int, metavar="G",
                   help="counted budget: G generations per step (bit-for-bit reproducible)")


def budget_from_args(args: argparse.Namespace) -> Any:  # Budget | None
    from eospp.optimizers.budget import Budget

    if args.generations is not None:
        return Budget(generations=args.generations)
    if args.budget_ms is not None:
        return Budget(seconds=args.budget_ms / 1000.0)
    return None


def add_comms_option(p: argparse.ArgumentParser) -> None:
    """--comms PRESET: the network a decentralised planner (eospp-dec) flies on."""
    from eospp.comms.model import CommsPreset

    p.add_argument("--comms", choices=[str(c) for c in CommsPreset],
                   help="the [comms] network of eospp-dec, replacing the scenario's: ideal "
                        "(every message at once), wifi (50 m, 20-50 ms, 5 %% lost), lossy "
                        "(15 m, 0.1-0.3 s, 30 %% lost, re-ordered); docs/decentralised.md")


def with_comms(scenario: Any, args: argparse.Namespace) -> Any:  # Scenario
    """The scenario with the --comms preset as its [comms] table (unchanged without)."""
    if getattr(args, "comms", None) is None:
        return scenario
    from dataclasses import replace

    from eospp.comms.model import comms_preset

    return replace(scenario, comms=comms_preset(args.comms))


def check_out_dir(out: str | None, folders: tuple[str, ...] = ()) -> Path | None:
    """The --out folder, created and tried with a file before any work, so a bad folder
    costs no flight; `folders`: the subfolders the command writes into, each of which must
    be a real folder (a symbolic link there is refused: nothing is written outside --out)."""
    from eospp.results.files import FolderRefused, check_writable, own_folder

    if out is None:
        return None
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out: {out} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot create {out} ({exc.strerror or exc})") from None
    try:
        check_writable(path)
    except OSError as exc:
        raise UsageError(f"--out: cannot write into {out} ({exc.strerror or exc})") from None
    for name in folders:
        try:
            own_folder(path / name, create=False)
        except FolderRefused as exc:
            raise UsageError(f"--out: {exc}") from None
    return path


def add_sweep_options(p: argparse.ArgumentParser, runs: int = 30,
                      out: str = "reproduction") -> None:
    """Options every sweep command shares: runs, output, executor, seed, budget, resume."""
    from eospp.experiments.request import BACKENDS, FIGURE_FORMATS, MAX_RUNS

    p.add_argument("--runs", type=run_count, default=runs, metavar="N",
                   help=f"runs per scenario and planner (default {runs}, at most {MAX_RUNS})")
    p.add_argument("--out", default=out, metavar="DIR",
                   help=f"output directory (default ./{out}); without --resume a DIR that "
                        "already holds a sweep's files (runs/, runs.csv, manifest.json, the "
                        "tables or figures) is refused, and nothing in it is overwritten")
    p.add_argument("--workers", type=positive_int, metavar="N",
                   help="worker processes (default and at most: the cores available to "
                        "eospp; a larger N is lowered to that, with a warning)")
    p.add_argument("--backend", choices=BACKENDS,
                   help="local process pool (default) or dask (pip install 'eospp[dask]')")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://host:8786 (implies "
                        "--backend dask); without it --backend dask starts a LocalCluster")
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="ROOT",
                   help="root seed; run k uses child k of SeedSequence(ROOT) (default 0)")
    add_budget_options(p)
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR: skip finished runs, redo the rest (and "
                        "any run whose files cannot be trusted), then rewrite runs.csv, the "
                        "manifest, the tables and figures")
    p.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                   help="figure format (default png)")


def sweep_options(args: argparse.Namespace) -> dict[str, Any]:
    """The executor/budget part of `add_sweep_options`, checked; raises UsageError."""
    from eospp.experiments.executors import available_cores

    backend = args.backend or ("dask" if args.scheduler else "local")
    if args.scheduler is not None and backend != "dask":
        raise UsageError("--scheduler needs --backend dask")
    cores = available_cores()
    if args.workers is not None and args.scheduler is None and args.workers > cores:
        print(f"eospp: warning: --workers {args.workers}: {cores} cores are available; "
              f"using {cores} workers", file=sys.stderr)
        args.workers = cores
    if backend == "dask" and args.scheduler is None and args.workers is None:
        args.workers = cores
    from eospp.experiments.request import RUNS_DIR

    out = check_out_dir(args.out, folders=(RUNS_DIR,))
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
