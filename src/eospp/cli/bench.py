"""`eospp bench`: throughput, quality at tiny budgets, scale (`eospp.bench`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from eospp.cli.options import EXIT_OK, positive_int

HELP = "speed, quality at tiny budgets, scale (docs/performance.md)"


def _positive_list(text: str) -> tuple[int, ...]:
    """argparse type: a comma-separated list of positive integers, e.g. "1,2,5"."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated positive integers, got {text!r}") from None
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"every value must be > 0, got {text!r}")
    return values


def _preset_list(text: str) -> tuple[str, ...]:
    """argparse type: a comma-separated list of planner presets."""
    from eospp.planners.settings import Preset

    values = tuple(text.split(","))
    unknown = [v for v in values if v not in tuple(Preset)]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown preset {unknown[0]!r} (choose from {', '.join(Preset)})")
    return values


def add_parser(sub) -> None:
    """Register `eospp bench` on the CLI's subparsers."""
    from eospp.bench.report import SIZES

    p = sub.add_parser("bench", help=HELP)
    p.add_argument("--size", choices=tuple(SIZES), default="quick")
    p.add_argument("--out", metavar="FILE.json", help="write the results as JSON")
    p.add_argument("--part", choices=("all", "curve", "scale"), default="all",
                   help="curve: only the budget curve; scale: only generation time vs N "
                        "and the scale runs with peak RSS (each in a fresh process)")
    p.add_argument("--seeds", type=positive_int, default=10,
                   help="seeds per cell of --part curve")
    p.add_argument("--presets", type=_preset_list, default=("paper", "fast"),
                   help="presets of --part curve (comma-separated)")
    p.add_argument("--budgets", type=_positive_list, default=(1, 2, 5, 10, 20, 50, 200),
                   help="CPU ms per step of --part curve (comma-separated)")
    p.add_argument("--runs", type=_positive_list, default=(100, 400, 1000),
                   help="scale runs of --part scale (comma-separated swarm sizes)")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    from eospp.bench.curve import run_curve
    from eospp.bench.report import run_bench
    from eospp.bench.scale import run_scale

    out = Path(args.out) if args.out else None
    if args.part == "curve":
        run_curve(args.seeds, args.presets, args.budgets, out)
    elif args.part == "scale":
        run_scale(args.runs, out)
    else:
        run_bench(args.size, out)
    return EXIT_OK
