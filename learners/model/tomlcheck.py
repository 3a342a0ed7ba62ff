"""Typed reads from a parsed TOML document, each error naming the dotted key at fault."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from tlkit.errors import ScenarioError

__all__ = ["Table", "check_keys", "integer", "number", "text", "choice", "flag"]

_MISSING = object()


class Table:
    """A TOML table with its dotted path (``grid``, ``agents[1]``) for error messages."""

    __slots__ = ("data", "prefix")

    def __init__(self, data: Mapping[str, Any], prefix: str) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"{prefix}: a table is expected, found {data!r}")
        self.data = data
        self.prefix = prefix

    def path(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def __getitem__(self, key: str) -> Any:
        if key not in self.data:
            raise ScenarioError(f"{self.path(key)}: missing")
        return self.data[key]

    def items(self) -> Iterator[tuple[str, Any]]:
        return iter(self.data.items())

    def table(self, key: str) -> Table:
        """The required sub-table ``key``."""
        value = self[key]
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{self.path(key)}: a table is expected, found {value!r}")
        return Table(value, self.path(key))

    def sub(self, key: str) -> Table:
        return self.table(key)

    def array_of_tables(self, key: str) -> list[Table]:
        value = self[key]
        if not (isinstance(value, list) and all(isinstance(v, Mapping) for v in value)):
            raise ScenarioError(f"{self.path(key)}: an array of tables ([[{key}]]) is expected, found {value!r}")
        return [Table(v, f"{self.path(key)}[{i}]") for i, v in enumerate(value)]


def check_keys(table: Table, allowed: Sequence[str], *, required: Sequence[str]) -> None:
    """Refuse unknown keys (a typo would otherwise be ignored silently) and missing required ones."""
    for key in table.data:
        if key not in allowed:
            raise ScenarioError(f"{table.path(key)}: unknown key (expected one of: {', '.join(allowed)})")
    for key in required:
        if key not in table.data:
            raise ScenarioError(f"{table.path(key)}: missing")


def integer(table: Table, key: str, *, default: Any = _MISSING, low: int | None = None) -> int:
    value = table.data.get(key, default)
    if value is _MISSING:
        raise ScenarioError(f"{table.path(key)}: missing")
    if not isinstance(value, int) or isinstance(value, bool):
        raise ScenarioError(f"{table.path(key)}: an integer is expected, found {value!r}")
    if low is not None and value < low:
        raise ScenarioError(f"{table.path(key)}: must be >= {low}, found {value}")
    return value


def number(table: Table, key: str, *, default: Any = _MISSING, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (an end excluded when ``*_open``)."""
    value = table.data.get(key, default)
    if value is _MISSING:
        raise ScenarioError(f"{table.path(key)}: missing")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{table.path(key)}: a finite number is expected, found {value!r}")
    too_low = low is not None and (value < low or (low_open and value == low))
    too_high = high is not None and (value > high or (high_open and value == high))
    if too_low or too_high:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        interval = f"{left}{'-inf' if low is None else low}, {'inf' if high is None else high}{right}"
        raise ScenarioError(f"{table.path(key)}: must be in {interval}, found {value}")
    return float(value)


def text(table: Table, key: str, *, default: Any = _MISSING) -> str:
    value = table.data.get(key, default)
    if value is _MISSING:
        raise ScenarioError(f"{table.path(key)}: missing")
    if not isinstance(value, str):
        raise ScenarioError(f"{table.path(key)}: a string is expected, found {value!r}")
    return value


def flag(table: Table, key: str, *, default: bool = False) -> bool:
    value = table.data.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{table.path(key)}: true or false is expected, found {value!r}")
    return value


def choice(table: Table, key: str, options: Sequence[str], *, default: str) -> str:
    value = text(table, key, default=default)
    if value not in options:
        raise ScenarioError(f"{table.path(key)}: must be one of {', '.join(options)}, found {value!r}")
    return value
