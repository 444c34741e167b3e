"""One TOML table of a scenario file, read key by key: each value checked as it is read,
its dotted path in every message, unknown keys rejected (`Table.finish`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

from eospp.observation import MAX_MAGNITUDE
from eospp.scenario.errors import ScenarioError

T = TypeVar("T")

MAX_COUNT = 10**9  # any integer in a file (steps, sizes, indices)


class Table:
    """Reads one TOML table with a dotted path for messages; rejects unknown keys."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: must be a table, got {kind_of(data)}")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def _field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str) -> Any:
        self.used.add(key)
        return self.data[key]

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonneg: bool = False, required: bool = False) -> float:
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        return read_number(self.raw(key), self._field(key), positive=positive, nonneg=nonneg)

    def integer(self, key: str, default: int | None = None, *, minimum: int | None = None,
                required: bool = False) -> int:
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        value = self.raw(key)
        name = self._field(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{name}: must be an integer, got {kind_of(value)}")
        if minimum is not None and value < minimum:
            raise ScenarioError(f"{name}: must be >= {minimum}, got {value}")
        if value > MAX_COUNT:
            raise ScenarioError(f"{name}: must be <= {MAX_COUNT:g}, got {value}")
        return value

    def string(self, key: str, default: str | None = None, *,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in self.data:
            if default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        value = self.raw(key)
        name = self._field(key)
        if not isinstance(value, str):
            raise ScenarioError(f"{name}: must be a string, got {kind_of(value)}")
        if choices is not None and value not in choices:
            raise ScenarioError(f"{name}: must be one of {', '.join(choices)}, got {value!r}")
        return value

    def point(self, key: str, dims: int, default: tuple[float, ...] | None = None, *,
              required: bool = False) -> tuple[float, ...]:
        """A point or velocity with `dims` components: [x, y] or [x, y, z]."""
        if key not in self.data:
            if required or default is None:
                raise ScenarioError(f"{self._field(key)}: missing")
            return default
        return read_point(self.raw(key), self._field(key), dims)

    def table(self, key: str) -> Table | None:
        if key not in self.data:
            return None
        return Table(self.raw(key), self._field(key))

    def optional(self, key: str, parse: Callable[[Table], T], default: T) -> T:
        """The optional sub-table `key` read by `parse`, its unknown keys rejected; `default`
        when the table is absent."""
        sub = self.table(key)
        if sub is None:
            return default
        value = parse(sub)
        sub.finish()
        return value

    def tables(self, key: str) -> list[Table]:
        if key not in self.data:
            return []
        value = self.raw(key)
        name = self._field(key)
        if not isinstance(value, list):
            raise ScenarioError(f"{name}: must be an array of tables, got {kind_of(value)}")
        return [Table(item, f"{name}[{i}]") for i, item in enumerate(value)]

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(f"{self._field(unknown[0])}: unknown key")


def kind_of(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def read_number(value: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{name}: must be a number, got {kind_of(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{name}: must be finite, got {value}")
    if abs(value) > MAX_MAGNITUDE:
        raise ScenarioError(f"{name}: must be at most {MAX_MAGNITUDE:g} in magnitude, "
                            f"got {value:g}")
    if positive and value <= 0.0:
        raise ScenarioError(f"{name}: must be > 0, got {value:g}")
    if nonneg and value < 0.0:
        raise ScenarioError(f"{name}: must be >= 0, got {value:g}")
    return value


def read_vector(value: Any, name: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{name}: must be an array of two numbers [x, y]")
    return (read_number(value[0], f"{name}[0]"), read_number(value[1], f"{name}[1]"))


def read_point(value: Any, name: str, dims: int) -> tuple[float, ...]:
    """[x, y] in 2D (`_vector`), [x, y, z] in 3D."""
    if dims == 2:
        return read_vector(value, name)
    if not isinstance(value, list):
        raise ScenarioError(f"{name}: must be an array of three numbers [x, y, z]")
    if len(value) != 3:
        raise ScenarioError(f"{name}: must have 3 numbers in a 3D workspace, got {len(value)}")
    return tuple(read_number(v, f"{name}[{i}]") for i, v in enumerate(value))


def read_color(value: Any, name: str) -> str:
    """A "#rrggbb" colour (hex digits of either case), returned in lower case."""
    if not (isinstance(value, str) and len(value) == 7 and value[0] == "#"
            and all(c in "0123456789abcdefABCDEF" for c in value[1:])):
        got = repr(value) if isinstance(value, str) else kind_of(value)
        raise ScenarioError(f"{name}: must be a colour \"#rrggbb\", got {got}")
    return value.lower()
