"""`eospp planners`: the planners a run can fly (built-in, plug-ins), or one in detail."""

from __future__ import annotations

import argparse
import dataclasses
import enum
from typing import Any

from eospp.cli.options import EXIT_OK, UsageError, terminal_safe

HELP = ("list the planners (built-in and plug-ins) with what they "
        "fly, or show one and its parameters")


def add_parser(sub: Any) -> None:
    pl = sub.add_parser("planners", help=HELP)
    pl.add_argument("action", nargs="?", choices=("show",))
    pl.add_argument("name", nargs="?", metavar="NAME")
    pl.set_defaults(func=cmd_planners)


def _capabilities(entry: Any) -> str:
    dims = "/".join(f"{d}D" for d in entry.dimensions)
    mixed = "mixed" if entry.mixed_swarms else "-"
    missing = entry.missing()
    status = f"needs {missing} ({entry.extra})" if missing else "installed"
    return f"{dims:<6s} {mixed:<6s} {status}"


def cmd_planners(args: argparse.Namespace) -> int:
    from eospp.world.registry import lookup, planner_names, variant_bases

    if args.action == "show":
        if not args.name:
            raise UsageError("eospp planners show: NAME is required")
        try:
            entry = lookup(args.name)
        except ValueError as exc:
            raise UsageError(f"eospp planners show: {exc}") from None
        print(f"name:         {terminal_safe(entry.name)}")
        print(f"description:  {terminal_safe(entry.description)}")
        print(f"dimensions:   {', '.join(f'{d}D' for d in entry.dimensions)}")
        print(f"mixed swarms: {'yes' if entry.mixed_swarms else 'no'}")
        print(f"needs:        {', '.join(entry.needs) or 'nothing beyond eospp'}"
              + (f" (missing: {entry.missing()}; {entry.extra})" if entry.missing() else ""))
        print(f"source:       {terminal_safe(entry.source)}")
        parameters = entry.parameter_class()
        if entry.takes_variants():
            _print_keys(entry.name.partition(":")[0])
        elif parameters is not None and dataclasses.is_dataclass(parameters):
            print("parameters ([planner] table):")
            for f in dataclasses.fields(parameters):
                default = (f.default if f.default is not dataclasses.MISSING else
                           f.default_factory() if f.default_factory is not dataclasses.MISSING
                           else "required")
                shown = default.value if isinstance(default, enum.Enum) else default
                print(f"  {f.name} = {terminal_safe(repr(shown))}")
        if entry.takes_variants():
            _print_variants(entry.name.partition(":")[0])
        return EXIT_OK
    if args.name:
        raise UsageError(f"eospp planners: unexpected {args.name!r} (did you mean 'show'?)")
    for name in planner_names():
        entry = lookup(name)
        print(f"{terminal_safe(name):<14s} {_capabilities(entry):<40s} "
              f"{terminal_safe(entry.description)}")
    bases = variant_bases()
    if bases:
        print(f"variants: {', '.join(f'{b}:VARIANT' for b in bases)} (a preset, an "
              f"ablation or KEY=VALUE: eospp planners show {bases[0]})")
    return EXIT_OK


def _print_keys(name: str) -> None:
    """The `[planner]` table's keys from their declarations: range, description, default;
    each is also a variant `NAME:KEY=VALUE`."""
    from eospp.planners.keys import STAGES, planner_keys

    stages = {cls.__name__ for cls in STAGES}
    print(f"parameters ([planner] table; {name}:KEY=VALUE overrides one):")
    for d in planner_keys().values():
        default = "unset" if d.default is None else _shown(d.default)
        where = f"; the guided preset's {d.owner} stage" if d.owner in stages else ""
        print(f"  {d.key:<21s} {d.range_text():<26s} {d.doc} (default {default}{where})")


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, enum.Enum):
        return str(value.value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _print_variants(name: str) -> None:
    """The named variants."""
    from eospp.planners.variants import NAMED_DESCRIPTIONS

    print(f"variants ({name}:VARIANT, parts joined by ':', a later one winning):")
    for variant, text in NAMED_DESCRIPTIONS.items():
        print(f"  {name}:{variant:<14s} {text}")
