"""Declared parameters: a stage's tuning constants as frozen dataclass fields that carry
their default, their range and a one-line description, so a listing (`eospp planners show`)
or a reader can take all three from the one place they are written."""

from __future__ import annotations

import dataclasses
from typing import Any


def param(default: Any, low: float | None, high: float | None, doc: str) -> Any:
    """A dataclass field with `default`, the closed range [low, high] (None: unbounded on
    that side) and `doc`, its one-line description with its unit."""
    return dataclasses.field(default=default, metadata={"range": (low, high), "doc": doc})


def described(parameters: Any) -> list[tuple[str, Any, tuple, str]]:
    """(name, value, (low, high), description) of each declared field of a parameters
    dataclass (instance or class): what a listing prints."""
    out = []
    for f in dataclasses.fields(parameters):
        value = getattr(parameters, f.name, f.default)
        out.append((f.name, value, f.metadata.get("range", (None, None)),
                    f.metadata.get("doc", "")))
    return out


def check(parameters: Any) -> None:
    """Raise ValueError naming the first field that is not a number of its default's kind
    (an int field takes only integers) or lies outside its declared range."""
    for f in dataclasses.fields(parameters):
        value = getattr(parameters, f.name)
        low, high = f.metadata.get("range", (None, None))
        integer = isinstance(f.default, int) and not isinstance(f.default, bool)
        kind = int if integer else int | float
        where = f"{type(parameters).__name__}.{f.name}"
        if isinstance(value, bool) or not isinstance(value, kind) or value != value:
            raise ValueError(f"{where}: must be {'an integer' if integer else 'a number'}, "
                             f"got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            bound = (f">= {low}" if high is None else f"<= {high}" if low is None
                     else f"in [{low}, {high}]")
            raise ValueError(f"{where}: must be {bound}, got {value!r}")
