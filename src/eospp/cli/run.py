"""`eospp run`: fly one run and report its metrics (docs/model.md, Interfaces)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from eospp.cli.options import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    UsageError,
    add_budget_options,
    add_comms_option,
    budget_from_args,
    check_out_dir,
    nonneg_float,
    nonneg_int,
    positive_float,
    terminal_safe,
    with_comms,
)
from eospp.results.text import counted

HELP = "fly one run and report its metrics"


def add_parser(sub: Any) -> None:
    from eospp.planners.variants import DEFAULT_HORIZON, DEFAULT_PRESET, Preset
    from eospp.problem.collision import CollisionCheck
    from eospp.world.registry import PLANNER_NAMES

    run = sub.add_parser("run", help=HELP)
    add_scenario_source(run)
    run.add_argument("--planner", default="eospp", metavar="NAME",
                     help=f"{', '.join(PLANNER_NAMES)}, a plug-in, a variant NAME:VARIANT "
                          "(eospp:paper, eospp:no-es, eospp:horizon=3; eospp planners show "
                          "eospp), or module:Class (eospp planners; default eospp)")
    run.add_argument("--decentralised", action="store_true",
                     help="fly the eospp planner decentrally (planner eospp-dec): every UAV "
                          "plans for itself on what it hears over the [comms] network")
    add_flight_options(run)
    run.add_argument("--offline", action="store_true",
                     help="plan each step to the preset's own stopping rule (a cap on "
                          "generations, or convergence) with no wall-clock budget, as fast "
                          "as the machine allows (the file's [run] offline = true); reports "
                          "the total planning time and the peak memory")
    run.add_argument("--collision-check", choices=tuple(CollisionCheck),
                     help="override the scenario's constraint check")
    run.add_argument("--plant", choices=("kinematic", "pyflyt"),
                     help="what flies the commands: eq. (2) (default) or simulated "
                          "quadrotors (pip install 'eospp[pyflyt]'; docs/dynamics.md)")
    default = DEFAULT_PRESET
    described = {Preset.GUIDED: "geodesic guidance round the obstacles, a "
                                f"{DEFAULT_HORIZON}-step horizon, makespan-first "
                                "assignment",
                 Preset.PAPER: "the paper's ES exactly",
                 Preset.FAST: "per-UAV coevolution, docs/performance.md"}
    run.add_argument("--preset", choices=tuple(Preset),
                     help="the eospp planner: " + "; ".join(
                         f"{p} ({'default: ' if p == default else ''}{described[p]})"
                         for p in Preset))
    run.add_argument("--out", metavar="DIR",
                     help="write trajectory.npz, metrics.json, trajectory.png, anytime.png "
                          "and replay.html (a browser replay; a 3D run from the top with "
                          "height as colour, or from the side) here (created if missing; "
                          "files of those names already in DIR are overwritten, anything "
                          "else is left alone)")
    run.add_argument("--animate", action="store_true",
                     help="with --out: also write animation.gif (and animation.mp4 where "
                          "ffmpeg is available); a 3D run from the top, z as colour")
    run.add_argument("--export", metavar="FORMATS",
                     help="with --out: write the flown trajectories for show tools "
                          "(comma-separated: csv, skyc, skybrush-csv, crazyflie; see "
                          "docs/shows.md) and the show safety report; DIR/csv then holds "
                          "this run's drone_NNN.csv files (those of an earlier, larger "
                          "export are removed; a symbolic link there is refused)")
    show = run.add_argument_group("show", "override the scenario's [show] table (the limits "
                                  "the safety report of --export checks; docs/model.md)")
    for flag, unit, usual in (("min-distance", "m", 3.0), ("max-horizontal-speed", "m/s", 10.0),
                              ("max-vertical-speed", "m/s", 2.0),
                              ("max-acceleration", "m/s²", 4.0)):
        show.add_argument(f"--{flag}", type=positive_float, metavar=unit.upper().strip("/²"),
                          help=f"{unit} (default: [show] {flag.replace('-', '_')}, else "
                               f"{usual:g})")
    show.add_argument("--altitude", type=positive_float, metavar="M",
                      help="m, the height a 2D show flies at (default: [show] altitude, else "
                           "[plant] altitude, 10)")
    show.add_argument("--start-time", type=nonneg_float, metavar="S",
                      help="s, the show time of the first sample (default: [show] start_time, "
                           "else 0)")
    add_json_option(run)
    run.set_defaults(func=cmd_run)


_SHOW_FLAGS = ("min_distance", "max_horizontal_speed", "max_vertical_speed",
               "max_acceleration", "altitude", "start_time")


def _show_from_args(scenario: Any, args: argparse.Namespace) -> Any:  # Scenario
    """The scenario with the show flags given on the command line in its [show] table."""
    from dataclasses import replace

    from eospp.scenario import ShowSettings
    from eospp.scenario.model import show_dynamics

    given = {key: getattr(args, key) for key in _SHOW_FLAGS if getattr(args, key) is not None}
    if not given:
        return scenario
    if "altitude" in given:
        if scenario.dimensions != 2:
            raise UsageError(f"--altitude: only for a 2D show ({scenario.name!r} is 3D and "
                             "flies its own z)")
        scenario = replace(scenario, plant=replace(scenario.plant,
                                                   altitude=given["altitude"]))
    show = replace(scenario.show or ShowSettings(), **given)
    limits = scenario.limits
    if limits.dynamics == show_dynamics(scenario.show, replace(limits, dynamics=None)):
        # the acceleration limit came from the show (or there is none): the new show's
        limits = replace(limits, dynamics=show_dynamics(show, limits))
    return replace(scenario, show=show, limits=limits)


def show_limits(scenario: Any) -> Any:  # ShowLimits
    """The limits the show safety report checks: the scenario's [show] table (the drone-show
    tools' defaults without one)."""
    from eospp.results.export import ShowLimits

    show = scenario.show
    if show is None:
        return ShowLimits()
    return ShowLimits(min_distance=show.min_distance,
                      max_horizontal_speed=show.max_horizontal_speed,
                      max_vertical_speed=show.max_vertical_speed,
                      max_acceleration=show.max_acceleration)


def add_flight_options(p: argparse.ArgumentParser) -> None:
    """--comms, --seed and the budget: the options of a flight (`eospp run`, `eospp fly`)."""
    add_comms_option(p)
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="S")
    add_budget_options(p)


def add_json_option(p: argparse.ArgumentParser) -> None:
    """--json: the summary `print_report` prints as one JSON object."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_scenario_source(p: argparse.ArgumentParser) -> None:
    """FILE.toml | --scenario NAME: the scenario a command flies."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("file", nargs="?", metavar="FILE.toml", help="a scenario file")
    src.add_argument("--scenario", metavar="NAME", help="a built-in scenario (eospp scenarios)")


DEFAULT_SCENARIO = "obstacle"  # flown by a bare `eospp run`


def scenario_from_args(args: argparse.Namespace) -> Any:  # Scenario
    from eospp.scenario import ScenarioError, builtin_names, builtin_scenario, load_scenario

    if args.file is not None:
        try:
            return load_scenario(args.file)
        except ScenarioError as exc:
            name = args.file.removesuffix(".toml")
            if name in builtin_names() and not Path(args.file).exists():
                raise UsageError(f"{exc}; did you mean --scenario {name}?") from None
            raise
    if args.scenario is None:
        print(f"eospp: no scenario given: flying the built-in {DEFAULT_SCENARIO!r} "
              "(eospp scenarios lists them)", file=sys.stderr)
    try:
        return builtin_scenario(args.scenario or DEFAULT_SCENARIO)
    except ScenarioError as exc:
        raise UsageError(f"--scenario: {exc}") from None


def cmd_run(args: argparse.Namespace) -> int:
    from eospp.world.registry import lookup

    if args.decentralised:
        if args.planner not in ("eospp", "eospp-dec"):
            raise UsageError(f"--decentralised flies the eospp planner, not {args.planner!r}")
        args.planner = "eospp-dec"
    try:  # before anything is imported for the flight: a bad name answers at once
        entry = lookup(args.planner)
    except ValueError as exc:
        raise UsageError(f"--planner: {exc}") from None
    if (args.animate or args.export) and args.out is None:
        raise UsageError(f"{'--animate' if args.animate else '--export'} needs --out DIR")
    formats = _export_formats(args.export)
    scenario = with_comms(scenario_from_args(args), args)
    if args.offline or scenario.run.offline:
        given = "--budget-ms" if args.budget_ms is not None else (
            "--generations" if args.generations is not None else None)
        if given is not None:
            why = "--offline" if args.offline else "the scenario's [run] offline = true"
            raise UsageError(f"{given}: {why} plans each step to the preset's own stopping "
                             "rule, so it takes no budget")
        scenario = replace(scenario, run=replace(scenario.run, offline=True))
    if args.collision_check:
        scenario = scenario.with_planner(collision_check=args.collision_check)
    if args.preset:
        scenario = scenario.with_planner(preset=args.preset)
    if args.plant:
        scenario = replace(scenario, plant=replace(scenario.plant, kind=args.plant))
    scenario = _show_from_args(scenario, args)
    try:
        entry.check_settings(scenario)
    except ValueError as exc:
        raise UsageError(f"--planner: {exc}") from None
    out = check_out_dir(args.out, folders=_export_folders(formats))
    from eospp.planners.eospp import deadline_warning
    from eospp.results.metrics import result_summary
    from eospp.results.storage import write_run
    from eospp.world.loop import run
    from eospp.world.registry import default_budget

    budget = budget_from_args(args)
    used = budget or default_budget(scenario)
    if args.planner.partition(":")[0] == "eospp" and (
            warning := deadline_warning(len(scenario.start_positions()), used)) is not None:
        print(f"eospp: warning: {warning}", file=sys.stderr)
    progress = None if args.json or not sys.stdout.isatty() else StepProgress(
        scenario.run.max_steps)
    try:
        result = run(scenario, args.planner, seed=args.seed, budget=budget,
                     on_step=progress)
    finally:
        if progress is not None:
            progress.close()
    extra = {"budget": {"seconds": used.seconds, "generations": used.generations,
                        "evaluations": used.evaluations, "sweeps": used.sweeps,
                        "patience": used.patience, "offline": scenario.run.offline},
             "collision_check": scenario.planner.collision_check,
             "planning": {"wall_s": float(result.plan_time.sum()),
                          "peak_rss_mb": peak_rss_mb()}}
    if result.holding is not None and result.holding.any():  # a show's holds, measured
        from eospp.results.holds import hold_report

        extra["holds"] = hold_report(result)
    if used.seconds is not None and result.steps:
        import numpy as np

        over = result.plan_time * 1000.0 - used.seconds * 1000.0  # ms past the budget
        extra["budget_overrun_ms"] = {"p50": float(np.percentile(over, 50)),
                                      "p99": float(np.percentile(over, 99)),
                                      "max": float(over.max()),
                                      "steps_over": int((over > 0).sum())}
    if out is not None:
        from eospp.results.lights import target_colors

        summary = write_run(result, out, extra=extra, colors=target_colors(scenario))
        written = _write_extras(result, out, args.animate, formats, scenario)
    else:
        written = []
        summary = result_summary(result)
        summary.update(extra)
    return print_report(result, summary, out, written, as_json=args.json)


def print_report(result: Any, summary: dict, out: Path | None, written: list[str], *,
                 as_json: bool) -> int:
    """Print a flown run's summary, as one JSON object or as `human_summary`'s lines, and
    return the command's exit status (interrupted or not); `eospp run` and `eospp fly`."""
    if as_json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(human_summary(summary, out, written, dimension=result.dimension))
    return EXIT_INTERRUPTED if result.interrupted else EXIT_OK


def peak_rss_mb() -> float | None:
    """This process's peak resident memory so far, MB (None where the OS does not say)."""
    try:
        import resource
    except ImportError:  # Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KB on Linux, B on macOS
    return peak / (2**20 if sys.platform == "darwin" else 2**10)


class StepProgress:
    """One line on a terminal, rewritten as the run flies: step, distance left, outcome."""

    def __init__(self, max_steps: int, stream: Any = None) -> None:
        self.max_steps = max_steps
        self.stream = stream or sys.stdout
        self.steps = 0
        self.width = 0

    def __call__(self, step: Any) -> None:  # an eospp.world.loop.StepOutcome
        self.steps += 1
        line = (f"  step {self.steps}/{self.max_steps} · distance left "
                f"{step.record['sum_distance']:.1f} m · {step.outcome or 'flying'}")
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = len(line)

    def close(self) -> None:
        """Clear the line, so the summary starts on a clean one."""
        if self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()


def _export_formats(text: str | None) -> tuple[str, ...]:
    """--export, checked before any work."""
    if text is None:
        return ()
    from eospp.results.formats import parse_formats

    try:
        return parse_formats(text)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _export_folders(formats: tuple[str, ...]) -> tuple[str, ...]:
    """The subfolders of --out that --export writes into."""
    from eospp.results.crazyflie import CRAZYFLIE_FOLDER
    from eospp.results.formats import CSV_FOLDER

    return tuple(folder for name, folder in (("csv", CSV_FOLDER), ("crazyflie",
                                                                   CRAZYFLIE_FOLDER))
                 if name in formats)


def _write_extras(result: Any, out: Path, animate: bool, formats: tuple[str, ...],
                  scenario: Any) -> list[str]:
    """The optional outputs of --animate and --export (the scenario's [show] limits and
    start time, lit by its waypoint colours); the names of the files written."""
    from eospp.results.lights import target_colors

    colors = target_colors(scenario)
    written: list[str] = []
    if animate:
        from eospp.results.animation import animate as write_animation
        from eospp.results.animation import ffmpeg_executable

        written += [p.name for p in write_animation(result, out, colors=colors)]
        if ffmpeg_executable() is None:
            print("eospp: animation.mp4 skipped: no ffmpeg (pip install 'eospp[animate]')",
                  file=sys.stderr)
    if formats:
        from eospp.results.export import export_run, write_safety_report

        written += [p.name if p.parent == out else f"{p.parent.name}/"
                    for p in export_run(result, out, formats, limits=show_limits(scenario),
                                        colors=colors,
                                        start_time=(0.0 if scenario.show is None
                                                    else scenario.show.start_time))]
        written += [p.name for p in write_safety_report(result, out, show_limits(scenario))]
    return list(dict.fromkeys(written))


def human_summary(s: dict, out: Path | None = None, written: list[str] | None = None,
                  dimension: int = 2) -> str:
    """A few readable lines about one run (dimension: 2 or 3, for the files written)."""
    def m(value: float | None, unit: str = " m") -> str:
        return "none" if value is None else f"{value:.2f}{unit}"

    head = (f"{terminal_safe(s['scenario'])} · {terminal_safe(s['planner'])} · seed "
            f"{s['seed']}: {s['outcome']} after {counted(s['steps'], 'step')} "
            f"({s['flight_time']:.1f} s of flight)")
    lines = [head]
    if s.get("collision"):
        lines.append(f"  collision: {terminal_safe(s['collision'])}")
    lines += [
        f"  steps        {s['steps']:>8d}    {_step_bounds(s)}",
        f"  path length  {s['path_length']:>8.1f} m  straight lines of the first assignment "
        f"{s['lower_bound_path_length']:.1f} m",
        f"  min separation {m(s['min_separation'])}, min clearance {m(s['min_clearance'])}, "
        f"safety violations {s['safety_violations']}, steps outside the workspace "
        f"{s['workspace_violations']}",
        f"  planning: {s['mean_generations']:.1f} generations/step; time per step p50 "
        f"{s['plan_time_ms_p50']:.1f} ms, p99 {s['plan_time_ms_p99']:.1f} ms, max "
        f"{s['plan_time_ms_max']:.1f} ms; {counted(s['infeasible_steps'], 'infeasible step')}",
    ]
    budget = s.get("budget") or {}
    planning = s.get("planning")
    if planning is not None:
        rss = planning["peak_rss_mb"]
        lines.append(f"  {'offline: ' if budget.get('offline') else ''}planned in "
                     f"{planning['wall_s']:.1f} s of wall time over the steps; peak memory "
                     f"{'unknown' if rss is None else f'{rss:,.0f} MB'}")
    if budget.get("seconds"):
        limit = budget["seconds"] * 1000.0
        over = sum(t > limit for t in s["per_step"]["plan_time_ms"])
        lines.append(f"  budget {limit:.1f} ms/step: {counted(over, 'step')} over it")
        if s.get("budget_overrun_ms"):
            o = s["budget_overrun_ms"]
            lines[-1] += (f" (plan time − budget: p50 {o['p50']:+.2f}, p99 {o['p99']:+.2f}, "
                          f"max {o['max']:+.2f} ms)")
    if out is not None:
        from eospp.results.storage import written_files

        files = [*written_files(dimension), *(written or [])]
        lines.append(f"  wrote {terminal_safe(out)}/" + ", ".join(files))
    if s.get("interrupted"):
        lines.append("  interrupted: the record stops at the last completed step")
    return "\n".join(lines)


def _step_bounds(s: dict) -> str:
    """The two step bounds of a summary, each named: the makespan bound, which no run that
    keeps the hard constraints beats, and the step bound of the first assignment (straight
    lines at top speed), which a planner that re-assigns the targets on the way can beat."""
    text = f"makespan bound {s['makespan_lower_bound']}"
    if s.get("congestion_lower_bound", 0) > s["makespan_lower_bound"]:
        text += f", congestion bound {s['congestion_lower_bound']}"
    step = s["lower_bound_steps"]
    if step != s["makespan_lower_bound"]:
        text += f", step bound of the first assignment {step}"
        if s["outcome"] == "success" and s["steps"] < step:
            text += " (beaten: the targets were re-assigned)"
    return text
