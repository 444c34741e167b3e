"""`eospp scenarios`: list the built-in scenarios, show one as TOML, or generate scenario
files from a procedural family."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from eospp.cli.options import EXIT_OK, UsageError, check_out_dir, nonneg_int, terminal_safe

HELP = "list the built-in scenarios, show one as TOML, or generate scenario files"


def add_parser(sub: Any) -> None:
    sc = sub.add_parser(
        "scenarios", help=HELP,
        description="eospp scenarios: the built-ins with one-line descriptions; "
                    "`show NAME` prints one as TOML; `generate FAMILY --count K --seed S "
                    "--out DIR` writes K scenario files of a procedural family "
                    "(`generate --list` names the families).")
    sc.add_argument("action", nargs="?", choices=("show", "generate"))
    sc.add_argument("name", nargs="?", metavar="NAME")
    sc.add_argument("--list", action="store_true", help="with generate: name the families")
    sc.add_argument("--count", type=nonneg_int, default=20, metavar="K",
                    help="with generate: instances to write (default 20, at most 10000)")
    sc.add_argument("--seed", type=nonneg_int, default=0, metavar="S",
                    help="with generate: instance k is drawn from child k of this seed")
    sc.add_argument("--out", metavar="DIR", help="with generate: the folder for the files "
                                                  "(FAMILY-k[-dynamics][-wind].toml; files "
                                                  "of those names are overwritten)")
    sc.add_argument("--dynamics", action="store_true",
                    help="with generate: add acceleration limits of 1-2 m/s²")
    sc.add_argument("--wind", action="store_true",
                    help="with generate: add a constant wind of 0.2-0.5 m/s from step 5")
    sc.set_defaults(func=cmd_scenarios)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from eospp.scenario import ScenarioError, builtin_description, builtin_names, builtin_text

    if args.action == "generate":
        return _generate(args)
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


def _generate(args: argparse.Namespace) -> int:
    from eospp.results.files import atomic_write_text
    from eospp.scenario.families import FAMILIES, generate, to_toml

    if args.list:
        for family in FAMILIES.values():
            print(f"{family.name:<18s} {family.description}")
        return EXIT_OK
    if not args.name:
        raise UsageError("eospp scenarios generate: FAMILY is required (--list names them)")
    if args.name not in FAMILIES:
        raise UsageError(f"eospp scenarios generate: unknown family {args.name!r} (choose "
                         f"from {', '.join(FAMILIES)})")
    from eospp.scenario.families import MAX_COUNT

    if not 1 <= args.count <= MAX_COUNT:
        raise UsageError(f"--count: must be from 1 to {MAX_COUNT}, got {args.count}")
    if args.out is None:
        raise UsageError("eospp scenarios generate: --out DIR is required")
    out = check_out_dir(args.out)
    assert out is not None
    for data, scenario in generate(args.name, args.count, args.seed, dynamics=args.dynamics,
                                   wind=args.wind):
        atomic_write_text(out / f"{scenario.name}.toml", to_toml(data))
    print(f"wrote {args.count} {args.name} scenario{'s' if args.count > 1 else ''} to {out}")
    return EXIT_OK
