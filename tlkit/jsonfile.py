"""Strict JSON, the one rule for every JSON file and document the project writes.

JSON has no ``NaN`` or ``Infinity`` (Python's ``json`` writes them unless told not to, and
strict readers refuse the file). Everything written as JSON goes through :func:`dumps`:
a number that is not finite becomes ``null`` ("no finite value"; a robustness of ``+inf``, an
empty median), numpy scalars and arrays become Python numbers and lists, tuples become lists,
dictionary keys that are not strings become their ``str``, and ``allow_nan=False`` guarantees
nothing else gets out. Everything read as JSON from a user's file goes through :func:`loads`,
which refuses what Python's ``json`` lets through: ``NaN`` and ``Infinity``, numbers too large
for a float (``1e400``, which ``json`` reads as ``inf``), a key given twice in one object
(``json`` keeps the last), and nesting deeper than Python's stack allows (``json`` recurses,
so 100,000 nested lists end in a ``RecursionError``).

Example:
    >>> dumps({"median": float("nan"), "ratio": float("inf"), "steps": [1, 2.5]})
    '{"median": null, "ratio": null, "steps": [1, 2.5]}'
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np

from tlkit.errors import JSONError

__all__ = ["dumps", "jsonable", "loads", "JSONError"]

_BRACKETS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float as None, numpy scalars as Python's, tuples and arrays as lists."""
    if isinstance(value, str) or value is None:
        return value
    if isinstance(value, dict):
        return {k if isinstance(k, str) else str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return jsonable(float(value))
    return value


def dumps(value: Any, **options: Any) -> str:
    """``json.dumps(jsonable(value), allow_nan=False, **options)``: strict JSON text of ``value``."""
    return json.dumps(jsonable(value), allow_nan=False, **options)


def loads(text: str, *, finite: bool = True) -> Any:
    """The value of strict JSON ``text``.

    Args:
        finite: refuse ``NaN``, ``Infinity`` and numbers out of a float's range (the default). With False
            they are read as Python's ``json`` reads them (``nan``, ``inf``), for a reader that checks every
            number itself and names its place (a trace's signals, :mod:`tlkit.trace`); the other rules hold.

    Raises:
        JSONError: not JSON (with line and column), ``NaN``/``Infinity``, a number out of a
            float's range, a key twice in one object, or nesting too deep for Python's stack.
    """
    numbers: dict[str, Any] = {"parse_constant": _constant, "parse_float": _float} if finite else {}
    try:
        return json.loads(text, object_pairs_hook=_unique, **numbers)
    except json.JSONDecodeError as error:
        raise JSONError(f"not JSON: {error.msg} at line {error.lineno} column {error.colno}") from None
    except RecursionError:
        raise JSONError(f"not JSON that can be read: lists or objects nested {_depth(text):,} levels deep") from None


def _depth(text: str) -> int:
    """The deepest nesting of lists and objects in ``text`` (strings skipped)."""
    depth = deepest = 0
    for match in _BRACKETS.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest


def _constant(name: str) -> Any:
    raise JSONError(f"not strict JSON: {name} is not a number in JSON")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise JSONError(f"not strict JSON: the number {text[:40]} is out of a float's range")
    return value


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise JSONError(f"not strict JSON: the key {json.dumps(key, ensure_ascii=False)[:60]} is given twice in one object")
        out[key] = value
    return out
