"""The work a sweep sends to its workers: train some seeds of a cell; finish a cell into a run directory.

Both are plain module-level functions of picklable arguments, so a local process pool and a
Dask cluster run the same code. A worker needs no shared file system: the finished run
directory comes back as file contents, and the machine that runs ``tlkit sweep`` writes it.

Splitting a cell's seeds into tasks does not change its tables: each seed's run depends on its
seed only (:mod:`learners.qlearning.kernels`), so :func:`merge` of the parts equals training them together.
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learners.model.grid import GridGame
from learners.runs.sweep.cells import Cell
from learners.runs.sweep.sweepfile import VerifySettings
from learners.spec.product import Product
from tlkit import __version__, jsonfile
from tlkit.errors import ClusterError
from verify.report import write_report

__all__ = ["CellOutput", "train_seeds", "finish_cell", "merge", "check_version"]


@dataclasses.dataclass(frozen=True, slots=True)
class CellOutput:
    """A finished cell, as a worker sends it back.

    Attributes:
        cell_id: the cell's id.
        files: path inside the run directory (``/``-separated) -> contents.
        summary: the run's ``summary.json``.
        verify: the verification's ``report.json``, or None.
        worker: ``host:pid`` of the process that finished the cell.
        seconds: wall-clock time of the finishing task (training included when it trained).
    """

    cell_id: str
    files: dict[str, bytes]
    summary: dict[str, Any]
    verify: dict[str, Any] | None
    worker: str
    seconds: float


def check_version(cell: Cell) -> None:
    """Refuse a cell made by another tlkit version: its results would not be the same.

    Raises:
        ClusterError: the versions differ (this worker runs another tlkit).
    """
    wanted = cell.settings.get("tlkit")
    if wanted != __version__:
        raise ClusterError(f"cell {cell.id} is for tlkit {wanted}, but worker {socket.gethostname()}:{os.getpid()} "
                           f"runs tlkit {__version__}: install the same version on every worker")


def train_seeds(cell: Cell, seeds: Sequence[int]):
    """Train ``seeds`` of ``cell``; the :class:`~learners.TrainingResult` without its product (rebuilt on merge).

    A cell trains every episode, so its curves are whole, unless its scenario says ``[learning] stop =
    "converged"``: then each seed stops as ``tlkit train``'s do, once optimal (the optimum known,
    :func:`~learners.runs.rundir.known_optimum`) for the settled window."""
    from learners.runs.rundir import LEARNERS, known_optimum

    check_version(cell)
    learner = LEARNERS[cell.algo](GridGame(cell.build_scenario()))
    optimum = known_optimum(learner.product)[0] if learner.hyperparameters.stop == "converged" else None
    # the product is rebuilt on merge, so it is not shipped back from the worker
    return dataclasses.replace(learner.train(list(seeds), optimum=optimum, on_chunk=_cancellation()),
                               product=None)  # type: ignore[arg-type]


class TaskCancelled(Exception):
    """The sweep that sent this task has stopped (Ctrl-C, SIGTERM) and its scheduler cancelled the task."""


def _cancellation():
    """In a Dask task, a check between training chunks that ends the task once the scheduler has cancelled it:
    a worker cannot stop a running task itself, and the training would go on for nothing. None elsewhere (a
    local pool's processes are ended with the sweep)."""
    try:
        from distributed import get_worker
        from distributed.worker import thread_state

        worker, key = get_worker(), thread_state.key
    except (ImportError, ValueError, AttributeError):
        return None

    def check(done: int) -> None:
        task = worker.state.tasks.get(key)
        if task is None or task.state in ("cancelled", "forgotten"):
            raise TaskCancelled(f"task {key} was cancelled after {done} episodes")

    return check


def merge(parts: Sequence[Any], product) -> Any:
    """One :class:`~learners.TrainingResult` from results over disjoint seeds, in the order given.

    Every per-seed array (first axis: the part's seeds) and per-seed tuple (``stopped_after``, ``kept_after``)
    is concatenated; training seconds add up. A part whose seeds all stopped earlier than another's has its
    histories filled to the longest, as one training of all the seeds would have them.
    """
    length = max(p.episode_steps.shape[1] for p in parts)
    parts = [p.extended(length) for p in parts]  # a part whose seeds all stopped sooner, filled as the kernels do
    first = parts[0]
    changes: dict[str, Any] = {"product": product, "seeds": tuple(s for p in parts for s in p.seeds),
                               "seconds": float(sum(p.seconds for p in parts)),
                               "interrupted": any(p.interrupted for p in parts)}
    for field in dataclasses.fields(first):
        values = [getattr(p, field.name) for p in parts]
        if field.name in changes:
            continue
        if isinstance(values[0], tuple) and all(len(v) == len(p.seeds) for v, p in zip(values, parts, strict=True)):
            changes[field.name] = tuple(x for v in values for x in v)
            continue
        if not isinstance(values[0], np.ndarray):
            continue
        if all(v.ndim >= 1 and v.shape[0] == len(p.seeds) for v, p in zip(values, parts, strict=True)):
            changes[field.name] = np.concatenate(values, axis=0)
        elif not all(np.array_equal(v, values[0]) for v in values):
            raise ValueError(f"TrainingResult.{field.name}: neither per seed nor the same in every part")
    return dataclasses.replace(first, **changes)


def finish_cell(cell: Cell, parts: Sequence[Any] | None = None) -> CellOutput:
    """Train the cell (or merge its trained ``parts``), write its run directory, verify it if asked.

    The directory is written in a private temporary folder and returned as file contents.
    """
    from learners.runs.rundir import write_run

    check_version(cell)
    began = time.perf_counter()
    if parts is None:
        parts = [train_seeds(cell, cell.seeds)]
    result = merge(parts, Product(GridGame(cell.build_scenario())))
    with tempfile.TemporaryDirectory(prefix=f"tlkit-cell-{cell.id}-") as temp:
        folder = Path(temp)
        summary = write_run(result, folder)
        settings = cell.settings.get("verify")
        report = _verify(folder, settings) if settings else None
        files = {path.relative_to(folder).as_posix(): path.read_bytes()
                 for path in sorted(folder.rglob("*")) if path.is_file()}
    return CellOutput(cell.id, files, summary, report, f"{socket.gethostname()}:{os.getpid()}",
                      time.perf_counter() - began)


def _verify(folder: Path, settings: dict[str, Any]) -> dict[str, Any]:
    """Verify the fresh run directory as ``tlkit verify RUNDIR [options] -o RUNDIR/verify`` does; its report as a dict."""
    from verify.runs import verify_run

    chosen = VerifySettings(**settings)
    report = verify_run(folder, settings=chosen.settings(), seed=chosen.seed)
    write_report(report, folder / "verify", report.model)
    return json.loads(jsonfile.dumps(report.to_dict()))
