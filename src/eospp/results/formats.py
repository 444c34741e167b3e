"""The export formats a run can be written in (`eospp run --export`), checked without
importing the exporters."""

from __future__ import annotations

from collections.abc import Iterable

EXPORT_FORMATS = ("csv", "skyc", "skybrush-csv", "crazyflie")
CSV_FOLDER = "csv"  # the per-drone CSV files, in the run's output folder


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """Export formats from "csv,skyc" or ["csv", "skyc"] (docs/shows.md); an unknown one is
    a ValueError."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    names = [str(f).strip().lower() for f in items if str(f).strip()]
    for name in names:
        if name not in EXPORT_FORMATS:
            raise ValueError(f"export: unknown format {name!r} "
                             f"(known: {', '.join(EXPORT_FORMATS)})")
    if not names:
        raise ValueError(f"export: no format given (known: {', '.join(EXPORT_FORMATS)})")
    return tuple(dict.fromkeys(names))
