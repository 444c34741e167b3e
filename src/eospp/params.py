"""Declared parameters: tuning constants as frozen dataclass fields that carry their default,
their range and a one-line description, so a listing (`eospp planners show`), the scenario
reader and the command line's `NAME:KEY=VALUE` take all three from the one place they are
written.

The standard library alone: every layer may declare its parameters with `param`.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import numbers
from typing import Any

_BOOLEANS = {"true": True, "yes": True, "on": True, "1": True,
             "false": False, "no": False, "off": False, "0": False}


def param(default: Any, low: float | None, high: float | None, doc: str, *,
          key: str | None = None, low_open: bool = False, kind: type | None = None) -> Any:
    """A dataclass field with `default`, the closed range [low, high] (None: unbounded on
    that side; `low_open`: low itself excluded) and `doc`, its one-line description with
    its unit. key: its name in the `[planner]` table when that is not the field's (a
    Python keyword); kind: int or float when the default is None (unset)."""
    metadata = {"range": (low, high), "doc": doc, "key": key, "low_open": low_open,
                "kind": kind}
    return dataclasses.field(default=default, metadata=metadata)


@dataclasses.dataclass(frozen=True)
class Declared:
    """One declared parameter: where it lives, what it takes and what it is."""

    key: str  # its name in the [planner] table and after NAME: on the command line
    owner: str  # the dataclass declaring it
    field: str  # the field there
    kind: type  # int, float, bool or a StrEnum (its values the choices)
    default: Any  # None: unset
    low: float | None = None  # inclusive unless low_open, numbers only
    high: float | None = None  # inclusive
    low_open: bool = False
    doc: str = ""

    @property
    def choices(self) -> tuple[str, ...]:
        """The values a choice takes (empty for numbers and booleans)."""
        return tuple(str(c) for c in self.kind) if issubclass(self.kind, enum.Enum) else ()

    def range_text(self) -> str:
        """The values accepted: "integer in [1, 50]", "number in (0, ∞)", "true or false",
        "paper | fast | guided"."""
        if self.kind is bool:
            return "true or false"
        if self.choices:
            return " | ".join(self.choices)
        low = "(-∞" if self.low is None else f"{'(' if self.low_open else '['}{_number(self.low)}"
        high = "∞)" if self.high is None else f"{_number(self.high)}]"
        return f"{'integer' if self.kind is int else 'number'} in {low}, {high}"

    def convert(self, value: Any) -> Any:
        """`value` (a Python or TOML value) as this parameter's kind; ValueError ("must be
        an integer in [1, 50], got 0") when it is not one or lies outside the range."""
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"must be true or false, got {value!r}")
            return value
        if self.choices:
            if str(value) not in self.choices or not isinstance(value, str):
                raise ValueError(f"must be one of {', '.join(self.choices)}, got {value!r}")
            return self.kind(value)
        wanted = numbers.Integral if self.kind is int else numbers.Real
        if (isinstance(value, bool) or not isinstance(value, wanted)
                or not math.isfinite(float(value)) or not self._within(float(value))):
            raise ValueError(f"must be {self._article()}{self.range_text()}, got {value!r}")
        return int(value) if isinstance(value, numbers.Integral) and self.kind is int \
            else float(value)

    def parse(self, text: str) -> Any:
        """The value written `text` on the command line; ValueError naming the key and its
        range when it is not one."""
        if self.kind is bool:
            if text.lower() not in _BOOLEANS:
                raise ValueError(f"{self.key} must be true or false, got {text!r}")
            return _BOOLEANS[text.lower()]
        if self.choices:
            if text not in self.choices:
                raise ValueError(f"{self.key} must be one of {', '.join(self.choices)}, "
                                 f"got {text!r}")
            return self.kind(text)
        try:  # digits as written: no "1_000" (two names, one value, one file name)
            value: float = math.nan if "_" in text else (
                int(text) if self.kind is int else float(text))
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or not self._within(value):
            raise ValueError(f"{self.key} must be {self._article()}{self.range_text()}, got "
                             f"{text!r}")
        return value

    def _article(self) -> str:
        return "an " if self.kind is int else "a "

    def _within(self, value: float) -> bool:
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or value <= self.high


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def declared(parameters: Any) -> list[Declared]:
    """The declared fields (made with `param`) of a parameters dataclass (instance or
    class), in their order."""
    cls = parameters if isinstance(parameters, type) else type(parameters)
    out = []
    for f in dataclasses.fields(parameters):
        if "doc" not in f.metadata:
            continue
        low, high = f.metadata["range"]
        kind = f.metadata["kind"] or type(f.default)
        out.append(Declared(key=f.metadata["key"] or f.name, owner=cls.__name__,
                            field=f.name, kind=kind, default=f.default, low=low, high=high,
                            low_open=f.metadata["low_open"], doc=f.metadata["doc"]))
    return out


def described(parameters: Any) -> list[tuple[str, Any, tuple, str]]:
    """(name, value, (low, high), description) of each declared field of a parameters
    dataclass (instance or class): what a listing prints."""
    return [(d.field, getattr(parameters, d.field, d.default), (d.low, d.high), d.doc)
            for d in declared(parameters)]


def check(parameters: Any) -> None:
    """Raise ValueError naming the first declared field whose value is not one of its kind
    (an int field takes only integers) or lies outside its declared range. A field whose
    default is None may stay None."""
    for d in declared(parameters):
        value = getattr(parameters, d.field)
        where = f"{d.owner}.{d.field}"
        if value is None and d.default is None:
            continue
        if d.kind is bool or d.choices:
            try:
                d.convert(value)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
            continue
        integer = d.kind is int
        kind = int if integer else int | float
        if isinstance(value, bool) or not isinstance(value, kind) or value != value:
            raise ValueError(f"{where}: must be {'an integer' if integer else 'a number'}, "
                             f"got {value!r}")
        if not d._within(value):
            low = f"{'> ' if d.low_open else '>= '}{d.low}"
            bound = (low if d.high is None else f"<= {d.high}" if d.low is None
                     else f"in {'(' if d.low_open else '['}{d.low}, {d.high}]")
            raise ValueError(f"{where}: must be {bound}, got {value!r}")


__all__ = ["Declared", "check", "declared", "described", "param"]
