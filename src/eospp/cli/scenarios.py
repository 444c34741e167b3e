"""`eospp scenarios`: list the built-in scenarios, or show one as TOML."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from eospp.cli.options import EXIT_OK, UsageError, terminal_safe

HELP = "list the built-in scenarios, or show one as TOML"


def add_parser(sub: Any) -> None:
    sc = sub.add_parser("scenarios", help=HELP)
    sc.add_argument("action", nargs="?", choices=("show",))
    sc.add_argument("name", nargs="?", metavar="NAME")
    sc.set_defaults(func=cmd_scenarios)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from eospp.scenario import ScenarioError, builtin_description, builtin_names, builtin_text

    if args.action == "show":
        if not args.name:
            raise UsageError("eospp scenarios show: NAME is required")
        try:
            sys.stdout.write(builtin_text(args.name))
        except ScenarioError as exc:
            raise UsageError(f"eospp scenarios show: {exc}") from None
        return EXIT_OK
    if args.name:
        raise UsageError(f"eospp scenarios: unexpected {args.name!r} (did you mean 'show'?)")
    for name in builtin_names():
        description = builtin_description(name)
        print(f"{terminal_safe(name):<20s} {terminal_safe(description)}")
    return EXIT_OK
