"""`eospp reproduce`: the paper's experiments, Table II and Figs. 3-8
(`eospp.experiments.reproduce`)."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from eospp.cli.options import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_sweep_options,
    command_line,
    sweep_options,
)
from eospp.results.text import counted

HELP = "the paper's experiments: Table II and Figs. 3-8"


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register `eospp reproduce` on the CLI's subparsers."""
    from eospp.experiments.request import PAPER_COLLISION_CHECK

    p = sub.add_parser("reproduce", help=HELP,
                       description="The paper's experiments (§IV): 30 runs per scenario "
                       "(obstacle, wind, obstacle-blocking) × planner (eospp, baseline), "
                       "Table II and Figures 3-8.")
    add_sweep_options(p)
    p.add_argument("--collision-check", choices=("endpoint", "swept"),
                   default=PAPER_COLLISION_CHECK,
                   help="planner constraint check (default endpoint, as in the paper)")
    p.set_defaults(func=cmd_reproduce)
    return p


def cmd_reproduce(args: argparse.Namespace) -> int:
    from eospp.experiments.manifest import write_manifest
    from eospp.experiments.reproduce import (
        PAPER_PLANNERS,
        paper_scenarios,
        reproduction_files,
        run_experiment,
        write_reproduction,
    )
    from eospp.experiments.runner import Progress, Sweep, is_finished, make_specs
    from eospp.experiments.table import summarize, table_markdown

    opts = sweep_options(args)
    out = opts.pop("out")
    fmt = args.format
    try:
        sweep, records, manifest = run_experiment(
            out, paper_scenarios(args.collision_check), PAPER_PLANNERS,
            progress=Progress(), command=command_line("reproduce", args),
            extra_config={"collision_check": args.collision_check},
            outputs=reproduction_files(fmt), **opts)
    except KeyboardInterrupt:
        kept = sum(is_finished(r)
                   for r in Sweep(out, make_specs(paper_scenarios(args.collision_check),
                                                  PAPER_PLANNERS, opts["root_seed"],
                                                  opts["runs"], opts["budget"])).records())
        print(f"eospp: interrupted; {counted(kept, 'finished run')} kept in {out} "
              "(continue with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    t0 = time.perf_counter()
    figures = write_reproduction(out, sweep, records, manifest, fmt)
    manifest["outputs"] = {"tables_and_figures_s": round(time.perf_counter() - t0, 3),
                           "figures": [f.name for f in figures]}
    write_manifest(out, manifest)
    failed = sum(not is_finished(r) for r in records)
    ok = sum(bool(r.get("success")) for r in records)
    print(f"{counted(len(records), 'run')} ({ok} successful, {failed} failed with an error) in "
          f"{manifest['wall_time_s']:.0f} s; wrote {out}/runs.csv, table2.md, table2.csv, "
          f"manifest.json and {len(figures)} figures", file=sys.stderr)
    print(table_markdown(summarize(records)), end="")
    return EXIT_OK
