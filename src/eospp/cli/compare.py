"""`eospp compare`: EOSPP side by side with the planners people use instead
(`eospp.experiments.compare`)."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from eospp.cli.options import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    UsageError,
    add_comms_option,
    add_sweep_options,
    command_line,
    sweep_options,
    with_comms,
)
from eospp.results.text import counted

HELP = "EOSPP beside ORCA, a CBF filter, CAPT and the baseline"
SIZE_SCENARIO = "scale-100"  # what --sizes scales when no --scenarios is given


def parse_list(text: str, what: str) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise UsageError(f"--{what}: give at least one name")
    return list(dict.fromkeys(items))


def parse_sizes(text: str) -> list[int]:
    """--sizes: distinct integers >= 1, in the order given."""
    sizes = []
    for word in parse_list(text, "sizes"):
        try:
            n = int(word)
        except ValueError:
            raise UsageError(f"--sizes: expected integers, got {word!r}") from None
        if n < 1:
            raise UsageError(f"--sizes: a size must be >= 1, got {n}")
        sizes.append(n)
    return sizes


def parse_tables(text: str) -> list[str]:
    """--table: formats among md and tex."""
    from eospp.experiments.request import TABLE_FORMATS

    tables = parse_list(text, "table")
    for name in tables:
        if name not in TABLE_FORMATS:
            raise UsageError(f"--table: unknown format {name!r} (choose from "
                             f"{', '.join(TABLE_FORMATS)})")
    return tables


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register `eospp compare` on the CLI's subparsers."""
    from eospp.experiments.request import DEFAULT_PLANNERS, DEFAULT_SCENARIOS

    p = sub.add_parser("compare", help=HELP,
                       description="EOSPP side by side with the planners people use "
                       "instead, on the same seeds.")
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS), metavar="LIST",
                   help="comma-separated planners, variants among them (eospp:paper, "
                        "eospp:no-es, eospp:h1, eospp:horizon=3: eospp planners show eospp; "
                        f"default {','.join(DEFAULT_PLANNERS)})")
    p.add_argument("--scenarios", metavar="LIST",
                   help="comma-separated built-in names or TOML files (default "
                        f"{','.join(DEFAULT_SCENARIOS)})")
    p.add_argument("--sizes", metavar="LIST",
                   help="comma-separated swarm sizes N: each scenario flown at each N (a "
                        "grid keeps its spacing, a ring its arc; named NAME@N), and "
                        f"sizes.FORMAT drawn: makespan and compute vs N (default scenario "
                        f"{SIZE_SCENARIO} with --sizes)")
    p.add_argument("--table", default="md", metavar="FORMATS",
                   help="table formats, comma-separated: md (comparison.md, always written) "
                        "and tex (comparison.tex, a LaTeX tabular: mean ± std, runs)")
    add_comms_option(p)
    add_sweep_options(p, out="comparison")
    p.set_defaults(func=cmd_compare)
    return p


def cmd_compare(args: argparse.Namespace) -> int:
    from eospp.experiments.request import DEFAULT_SCENARIOS, check_planners, load_scenarios
    from eospp.scenario import ScenarioError

    planners = parse_list(args.planners, "planners")
    check_planners(planners)  # the names, before the scenarios are built
    sizes = parse_sizes(args.sizes) if args.sizes is not None else []
    tables = parse_tables(args.table)
    names = args.scenarios or (SIZE_SCENARIO if sizes else ",".join(DEFAULT_SCENARIOS))
    try:
        scenarios = [with_comms(s, args)
                     for s in load_scenarios(parse_list(names, "scenarios"))]
        if sizes:
            from eospp.scenario.sizes import with_size

            scenarios = [with_size(s, n) for s in scenarios for n in sizes]
    except ScenarioError as exc:
        text = str(exc)
        raise UsageError(text if text.startswith("--sizes") else f"--scenarios: {text}") from None
    if len({s.name for s in scenarios}) != len(scenarios):
        raise UsageError("--scenarios: two scenarios share a name")
    check_planners(planners, scenarios)
    opts = sweep_options(args)
    out = opts.pop("out")
    from eospp.experiments.compare import comparison_files, comparison_markdown, write_comparison
    from eospp.experiments.manifest import write_manifest
    from eospp.experiments.reproduce import run_experiment
    from eospp.experiments.runner import Progress, Sweep, is_finished, make_specs

    try:
        sweep, records, manifest = run_experiment(
            out, scenarios, planners, progress=Progress(),
            command=command_line("compare", args),
            outputs=comparison_files(args.format, tables, bool(sizes)),
            extra_config={"sizes": {s.name: s.size for s in scenarios}} if sizes else None,
            **opts)
    except KeyboardInterrupt:
        kept = sum(is_finished(r) for r in Sweep(out, make_specs(
            scenarios, planners, opts["root_seed"], opts["runs"], opts["budget"])).records())
        print(f"eospp: interrupted; {counted(kept, 'finished run')} kept in {out} "
              "(continue with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    t0 = time.perf_counter()
    rows = write_comparison(out, sweep, records, manifest, args.format, tables)
    files = comparison_files(args.format, tables, bool(sizes))
    manifest["outputs"] = {"tables_and_figures_s": round(time.perf_counter() - t0, 3),
                           "files": ["runs.csv", *files]}
    write_manifest(out, manifest)
    failed = sum(not is_finished(r) for r in records)
    print(f"{counted(len(records), 'run')} ({failed} failed with an error) in "
          f"{manifest['wall_time_s']:.0f} s; wrote {out}/runs.csv, {', '.join(files)}, "
          "manifest.json", file=sys.stderr)
    print(comparison_markdown(rows), end="")
    return EXIT_OK
