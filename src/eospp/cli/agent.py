"""`eospp agent`: one UAV of a decentralised flight as its own process, talking over
Zenoh to the world process and the other agents (started by `eospp fly --processes`;
on another machine, `--connect tcp/HOST:PORT` of the world)."""

from __future__ import annotations

import argparse
from typing import Any

from eospp.cli.options import add_budget_options, budget_from_args, nonneg_int

HELP = "fly one UAV of a decentralised flight as its own process (Zenoh)"


def add_parser(sub: Any) -> None:
    from eospp.cli.run import add_scenario_source

    p = sub.add_parser("agent", help=HELP, description=HELP)
    add_scenario_source(p)
    p.add_argument("--id", type=nonneg_int, required=True, metavar="K",
                   help="which UAV of the start formation")
    p.add_argument("--connect", required=True, metavar="ENDPOINT",
                   help="the world's Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--run", required=True, metavar="ID", help="the flight's key prefix")
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="S")
    add_budget_options(p)
    p.set_defaults(func=cmd_agent)


def cmd_agent(args: argparse.Namespace) -> int:
    import numpy as np

    from eospp.cli.run import scenario_from_args
    from eospp.comms.zenoh_transport import run_agent
    from eospp.world.registry import default_budget

    scenario = scenario_from_args(args)
    budget = budget_from_args(args) or default_budget(scenario)
    _, planner_ss, _ = np.random.SeedSequence(args.seed).spawn(3)
    return run_agent(args.id, scenario.planner, budget, scenario.limits,
                     np.asarray(scenario.bounds, dtype=float),
                     np.random.default_rng(planner_ss), args.connect, args.run)
