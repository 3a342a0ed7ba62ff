"""The scheduling loop of a sweep: submit each cell's tasks, collect them, run lost ones again.

A cell of one task is trained and finished by one :func:`~learners.runs.sweep.tasks.finish_cell`.
A cell split into seed groups is trained by one :func:`~learners.runs.sweep.tasks.train_seeds` per
group, then finished from the parts. A task whose worker was lost (the backend says which
failures mean that) is submitted again, up to ``retries`` times; any other failure stops the
sweep and is raised. Ctrl-C ends every worker at once (``backend.stop()``) and is re-raised:
only cells already handed to ``on_done`` exist.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from learners.runs.sweep.cells import Cell
from learners.runs.sweep.tasks import CellOutput, finish_cell, train_seeds
from tlkit.errors import SweepError

__all__ = ["plan_tasks", "run_cells", "RETRIES"]

#: How many times one task may lose its worker before the sweep gives up.
RETRIES = 5


def plan_tasks(cells: Sequence[Cell], workers: int, seeds_per_task: int | None) -> dict[str, list[tuple[int, ...]]]:
    """Each cell's seed groups: ``seeds_per_task`` each, or enough groups to give every worker one.

    Example:
        >>> from learners.runs.sweep.cells import Cell
        >>> cell = Cell("c", "paper", "semi", (), '{"scenario": {"seeds": [0, 1, 2, 3, 4]}}')
        >>> plan_tasks([cell], 2, None), plan_tasks([cell], 2, 4)
        ({'c': [(0, 1, 2), (3, 4)]}, {'c': [(0, 1, 2, 3), (4,)]})
    """
    out = {}
    for cell in cells:
        seeds = cell.seeds
        size = seeds_per_task or math.ceil(len(seeds) / max(1, math.ceil(workers / max(1, len(cells)))))
        out[cell.id] = [tuple(seeds[i:i + size]) for i in range(0, len(seeds), size)]
    return out


@dataclass
class _Task:
    cell: Cell
    group: int | None  # the seed group trained, or None: finish the cell
    attempts: int = 0
    generation: int = 0


@dataclass
class _Loop:
    backend: Any
    groups: dict[str, list[tuple[int, ...]]]
    on_done: Callable[[Cell, CellOutput], None]
    retries: int
    pending: dict[cf.Future, _Task] = field(default_factory=dict)
    parts: dict[str, dict[int, Any]] = field(default_factory=dict)

    def submit(self, task: _Task) -> None:
        executor = self.backend.executor()
        task.generation = self.backend.generation
        if task.group is not None:
            seeds = self.groups[task.cell.id][task.group]
            future = executor.submit(train_seeds, task.cell, seeds)
        else:
            parts = self.parts.get(task.cell.id)
            future = executor.submit(finish_cell, task.cell, [parts[k] for k in sorted(parts)] if parts else None)
        self.pending[future] = task

    def start(self, cells: Sequence[Cell]) -> None:
        for cell in cells:
            if len(self.groups[cell.id]) == 1:
                self.submit(_Task(cell, None))
            else:
                self.parts[cell.id] = {}
                for group in range(len(self.groups[cell.id])):
                    self.submit(_Task(cell, group))

    def collect(self, future: cf.Future) -> None:
        task = self.pending.pop(future)
        error = future.exception()
        if error is not None:
            if not self.backend.lost(error):
                raise error
            self.retry(task, error)
        elif task.group is None:
            self.parts.pop(task.cell.id, None)
            self.on_done(task.cell, future.result())
        else:
            parts = self.parts[task.cell.id]
            parts[task.group] = future.result()
            if len(parts) == len(self.groups[task.cell.id]):
                self.submit(_Task(task.cell, None))

    def retry(self, task: _Task, error: BaseException) -> None:
        if task.attempts + 1 > self.retries:
            raise SweepError(f"cell {task.cell.id} ({task.cell.label}) lost its worker {task.attempts + 1} times; "
                             f"last: {type(error).__name__}: {error}")
        if task.generation == self.backend.generation:
            self.backend.renew()
        self.submit(_Task(task.cell, task.group, task.attempts + 1))

    def run(self) -> None:
        while self.pending:
            done, _ = cf.wait(list(self.pending), timeout=0.5, return_when=cf.FIRST_COMPLETED)
            for future in done:
                self.collect(future)


def run_cells(backend: Any, cells: Sequence[Cell], on_done: Callable[[Cell, CellOutput], None], *,
              seeds_per_task: int | None = None, retries: int = RETRIES) -> None:
    """Run every cell on ``backend``; ``on_done(cell, output)`` is called, in this thread, as each finishes.

    Raises:
        SweepError: a task lost its worker more than ``retries`` times.
        KeyboardInterrupt: Ctrl-C (every worker has been stopped).
    """
    loop = _Loop(backend, plan_tasks(cells, backend.workers, seeds_per_task), on_done, retries)
    try:
        loop.start(cells)
        loop.run()
    except BaseException:
        backend.stop()
        raise
