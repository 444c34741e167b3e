"""`eospp fly`: a decentralised flight, every UAV planning for itself: on the emulated
`[comms]` network in this process, or (`--processes`) as one process per UAV over Zenoh."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from eospp.cli.options import (
    UsageError,
    budget_from_args,
    check_out_dir,
    with_comms,
)

HELP = "fly decentrally: every UAV plans on what it hears (emulated, or processes over Zenoh)"


def add_parser(sub: Any) -> None:
    from eospp.cli.run import add_flight_options, add_json_option, add_scenario_source

    p = sub.add_parser("fly", help=HELP, description=HELP)
    add_scenario_source(p)
    p.add_argument("--processes", action="store_true",
                   help="one process per UAV and a world process, over Zenoh on the loopback "
                        "interface, peer to peer (pip install 'eospp[comms]')")
    add_flight_options(p)
    p.add_argument("--out", metavar="DIR", help="write trajectory.npz and metrics.json here")
    add_json_option(p)
    p.set_defaults(func=cmd_fly)


def cmd_fly(args: argparse.Namespace) -> int:
    from eospp.cli.run import print_report, scenario_from_args
    from eospp.planners.base import PlannerUnavailable
    from eospp.results.metrics import result_summary
    from eospp.results.storage import write_run
    from eospp.world.loop import run
    from eospp.world.registry import lookup

    scenario = with_comms(scenario_from_args(args), args)
    reason = lookup("eospp-dec").not_applicable(scenario)
    if reason:
        raise UsageError(reason)
    if args.processes and args.comms is not None:
        raise UsageError("--comms emulates a network; --processes flies over a real one")
    out = check_out_dir(args.out)
    budget = budget_from_args(args)
    if args.processes:
        from eospp.world.processes import fly_processes

        source = [args.file] if args.file is not None else ["--scenario", args.scenario]
        try:
            result = fly_processes(scenario, source, seed=args.seed, budget=budget)
        except (PlannerUnavailable, RuntimeError) as exc:
            raise UsageError(str(exc)) from None
    else:
        result = run(scenario, "eospp-dec", seed=args.seed, budget=budget)
    summary = (write_run(result, out, figures=False) if out is not None
               else result_summary(result))
    status = print_report(result, summary, out, [], as_json=args.json)
    if not args.json:
        print(f"comms: {json.dumps(summary.get('comms'))}", file=sys.stderr)
    return status
