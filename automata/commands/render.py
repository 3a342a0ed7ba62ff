"""Draw an FSA file as a figure (SVG, PNG or PDF, from the output's suffix) through Graphviz.

Up to 64 states the figure has the paper's look with guard labels; larger automata are
drawn without labels (Graphviz cannot route that many), and a note says so. Graphviz runs
under a time limit (--timeout).

Example:
  tlkit render out/fsa.json -o fig4.pdf
  tlkit render out/fsa.json -o big.svg --labels never
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from tlkit.commands.arguments import output_path, positive_int, seconds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fsa", type=Path, metavar="FSA.json", help="an FSA file written by 'tlkit compile'")
    parser.add_argument("-o", "--output", required=True, type=output_path, metavar="FIGURE", help="FIGURE.svg, .png or .pdf")
    parser.add_argument(
        "--labels", choices=("auto", "always", "never"), default="auto",
        help="edge labels: auto draws them up to 64 states (default auto)",
    )
    parser.add_argument("--timeout", type=seconds, default=60.0, metavar="S", help="seconds Graphviz may take")
    parser.add_argument(
        "--max-states", type=positive_int, default=1_000_000, metavar="N",
        help="refuse FSA files with more states (default 1,000,000)",
    )


def run(args: argparse.Namespace) -> int:
    from automata.figures import RenderWarning, figure_format, render
    from automata.json_format import load

    output = Path(args.output)
    figure_format(output)  # a bad suffix fails before any work
    fsa = load(args.fsa, max_states=args.max_states)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RenderWarning)
        drawn = render(fsa, output, labels=args.labels, timeout=args.timeout)
    print(f"wrote {drawn.path} ({fsa.n_states:,} states, {fsa.n_edges:,} edges)")
    if drawn.note:
        print(f"tlkit render: note: {drawn.note}", file=sys.stderr)
    return 0
