"""Argument types shared by the subcommands: every numeric option is range-checked here.

Each type is an argparse ``type=`` callable: it turns the text into a number or raises
:class:`argparse.ArgumentTypeError`, which argparse reports as one line naming the option
(``tlkit compile: error: argument --timeout: expected a number of seconds > 0, found 'nan'``)
with exit code 2, before any work starts. NaN and infinities are refused wherever a finite
number is meant; integers have a maximum, so a huge value never reaches numpy as an
overflow. Checks that involve two options (``--alpha`` with ``--beta``) stay with the
command that has both. Standard library only, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from tlkit.units import parse_bytes

__all__ = [
    "MAX_COUNT",
    "IntRange",
    "FloatRange",
    "positive_int",
    "non_negative_int",
    "positive_float",
    "seconds",
    "probability",
    "half_width",
    "byte_size",
    "output_path",
    "setting",
]

#: The largest count any option takes by default: past it, int64 arithmetic on it (episodes
#: times steps, seeds times tables) could overflow.
MAX_COUNT = 10**12


def _fail(expected: str, text: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"expected {expected}, found {text!r}")


@dataclass(frozen=True)
class IntRange:
    """A whole number in ``[low, high]``; ``what`` names it in messages ("a positive integer")."""

    low: int
    high: int
    what: str

    def __call__(self, text: str) -> int:
        try:
            value = int(text.strip().replace("_", ""), 10)
        except ValueError:
            raise _fail(self.what, text) from None
        if value < self.low:
            raise _fail(self.what, text)
        if value > self.high:
            raise _fail(f"{self.what} of at most {self.high:,}", text)
        return value


@dataclass(frozen=True)
class FloatRange:
    """A finite number between ``low`` and ``high`` (``open`` bounds excluded)."""

    low: float
    high: float
    what: str
    open_low: bool = True
    open_high: bool = False

    def __call__(self, text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise _fail(self.what, text) from None
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        if not (math.isfinite(value) and above and below):
            raise _fail(f"{self.what} {self.interval()}", text)
        return value

    def interval(self) -> str:
        low = f"{'>' if self.open_low else '>='} {self.low:g}"
        if math.isinf(self.high):
            return low
        if self.open_low and self.open_high:
            return f"strictly between {self.low:g} and {self.high:g}"
        return f"{low} and {'below' if self.open_high else 'at most'} {self.high:g}"


#: A count: episodes, seeds, states, steps.
positive_int = IntRange(1, MAX_COUNT, "a positive integer")
#: A seed or an index.
non_negative_int = IntRange(0, 2**63 - 1, "a non-negative integer")
#: A finite number > 0 (a scale such as rho_max).
positive_float = FloatRange(0.0, math.inf, "a finite number")
#: A time limit: more than nothing, at most a week (Python's timers refuse far larger values).
seconds = FloatRange(0.0, 7 * 24 * 3600.0, "a number of seconds")
#: A probability strictly between 0 and 1 (confidence, error bounds, thresholds).
probability = FloatRange(0.0, 1.0, "a probability", open_high=True)
#: The half-width of an interval of probabilities around a threshold.
half_width = FloatRange(0.0, 0.5, "a half-width", open_high=True)


def byte_size(text: str) -> int:
    """A number of bytes: ``4096``, ``512MB``, ``1.5 GiB``, 1 byte to 1 PiB (:func:`tlkit.units.parse_bytes`)."""
    try:
        return parse_bytes(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def output_path(text: str) -> str:
    """An output path (``-o``): any text but the empty one, which an unset shell variable gives
    (``-o "$OUT"``) and which would otherwise mean the current folder, or no output at all."""
    if not text:
        raise argparse.ArgumentTypeError("expected a path, found '' (an empty value: is a shell variable unset?)")
    return text


def setting(text: str) -> tuple[str, object]:
    """A scenario setting to change (``--set KEY=VALUE``): a dotted key of the scenario file and a TOML value,
    ``learning.semi.alpha=0.2``, ``reward.mode="sparse"``, ``'learning.epsilon={start=0.5, decay_episodes=200}'``.

    Example:
        >>> setting('learning.semi.alpha=0.2')
        ('learning.semi.alpha', 0.2)
        >>> setting('reward.mode="sparse"')
        ('reward.mode', 'sparse')
    """
    import tomllib

    key, equals, value = text.partition("=")
    key = key.strip()
    parts = key.split(".")
    if not equals or not all(part.strip() and part == part.strip() for part in parts):
        raise _fail("KEY=VALUE, a dotted key of the scenario file (learning.semi.alpha=0.2)", text)
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError as error:
        reason = str(error).split(" (at ")[0]  # its position counts from "v = ", not from the value
        raise argparse.ArgumentTypeError(f"expected a TOML value after {key}= (a string in quotes: "
                                         f"reward.mode=\"sparse\"), found {value!r} ({reason.lower()})") from None
