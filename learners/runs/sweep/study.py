"""A study end to end: expand the sweep into cells, skip the complete ones, run the rest, tabulate.

``DIR`` receives ``runs/<cell-id>/`` (a normal run directory per cell, plus ``cell.json`` and,
when verified, ``verify/``), ``sweep.json`` (the sweep as understood), ``results.csv`` and
``results.json`` (rewritten as each cell completes, so they always describe complete cells
only) and ``report.md`` with its figures under ``figures/``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from learners.model.grid import GridGame
from learners.runs.sweep import results as tables
from learners.runs.sweep.cells import Cell, expand
from learners.runs.sweep.report import write_report
from learners.runs.sweep.schedule import run_cells
from learners.runs.sweep.store import Store
from learners.runs.sweep.sweepfile import Sweep
from learners.runs.sweep.tasks import CellOutput
from tlkit import jsonfile
from tlkit.errors import BudgetExceededError, SweepError
from tlkit.files import atomic_write

__all__ = ["run_sweep", "SweepOutcome", "check_budgets"]


@dataclass(frozen=True, slots=True)
class SweepOutcome:
    """What a sweep did.

    Attributes:
        cells: every cell of the sweep, in order.
        complete: ids of the cells whose results exist now.
        skipped: ids of the cells found complete at the start (not run again).
        interrupted: stopped by Ctrl-C.
        seconds: wall-clock time.
        folder: the output folder.
    """

    cells: tuple[Cell, ...]
    complete: tuple[str, ...]
    skipped: tuple[str, ...]
    interrupted: bool
    seconds: float
    folder: Path


def check_budgets(cells: list[Cell], seeds_per_task: int | None) -> None:
    """Refuse, before anything runs, a cell whose tables would exceed its memory budget.

    The tables of one task are what one worker allocates (all the cell's seeds when not split).
    """
    from learners.runs.rundir import LEARNERS

    for cell in cells:
        n = min(len(cell.seeds), seeds_per_task or len(cell.seeds))
        try:
            LEARNERS[cell.algo](GridGame(cell.build_scenario())).check_budget(n)
        except BudgetExceededError as error:
            raise BudgetExceededError(f"cell {cell.id} ({cell.label}): {error}") from None


def _unique(cells: list[Cell]) -> list[Cell]:
    seen: dict[str, Cell] = {}
    for cell in cells:
        seen.setdefault(cell.id, cell)
    return list(seen.values())


class _Recorder:
    """Keeps ``results.csv`` / ``results.json`` in step with the complete cells."""

    def __init__(self, sweep: Sweep, cells: list[Cell], store: Store) -> None:
        self.sweep, self.cells, self.store = sweep, cells, store
        self.summaries: dict[str, dict[str, Any]] = {}
        self.reports: dict[str, dict[str, Any] | None] = {}
        self.ratio_cache: dict[tuple[str, str], list[dict[str, Any]]] = {}

    def add(self, cell: Cell, summary: dict[str, Any], report: dict[str, Any] | None) -> None:
        self.summaries[cell.id], self.reports[cell.id] = summary, report

    def rows(self) -> list[dict[str, Any]]:
        return [tables.cell_row(c, self.summaries[c.id], self.reports[c.id]) for c in self.cells
                if c.id in self.summaries]

    def write(self, *, final: bool = True) -> list[dict[str, Any]]:
        """Rewrite the results files; with ``final`` False (a cell just completed) the pooled figures are
        estimates without bootstrap intervals, which the final write adds."""
        rows = self.rows()
        ratios = tables.ratios(self.cells, self.summaries, self.sweep.algos, cache=self.ratio_cache)
        folder = self.store.folder
        atomic_write(folder / "results.csv", tables.write_csv(rows))
        across = tables.pooled(self.cells, self.summaries, self.sweep.algos, intervals=final)
        document = tables.results_document(self.sweep.source, self.cells, rows, self.summaries, ratios,
                                           self.sweep.grid_keys, len(self.cells), across)
        atomic_write(folder / "results.json", jsonfile.dumps(document, indent=1) + "\n")
        return ratios


def _describe(sweep: Sweep, cells: list[Cell]) -> dict[str, Any]:
    return {"search": sweep.search.to_dict() if sweep.search else None, "format": "tlkit-sweep", "version": 1, "source": sweep.source, "scenarios": list(sweep.scenarios),
            "algos": list(sweep.algos), "seeds": list(sweep.seeds) if sweep.seeds is not None else None,
            "episodes": sweep.episodes, "seeds_per_task": sweep.seeds_per_task,
            "verify": sweep.verify.to_dict() if sweep.verify else None,
            "grid": {k: list(v) for k, v in sweep.grid},
            "cells": [{"id": c.id, "label": c.label, "scenario": c.scenario, "algo": c.algo,
                       "changes": dict(c.changes)} for c in cells]}


def run_sweep(sweep: Sweep, folder: str | Path, *, backend: Callable[[], Any], progress: Any = None,
              ) -> SweepOutcome:
    """Run every incomplete cell of ``sweep`` on ``backend`` and write the study into ``folder``.

    Args:
        sweep: the validated sweep.
        folder: the output folder (created).
        backend: a callable making the backend (:mod:`learners.runs.sweep.backends`); called only
            when some cell is left to run, before anything is written.
        progress: a callable ``(total) -> CellProgress``-like object, or None for no report.

    The results files and the report are written whatever happens, for the complete cells.

    Raises:
        SweepError: a grid value the scenario refuses, or a task that keeps losing its worker.
        BudgetExceededError: a cell's tables exceed its memory budget (nothing has run).
        KeyboardInterrupt: never: Ctrl-C returns an outcome with ``interrupted`` set.
    """
    began = time.perf_counter()
    if sweep.search is not None:
        return _run_search(sweep, Path(folder), backend=backend, progress=progress, began=began)
    cells = _unique(expand(sweep))
    if not cells:
        raise SweepError(f"{sweep.source}: the sweep has no cell")
    check_budgets(cells, sweep.seeds_per_task)  # before anything is written
    store = Store(folder)
    skipped = [c for c in cells if store.complete(c)]
    todo = [c for c in cells if c.id not in {s.id for s in skipped}]
    # connect (or start the pool) before writing anything: an unreachable cluster leaves no folder behind
    runner = backend() if todo else None
    try:
        store.open()
    except BaseException:
        if runner is not None:
            runner.close()
        raise
    atomic_write(store.folder / "sweep.json", jsonfile.dumps(_describe(sweep, cells), indent=1) + "\n")
    recorder = _Recorder(sweep, cells, store)
    for cell in skipped:
        recorder.add(cell, *store.load(cell))
    bar = progress(len(todo)) if progress is not None and todo else None

    def done(cell: Cell, output: CellOutput) -> None:
        store.commit(cell, output)
        recorder.add(cell, output.summary, output.verify)
        recorder.write(final=False)
        if bar is not None:
            bar.cell(cell.label, cell.id, output.summary, output.seconds, output.worker)

    interrupted = False
    try:
        if runner is not None:
            run_cells(runner, todo, done, seeds_per_task=sweep.seeds_per_task)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if runner is not None and not interrupted:
            runner.close()
        ratios = recorder.write()
        write_report(store.folder, sweep, cells, recorder.rows(), ratios, recorder.summaries)
    return SweepOutcome(tuple(cells), tuple(recorder.summaries), tuple(c.id for c in skipped), interrupted,
                        time.perf_counter() - began, store.folder)


def _as_grid(sweep: Sweep, cells: list[Cell]) -> Sweep:
    """The search as the grid of the settings its trials tried, for the tables and the report."""
    assert sweep.search is not None
    tried: dict[str, list[Any]] = {p.key: [] for p in sweep.search.space}
    for cell in cells:
        for key, value in cell.changes:
            if value not in tried[key]:
                tried[key].append(value)
    return replace(sweep, grid=tuple((key, tuple(values)) for key, values in tried.items()), search=None)


def _run_search(sweep: Sweep, folder: Path, *, backend: Callable[[], Any], progress: Any, began: float,
                ) -> SweepOutcome:
    """A ``[search]`` study (:mod:`learners.runs.sweep.search`): trials until ``search.trials`` are finished."""
    from learners.runs.sweep import search as searching

    assert sweep.search is not None
    searching.check_space(sweep)  # a range end or choice the scenario refuses, before anything is written
    store = Store(folder)
    study_exists = (folder / searching.STUDY_FILE).is_file()
    runner = backend()
    try:
        store.open()
        study = searching.open_study(sweep, folder)
    except BaseException:
        runner.close()
        if not study_exists:
            (folder / searching.STUDY_FILE).unlink(missing_ok=True)
        raise
    cells = searching.all_trial_cells(sweep, study)
    recorder = _Recorder(_as_grid(sweep, cells), cells, store)
    skipped = [c for c in cells if store.complete(c)]
    for cell in skipped:
        recorder.add(cell, *store.load(cell))
    bar = progress(max(0, sweep.search.trials - len(searching.finished_trials(study))) * len(sweep.scenarios)
                   * len(sweep.algos)) if progress is not None else None

    def done(cell: Cell, output: CellOutput) -> None:
        store.commit(cell, output)
        recorder.add(cell, output.summary, output.verify)
        recorder.sweep = _as_grid(sweep, cells)
        recorder.write(final=False)
        if bar is not None:
            bar.cell(cell.label, cell.id, output.summary, output.seconds, output.worker)

    interrupted = False
    try:
        state = searching.run_search(sweep, folder, study=study, runner=runner, store=store, on_done=done,
                                     summaries=recorder.summaries, workers=runner.workers, cells=cells)
        interrupted = state.interrupted
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if not interrupted:
            runner.close()
        view = _as_grid(sweep, cells)
        recorder.sweep = view
        atomic_write(store.folder / "sweep.json", jsonfile.dumps(_describe(sweep, cells), indent=1) + "\n")
        ratios = recorder.write()
        write_report(store.folder, view, cells, recorder.rows(), ratios, recorder.summaries)
        searching.write_search(store.folder, sweep, study, cells, recorder.summaries)
    return SweepOutcome(tuple(cells), tuple(recorder.summaries), tuple(c.id for c in skipped), interrupted,
                        time.perf_counter() - began, store.folder)
