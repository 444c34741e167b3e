"""The `eospp` command line (SPEC §7).

Exit status: 0 when the command completed (whatever a run's outcome), 2 on bad input with
one line on stderr naming the problem, 130 when interrupted (what was recorded is written).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

EXIT_OK, EXIT_USAGE, EXIT_INTERRUPTED = 0, 2, 130


class UsageError(Exception):
    """Bad input from the user: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _count(text: str, minimum: int = 0) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


def _nonneg_int(text: str) -> int:
    return _count(text, 0)


def _positive_int(text: str) -> int:
    return _count(text, 1)


def add_budget_options(p: argparse.ArgumentParser) -> None:
    """--budget-ms MS | --generations G, shared by every command that plans."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--budget-ms", type=_positive_float, metavar="MS",
                   help="wall-clock budget per planning step (default: tau, 200 ms)")
    g.add_argument("--generations", type=_nonneg_int, metavar="G",
                   help="counted budget: G generations per step (bit-for-bit reproducible)")


def budget_from_args(args: argparse.Namespace):  # -> Budget | None
    from eospp.es import Budget

    if args.generations is not None:
        return Budget(generations=args.generations)
    if args.budget_ms is not None:
        return Budget(seconds=args.budget_ms / 1000.0)
    return None


def build_parser() -> argparse.ArgumentParser:
    from eospp.planners import PLANNER_NAMES

    parser = _Parser(prog="eospp", description="Evolutionary online swarm path planning.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    run = sub.add_parser("run", help="fly one run and report its metrics")
    src = run.add_mutually_exclusive_group()
    src.add_argument("file", nargs="?", metavar="FILE.toml", help="a scenario file")
    src.add_argument("--scenario", metavar="NAME", help="a built-in scenario (eospp scenarios)")
    run.add_argument("--planner", choices=PLANNER_NAMES, default="eospp")
    run.add_argument("--seed", type=_nonneg_int, default=0, metavar="S")
    add_budget_options(run)
    run.add_argument("--collision-check", choices=("swept", "endpoint"),
                     help="override the scenario's constraint check")
    run.add_argument("--preset", choices=("paper", "fast"),
                     help="eospp optimizer: the paper's ES (default) or the fast "
                          "per-UAV coevolution (docs/performance.md)")
    run.add_argument("--out", metavar="DIR", help="write trajectory, metrics and figures here")
    run.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    run.set_defaults(func=cmd_run)

    from eospp.bench import add_parser as add_bench_parser

    add_bench_parser(sub)

    sc = sub.add_parser("scenarios", help="list the built-in scenarios, or show one as TOML")
    sc.add_argument("action", nargs="?", choices=("show",))
    sc.add_argument("name", nargs="?", metavar="NAME")
    sc.set_defaults(func=cmd_scenarios)

    from eospp.experiments.reproduce import add_reproduce_parser

    add_reproduce_parser(sub)
    from eospp.experiments.compare import add_compare_parser

    add_compare_parser(sub)
    return parser


def _scenario_from_args(args: argparse.Namespace):  # -> Scenario
    from eospp.scenario import builtin_scenario, load_scenario

    if args.file is not None:
        return load_scenario(args.file)
    return builtin_scenario(args.scenario or "obstacle")


def _check_out_dir(out: str | None) -> Path | None:
    if out is None:
        return None
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out: {out} exists and is not a directory")
    try:  # before the run, so a bad folder costs no flight
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot create {out} ({exc.strerror or exc})") from None
    return path


def cmd_run(args: argparse.Namespace) -> int:
    from eospp.metrics import result_summary
    from eospp.simulation import run
    from eospp.storage import write_run

    scenario = _scenario_from_args(args)
    if args.collision_check:
        scenario = scenario.with_planner(collision_check=args.collision_check)
    if args.preset:
        scenario = scenario.with_planner(preset=args.preset)
    out = _check_out_dir(args.out)
    budget = budget_from_args(args)
    result = run(scenario, args.planner, seed=args.seed, budget=budget)
    from eospp.planners import default_budget

    used = budget or default_budget(scenario)
    extra = {"budget": {"seconds": used.seconds, "generations": used.generations,
                        "evaluations": used.evaluations},
             "collision_check": scenario.planner.collision_check}
    if used.seconds is not None and result.steps:
        import numpy as np

        over = result.plan_time * 1000.0 - used.seconds * 1000.0  # ms past the budget
        extra["budget_overrun_ms"] = {"p50": float(np.percentile(over, 50)),
                                      "p99": float(np.percentile(over, 99)),
                                      "max": float(over.max()),
                                      "steps_over": int((over > 0).sum())}
    if out is not None:
        summary = write_run(result, out, extra=extra)
    else:
        summary = result_summary(result)
        summary.update(extra)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(human_summary(summary, out))
    return EXIT_INTERRUPTED if result.interrupted else EXIT_OK


def human_summary(s: dict, out: Path | None = None) -> str:
    """A few readable lines about one run."""
    def m(value: float | None, unit: str = " m") -> str:
        return "none" if value is None else f"{value:.2f}{unit}"

    head = (f"{s['scenario']} · {s['planner']} · seed {s['seed']}: {s['outcome']} after "
            f"{s['steps']} steps ({s['flight_time']:.1f} s of flight)")
    lines = [head]
    if s.get("collision"):
        lines.append(f"  collision: {s['collision']}")
    lines += [
        f"  steps        {s['steps']:>8d}    lower bound {s['lower_bound_steps']}",
        f"  path length  {s['path_length']:>8.1f} m  lower bound "
        f"{s['lower_bound_path_length']:.1f} m",
        f"  min separation {m(s['min_separation'])}, min clearance {m(s['min_clearance'])}, "
        f"safety violations {s['safety_violations']}",
        f"  planning: {s['mean_generations']:.1f} generations/step; time per step p50 "
        f"{s['plan_time_ms_p50']:.1f} ms, p99 {s['plan_time_ms_p99']:.1f} ms, max "
        f"{s['plan_time_ms_max']:.1f} ms; {s['infeasible_steps']} infeasible steps",
    ]
    budget = s.get("budget") or {}
    if budget.get("seconds"):
        limit = budget["seconds"] * 1000.0
        over = sum(t > limit for t in s["per_step"]["plan_time_ms"])
        lines.append(f"  budget {limit:.1f} ms/step: {over} steps over it")
        if s.get("budget_overrun_ms"):
            o = s["budget_overrun_ms"]
            lines[-1] += (f" (plan time − budget: p50 {o['p50']:+.2f}, p99 {o['p99']:+.2f}, "
                          f"max {o['max']:+.2f} ms)")
    if out is not None:
        lines.append(f"  wrote {out}/trajectory.npz, metrics.json, trajectory.png, anytime.png")
    if s.get("interrupted"):
        lines.append("  interrupted: the record stops at the last completed step")
    return "\n".join(lines)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from eospp.scenario import builtin_names, builtin_scenario, builtin_text

    if args.action == "show":
        if not args.name:
            raise UsageError("eospp scenarios show: NAME is required")
        sys.stdout.write(builtin_text(args.name))
        return EXIT_OK
    if args.name:
        raise UsageError(f"eospp scenarios: unexpected {args.name!r} (did you mean 'show'?)")
    for name in builtin_names():
        print(f"{name:<20s} {builtin_scenario(name).description}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    try:
        code = _main(argv)
    except KeyboardInterrupt:  # also during the imports of _main
        print("eospp: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    # A KeyboardInterrupt that passed through code compiled from a string (exec of a source
    # string, as dataclasses and numba do while importing) leaves CPython's "unhandled
    # KeyboardInterrupt" flag set though it was caught, and under `python -m eospp` CPython
    # would then end the process by SIGINT instead of this exit status. CPython clears the
    # flag at the start of every exec of a string (tests/test_interrupt.py guards it).
    exec("pass")
    return code


def _main(argv: Sequence[str] | None) -> int:
    from eospp.planners import PlannerUnavailable
    from eospp.scenario import ScenarioError

    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.version:
            from eospp import __version__

            print(f"eospp {__version__}")
            return EXIT_OK
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return int(args.func(args))
    except (UsageError, ScenarioError, PlannerUnavailable) as exc:
        print(f"eospp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output path that cannot be written, a full disk
        where = f": {exc.filename}" if exc.filename else ""
        print(f"eospp: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("eospp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
