"""`eospp animate DIR`: the animation of a run saved by `eospp run --out DIR`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from eospp.cli.options import EXIT_OK, UsageError, positive_float, positive_int

HELP = "animation.gif (and .mp4) of a run saved with --out"


def add_parser(sub: Any) -> None:
    p = sub.add_parser("animate", help=HELP)
    p.add_argument("dir", metavar="DIR", help="a folder written by eospp run --out")
    p.add_argument("--max-frames", type=positive_int, metavar="F",
                   help="longer runs are subsampled to F evenly spaced steps (default 150)")
    p.add_argument("--fps", type=positive_float, help="frames per second (default 10)")
    p.add_argument("--formats", default="gif,mp4", metavar="LIST",
                   help="comma-separated: gif, mp4 (default gif,mp4; mp4 needs ffmpeg)")
    p.set_defaults(func=cmd_animate)


def cmd_animate(args: argparse.Namespace) -> int:
    from eospp.results.animation import FORMATS, animate, ffmpeg_executable
    from eospp.results.storage import load_result

    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise UsageError(f"--formats: choose from {', '.join(FORMATS)}, got {args.formats!r}")
    path = Path(args.dir) / "trajectory.npz"
    if not path.is_file():
        raise UsageError(f"{args.dir}: no trajectory.npz (write one with eospp run --out)")
    try:
        result = load_result(path)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if "mp4" in formats and ffmpeg_executable() is None:
        print("eospp: animation.mp4 skipped: no ffmpeg (pip install 'eospp[animate]')",
              file=sys.stderr)
    options = {k: v for k, v in (("max_frames", args.max_frames), ("fps", args.fps))
               if v is not None}
    written = animate(result, args.dir, formats=formats, **options)
    print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK
