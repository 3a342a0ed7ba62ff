"""Run a study: every (scenario, learner, grid combination) of a sweep file, trained and tabulated.

SWEEP.toml names the scenarios, learners, seeds and a [grid] of scenario settings; each
cell becomes a run directory DIR/runs/<cell-id>/ (id: a hash of its settings), and DIR gets
results.csv, results.json and report.md with figures. Re-running the same command skips
complete cells; a changed setting makes a new cell. Ctrl-C stops at once and keeps only
complete cells (exit 130; SIGTERM likewise, exit 143); run the command again to continue.

With a [search] table in place of [grid], Optuna's TPE sampler picks the settings of each
trial and the median pruner stops trials that fall behind (pip install 'tlkit[optuna]'); the
study is stored in DIR/search.db, so the same command continues it, and DIR gets search.md,
search.csv and search.json beside the cells' tables. A scenario entry that is a folder stands
for every *.toml scenario in it (a set of layouts, e.g. learners/layouts/train).

Without --cluster the cells run on local processes (--workers, default: the cores). With
--cluster ADDRESS they run on an existing Dask scheduler (pip install 'tlkit[dask]'), whose
workers must run the same tlkit version; a lost worker's cells run again elsewhere.

Example:
  tlkit sweep learners/studies/ablation.toml -o study
  tlkit sweep my-sweep.toml -o study --cluster tcp://10.0.0.5:8786 --verify
"""

from __future__ import annotations

import argparse
import sys

from tlkit.commands.arguments import output_path, positive_int

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", metavar="SWEEP.toml", help="the sweep file")
    parser.add_argument("-o", "--output", required=True, type=output_path, metavar="DIR", help="output folder of the study")
    parser.add_argument("--cluster", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786 (default: local)")
    parser.add_argument("--workers", type=positive_int, metavar="N",
                        help="local worker processes (default: the number of cores)")
    parser.add_argument("--verify", action="store_true",
                        help="verify each cell (with the file's sweep.verify settings, else tlkit verify's defaults)")


def run(args: argparse.Namespace) -> int:
    from learners.runs.sweep.backends import DaskBackend, LocalBackend, check_address
    from learners.runs.sweep.console import CellProgress
    from learners.runs.sweep.study import run_sweep
    from learners.runs.sweep.sweepfile import VerifySettings, load_sweep
    from tlkit.errors import SweepError
    from tlkit.interrupts import stopped_by

    if args.cluster and args.workers:
        raise SweepError("--workers is for local processes; a cluster's workers are its own (drop --workers)")
    if args.cluster:
        check_address(args.cluster)  # at once: a malformed address is not worth a connect timeout
    sweep = load_sweep(args.sweep)
    if args.verify and sweep.verify is None:
        sweep = sweep.with_verify(VerifySettings())

    def backend():
        return DaskBackend(args.cluster) if args.cluster else LocalBackend(args.workers)

    outcome = run_sweep(sweep, args.output, backend=backend, progress=CellProgress)
    ran = len(outcome.complete) - len(outcome.skipped)
    where = f"on {args.cluster}" if args.cluster else "locally"
    print(f"{len(outcome.complete)}/{len(outcome.cells)} cells complete ({len(outcome.skipped)} already there, "
          f"{ran} run {where}) in {outcome.seconds:.1f} s")
    print(f"wrote {args.output}/: results.csv results.json report.md figures/ runs/")
    if outcome.interrupted:
        print(f"tlkit sweep: {stopped_by()}; run the same command to continue", file=sys.stderr)
        return 130
    return 0
