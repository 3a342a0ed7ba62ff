"""Robustness degree of a TLTL formula on a trace file.

The trace is CSV (header = signal names, one row per step), JSON
({"signal": [values], ...}; nested lists for a batch) or NPZ (one array per signal).

Example:
  tlkit robustness 'F(x >= 2) & G(y <= 1)' --trace run.csv
  tlkit robustness '!b U a' --trace run.json --every-step --json
  tlkit robustness --trace run.csv -- '-x <= 3'    (a formula starting with '-')
"""

from __future__ import annotations

import argparse

from tlkit import jsonfile
from tlkit.commands.arguments import positive_float


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("formula", metavar="FORMULA", help="the formula, e.g. 'F a & G(x <= 2)'")
    parser.add_argument("--trace", required=True, metavar="FILE", help="trace file (.csv, .json or .npz)")
    parser.add_argument("--every-step", action="store_true", help="print the robustness at every step")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--rho-max", type=positive_float, default=None, metavar="R", help="robustness of true (default 1e9)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from tlkit.parser import parse
    from tlkit.printer import to_text
    from tlkit.semantics import DEFAULT_RHO_MAX, robustness, satisfies
    from tlkit.trace import load_trace

    formula = parse(args.formula)
    trace = load_trace(args.trace)
    rho_max = DEFAULT_RHO_MAX if args.rho_max is None else args.rho_max  # checked by its type
    rho = np.asarray(robustness(formula, trace, every_step=args.every_step, rho_max=rho_max)) + 0.0  # no "-0"
    holds = np.asarray(satisfies(formula, trace, every_step=args.every_step))
    if args.json:
        print(jsonfile.dumps({
            "formula": to_text(formula),
            "robustness": rho.tolist(),
            "satisfied": holds.tolist(),
            "rho_max": rho_max,
        }))  # semantics refuses overflowing predicates, so every value is finite
    elif rho.ndim == 0:
        print(f"{float(rho):.6g}  ({'satisfied' if holds else 'violated'})")
    else:
        print(" ".join(f"{value:.6g}" for value in rho.ravel()) if rho.ndim == 1 else "\n".join(
            " ".join(f"{value:.6g}" for value in row) for row in rho
        ))
    return 0
