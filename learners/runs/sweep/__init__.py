"""Studies: many training runs over scenarios, learners, grid settings and seeds, locally or on Dask.

A sweep file (:mod:`learners.runs.sweep.sweepfile`) expands into cells (:mod:`learners.runs.sweep.cells`),
each a normal run directory under ``DIR/runs/<cell-id>/``; the study's table and report
follow from their summaries (:mod:`learners.runs.sweep.results`, :mod:`learners.runs.sweep.report`).
``tlkit sweep`` is the command line.

Example:
    >>> from learners.runs.sweep import expand, parse_sweep
    >>> sweep = parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 2},
    ...                      "grid": {"learning.alpha": [0.1, 0.5]}})
    >>> [cell.label for cell in expand(sweep)]
    ['paper semi learning.alpha=0.1', 'paper semi learning.alpha=0.5']
"""

from __future__ import annotations

from learners.runs.sweep.backends import DaskBackend, LocalBackend
from learners.runs.sweep.cells import Cell, expand
from learners.runs.sweep.study import SweepOutcome, run_sweep
from learners.runs.sweep.sweepfile import Sweep, VerifySettings, load_sweep, parse_sweep

__all__ = ["Sweep", "VerifySettings", "load_sweep", "parse_sweep", "Cell", "expand", "run_sweep", "SweepOutcome",
           "LocalBackend", "DaskBackend"]
