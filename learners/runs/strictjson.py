"""Strict JSON for the files learners writes: a number that is not finite is written as ``null``.

JSON has no ``NaN`` or ``Infinity`` (Python's ``json`` writes them unless told not to, and
strict readers refuse the file). Every JSON file of a run directory and of a sweep goes through
:func:`dumps`: non-finite floats become ``null`` ("no finite value"), numpy scalars and arrays
become Python numbers and lists, and ``allow_nan=False`` guarantees nothing else gets out.

Example:
    >>> dumps({"median": float("nan"), "ratio": float("inf"), "steps": [1, 2.5]})
    '{"median": null, "ratio": null, "steps": [1, 2.5]}'
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["dumps", "finite_or_null"]


def finite_or_null(value: Any) -> Any:
    """``value`` with every non-finite float as None, numpy scalars as Python's, tuples and arrays as lists."""
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_null(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_or_null(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def dumps(value: Any, **options: Any) -> str:
    """``json.dumps(finite_or_null(value), allow_nan=False, **options)``."""
    return json.dumps(finite_or_null(value), allow_nan=False, **options)
