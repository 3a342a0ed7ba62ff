"""What a sweep shows while it runs: a bar with the ETA on a terminal, one line per cell otherwise."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from tlkit.progress import Progress

__all__ = ["CellProgress", "cell_line"]


class _Bar(Progress):
    """:class:`tlkit.progress.Progress` with the running estimate of the time left."""

    def _draw(self, now: float) -> None:
        width = 30
        filled = int(width * self.done / self.total)
        elapsed = now - self._start
        eta = f"ETA {elapsed / self.done * (self.total - self.done):5.0f}s" if self.done else "ETA     ?"
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} cells "
                          f"{elapsed:5.0f}s {eta}")
        self.stream.flush()


def cell_line(index: int, total: int, label: str, cell_id: str, summary: dict[str, Any], seconds: float,
              worker: str) -> str:
    """``[2/8] paper semi reward.mode=sparse (3f2a...): 2/2 optimal, 2/2 satisfied, 1.4 s on host:123``."""
    greedy = summary.get("greedy_makespan") or []
    optimal = summary.get("optimal_makespan")
    n = len(summary.get("seeds", greedy))
    satisfied = sum(g is not None for g in greedy)
    best = f"{sum(g == optimal for g in greedy)}/{n} optimal, " if optimal is not None else ""
    return f"[{index}/{total}] {label} ({cell_id}): {best}{satisfied}/{n} satisfied, {seconds:.1f} s on {worker}"


class CellProgress:
    """Reports cells as they finish: a bar on a terminal (stderr), else a line per cell (stdout)."""

    def __init__(self, total: int, *, stream: TextIO | None = None, lines: TextIO | None = None,
                 bar: bool | None = None) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.lines = lines if lines is not None else sys.stdout
        self.use_bar = self.stream.isatty() if bar is None else bar
        self.done = 0
        self._bar = _Bar(total, "sweep", stream=self.stream, enabled=True) if self.use_bar and total else None
        self._began = time.perf_counter()
        if self._bar is not None:
            self._bar._draw(time.perf_counter())

    def cell(self, label: str, cell_id: str, summary: dict[str, Any], seconds: float, worker: str) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.advance()
        else:
            print(cell_line(self.done, self.total, label, cell_id, summary, seconds, worker), file=self.lines,
                  flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None
