"""Byte sizes: reading a memory budget (``"1.5 GiB"``) and writing one (``1.5 GiB``).

One rule for every reader of a size: the ``--memory-budget`` option of ``tlkit train`` and the
``learning.memory_budget`` key of a scenario file both call :func:`parse_bytes`, and every
budget message writes its sizes with :func:`format_bytes`. Standard library only, so
``tlkit --help`` stays fast.
"""

from __future__ import annotations

import math
import re

__all__ = ["UNITS", "MAX_BYTES", "parse_bytes", "format_bytes"]

#: Unit (lower case) -> bytes: decimal (kB, MB, GB, TB) and binary (KiB, MiB, GiB, TiB); no unit is bytes.
UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
         "kib": 1 << 10, "mib": 1 << 20, "gib": 1 << 30, "tib": 1 << 40}
#: The largest size read: 1 PiB, far past any machine, well inside int64.
MAX_BYTES = 1 << 50
_SIZE = re.compile(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*")
_EXPECTED = "a size in bytes such as 4096, 512MB or 2GiB"


def parse_bytes(value: int | str) -> int:
    """A whole number of bytes from an integer or a text such as ``4096``, ``512MB``, ``1.5 GiB``.

    Raises:
        ValueError: not a size (``expected a size in bytes such as ..., found '2 parsecs'``), or
            one outside 1 byte .. 1 PiB; the message says what was expected and what was found.

    Example:
        >>> parse_bytes("1.5 GiB"), parse_bytes(4096), parse_bytes("512MB")
        (1610612736, 4096, 512000000)
    """
    if isinstance(value, int) and not isinstance(value, bool):
        size: float = value
    elif isinstance(value, str) and (match := _SIZE.fullmatch(value)) and match.group(2).lower() in UNITS:
        size = float(match.group(1)) * UNITS[match.group(2).lower()]
    else:
        raise ValueError(f"expected {_EXPECTED}, found {value!r}")
    if not (math.isfinite(size) and 1 <= size <= MAX_BYTES):
        raise ValueError(f"expected {_EXPECTED}, from 1 byte to 1 PiB, found {value!r}")
    return int(size)


def format_bytes(n: int) -> str:
    """``1610612736`` -> ``1.5 GiB``; beyond PiB, scientific notation (``3.4e+23 bytes``).

    Example:
        >>> format_bytes(1610612736), format_bytes(512), format_bytes(10**24)
        ('1.5 GiB', '512 bytes', '1e+24 bytes')
    """
    value = float(n)
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024:
            return f"{value:.0f} {unit}" if unit == "bytes" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{float(n):.2g} bytes"
