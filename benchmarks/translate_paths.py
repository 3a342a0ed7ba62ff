"""Benchmark: the compositional and the monolithic translation side by side, on formulas
over many propositions.

Prints a Markdown table (not a timed test). For each formula: the minimal DFA's states and
propositions, the median wall-clock time of ``automata.translate`` with
``method="monolithic"`` (one Spot call), ``method="compositional"`` (one Spot call per group
of conjuncts sharing propositions, then a product) and ``method="auto"``, and of Spot's
monolithic pipeline alone (``from_ltlf``, ``translate(Buchi, SBAcc, Deterministic)``,
``to_finite``), which is the floor for tlkit's monolithic path. Every path must give the
identical FSA; the script stops with an error if two differ.

The formulas are in the style of the SYNTCOMP LTLf track (request/grant, sequencing,
until-chains and next-step obligations over 12 to 20 propositions), written out here since
the benchmark set is not downloaded; ``F a1 & ... & F a12`` is the case the compositional
path exists for.

Usage:
    python benchmarks/translate_paths.py [--repeats 3] [--spot-cap 120]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # a clone runs as is

from benchmarks.timing import median_time, spot_worker  # noqa: E402

FORMULAS = [
    "G((r1 | r2 | r3) -> X(g1 U (g2 & F g3))) & (!a1 U (a2 & g1)) & F(c1 & X(c2 & g1)) & G(d1 -> F(d2 & g1))"
    " & G(e1 -> X(e2 | g2)) & G(!(h1 & h2 & g2))",
    "F(a1 & a2 & a3 & a4) & G(b1 -> X(b2 | b3 | b4 | b5)) & (c1 U (c2 | c3 | c4)) & G(d1 | d2 | d3 | !d4)"
    " & F(e1 & X e2)",
    "G(r1 -> F(g1 & g2 & g3)) & G(r2 -> X(h1 | h2 | h3 | h4)) & (w1 U (w2 & w3 & w4 & w5))"
    " & F(x1 & X(x2 & X x3)) & G(y1 -> X y2)",
    "(!g U (a1 & a2 & a3 & a4 & a5 & a6 & a7 & a8)) & F(g & X(b1 | b2 | b3 | b4 | b5 | b6 | b7 | b8))"
    " & G(c -> X !c)",
    "F(p1 & X(p2 U p3)) & (q1 U (q2 & X q3)) & G(s1 -> X s2) & F(t1 & F(t2 & F t3)) & G(u1 | u2) & F u3",
    " & ".join(f"F a{i}" for i in range(1, 13)),
]


def spot_monolithic(text: str, repeats: int, cap: float) -> float | None:
    command = [sys.executable, __file__, "--spot-worker", text, "--repeats", str(repeats)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=cap, check=True)
    except subprocess.TimeoutExpired:
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])["seconds"]


def _time(seconds: float | None, cap: float) -> str:
    if seconds is None:
        return f"> {cap:g} s"
    return f"{seconds * 1e3:,.0f} ms" if seconds < 1 else f"{seconds:,.2f} s"


def table(formulas: list[str], repeats: int, cap: float) -> list[str]:
    import automata
    from tlkit import parse, to_spot

    automata.translate("F a")  # imports and Spot's start-up are not part of any row
    rows = [
        "| formula | states | props | monolithic | compositional | auto | Spot alone |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for text in formulas:
        times, results = [], []
        for method in ("monolithic", "compositional", "auto"):
            seconds, fsa = median_time(lambda m=method, t=text: automata.translate(t, method=m), repeats, budget=30.0)
            times.append(seconds)
            results.append(fsa)
        if any(fsa != results[0] for fsa in results):
            raise AssertionError(f"{text}: the paths give different automata")
        spot_seconds = spot_monolithic(to_spot(parse(text)).text, repeats, cap)
        shown = text if len(text) <= 60 else text[:57] + "..."
        rows.append(
            f"| `{shown}` | {results[0].n_states:,} | {len(results[0].propositions)} | "
            + " | ".join(_time(t, cap) for t in times) + f" | {_time(spot_seconds, cap)} |"
        )
        print(rows[-1], file=sys.stderr, flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--spot-cap", type=float, default=120.0, help="seconds for one Spot monolithic run")
    parser.add_argument("--spot-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.spot_worker is not None:
        spot_worker(args.spot_worker, args.repeats, budget=30.0)
        return 0
    print(f"Python {sys.version.split()[0]}; medians of up to {args.repeats} runs\n")
    print("\n".join(table(FORMULAS, args.repeats, args.spot_cap)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
