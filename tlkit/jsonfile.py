"""Strict JSON, the one rule for every JSON file and document the project writes.

JSON has no ``NaN`` or ``Infinity`` (Python's ``json`` writes them unless told not to, and
strict readers refuse the file). Everything written as JSON goes through :func:`dumps`:
a number that is not finite becomes ``null`` ("no finite value"; a robustness of ``+inf``, an
empty median), numpy scalars and arrays become Python numbers and lists, tuples become lists,
dictionary keys that are not strings become their ``str``, and ``allow_nan=False`` guarantees
nothing else gets out.

Example:
    >>> dumps({"median": float("nan"), "ratio": float("inf"), "steps": [1, 2.5]})
    '{"median": null, "ratio": null, "steps": [1, 2.5]}'
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable"]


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
