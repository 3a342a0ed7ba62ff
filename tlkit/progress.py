"""A dependency-free progress report on stderr: a bar on a terminal, a line every few seconds elsewhere.

On a terminal the bar redraws in place. When stderr is not a terminal (a pipe, a log file, CI) a
:class:`Progress` made with ``every`` writes one line every ``every`` seconds, so that a long run
piped into a file is not silent; a short run writes nothing. Such a line matches :data:`LINE`.
"""

from __future__ import annotations

import re
import sys
import time
from typing import TextIO

__all__ = ["Progress", "LINE", "EVERY"]

#: Seconds between two progress lines when stderr is not a terminal (for the commands that ask for them).
EVERY = 5.0
#: A progress line written when stderr is not a terminal: ``verify: 4,096/18,445 (22%), 5.0 s``.
LINE = re.compile(r"^[\w .-]+: [\d,]+/[\d,]+ \(\d+%\), [\d.]+ s$")


class Progress:
    """Report ``done / total`` of a long task.

    On a terminal, a bar. Elsewhere quiet by default (logs and CI stay clean), or with ``every``
    one line per ``every`` seconds of work (the first after ``every`` seconds).

    Example:
        >>> with Progress(3, "episodes") as bar:
        ...     for _ in range(3):
        ...         bar.advance()
    """

    def __init__(self, total: int, label: str, *, stream: TextIO | None = None, enabled: bool | None = None,
                 every: float | None = None):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.every = None if self.enabled else every
        self.done = 0
        self._start = time.perf_counter()
        self._last = 0.0
        self._line = self._start

    def advance(self, amount: int = 1) -> None:
        self.done = min(self.total, self.done + amount)
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.done == self.total):
            self._last = now
            self._draw(now)
        elif self.every is not None and now - self._line >= self.every:
            self._line = now
            self.stream.write(f"{self.label}: {self.done:,}/{self.total:,} ({100 * self.done // self.total}%), "
                              f"{now - self._start:.1f} s\n")
            self.stream.flush()

    def _draw(self, now: float) -> None:
        width = 30
        filled = int(width * self.done / self.total)
        elapsed = now - self._start
        self.stream.write(
            f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} {elapsed:5.1f}s"
        )
        self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
