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


def parse_list(text: str, what: str) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise UsageError(f"--{what}: give at least one name")
    return list(dict.fromkeys(items))


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register `eospp compare` on the CLI's subparsers."""
    from eospp.experiments.compare import DEFAULT_PLANNERS, DEFAULT_SCENARIOS

    p = sub.add_parser("compare", help=HELP,
                       description="EOSPP side by side with the planners people use "
                       "instead, on the same seeds.")
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS), metavar="LIST",
                   help=f"comma-separated planners (default {','.join(DEFAULT_PLANNERS)})")
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), metavar="LIST",
                   help="comma-separated built-in names or TOML files (default "
                        f"{','.join(DEFAULT_SCENARIOS)})")
    add_comms_option(p)
    add_sweep_options(p, out="comparison")
    p.set_defaults(func=cmd_compare)
    return p


def cmd_compare(args: argparse.Namespace) -> int:
    from eospp.experiments.compare import (
        check_planners,
        comparison_files,
        comparison_markdown,
        load_scenarios,
        write_comparison,
    )
    from eospp.experiments.manifest import write_manifest
    from eospp.experiments.reproduce import run_experiment
    from eospp.experiments.runner import Progress, Sweep, is_finished, make_specs
    from eospp.scenario import ScenarioError

    planners = parse_list(args.planners, "planners")
    try:
        scenarios = [with_comms(s, args)
                     for s in load_scenarios(parse_list(args.scenarios, "scenarios"))]
    except ScenarioError as exc:
        raise UsageError(f"--scenarios: {exc}") from None
    if len({s.name for s in scenarios}) != len(scenarios):
        raise UsageError("--scenarios: two scenarios share a name")
    check_planners(planners, scenarios[0])
    opts = sweep_options(args)
    out = opts.pop("out")
    try:
        sweep, records, manifest = run_experiment(
            out, scenarios, planners, progress=Progress(),
            command=command_line("compare", args), outputs=comparison_files(args.format),
            **opts)
    except KeyboardInterrupt:
        kept = sum(is_finished(r) for r in Sweep(out, make_specs(
            scenarios, planners, opts["root_seed"], opts["runs"], opts["budget"])).records())
        print(f"eospp: interrupted; {counted(kept, 'finished run')} kept in {out} "
              "(continue with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    t0 = time.perf_counter()
    rows = write_comparison(out, sweep, records, manifest, args.format)
    manifest["outputs"] = {"tables_and_figures_s": round(time.perf_counter() - t0, 3),
                           "files": ["runs.csv", "comparison.md", "comparison.csv",
                                     f"comparison.{args.format}"]}
    write_manifest(out, manifest)
    failed = sum(not is_finished(r) for r in records)
    print(f"{counted(len(records), 'run')} ({failed} failed with an error) in "
          f"{manifest['wall_time_s']:.0f} s; wrote {out}/runs.csv, comparison.md, "
          f"comparison.csv, comparison.{args.format}, manifest.json", file=sys.stderr)
    print(comparison_markdown(rows), end="")
    return EXIT_OK
