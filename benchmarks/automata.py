"""Benchmark: formula -> minimal DFA with tlkit, Spot's monolithic pipeline and ltlf2dfa + MONA.

Prints two Markdown tables (not a timed test):

1. ``F a1 & ... & F ak`` for k = 1..13 and the paper's formulas: state counts and median
   wall-clock times of ``automata.translate`` (end to end: parse, Spot, product,
   canonical numbering), of Spot's monolithic pipeline alone (``from_ltlf``,
   ``translate(Buchi, SBAcc, Deterministic)``, ``to_finite``; run in a subprocess under a
   time cap, since Spot cannot be interrupted), and of ltlf2dfa + MONA on MONA's raw
   output path (ltlf2dfa's parser and MONA program, ``mona -q -u -w``, read the state
   count; not ltlf2dfa's sympy DOT, which took 744 s at k=8).
2. Rendering an FSA as SVG for 8, 64 and 256 states.
3. File formats at scale: writing and reading the FSA file (JSON) and HOA of
   ``F a1 & ... & F a12`` (4,096 states, 531,441 edges) and of a 10^6-state chain over one
   proposition; and what running Spot in a child process (``isolate="always"``) costs
   beside translating in process, on a small formula.

MONA's count is its state count minus its pre-initial state 0. MONA accepts the empty
trace when a formula holds on it vacuously, Spot (hence tlkit) never does, so on such
formulas (``G a``) the counts differ by that; they agree on every non-empty word.

Usage:
    python benchmarks/automata.py [--repeats 5] [--spot-cap 60] [--max-k 13] [--only files]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# This file is called automata.py: keep its own folder off the path so that `import
# automata` finds the package, and put the repository first so a clone runs as is.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

from benchmarks.timing import median_time, spot_worker  # noqa: E402
from tests.test_automata_scale import chain  # noqa: E402  (the same n-state chain the scale tests read)

#: The paper's two formulas (5.18 / Fig. 4, Example 3 / Fig. 1), then a formula MONA and Spot
#: count differently (it holds on the empty trace) and a sequencing task with an obstacle.
PAPER = ["F a & F b & F c", "F p2 & (!p2 U p1)", "G a", "F(a & F(b & F c)) & G !d"]


def conjunction(k: int) -> str:
    return " & ".join(f"F a{i}" for i in range(1, k + 1))


def spot_monolithic(text: str, repeats: int, cap: float) -> tuple[float | None, int | None]:
    command = [sys.executable, __file__, "--spot-worker", text, "--repeats", str(repeats)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=cap, check=True)
    except subprocess.TimeoutExpired:
        return None, None
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["seconds"], result["states"]


# -- ltlf2dfa + MONA ---------------------------------------------------------------------


def mona_states(formula: str, folder: Path) -> tuple[int, bool]:
    """MONA's state count (its pre-initial state 0 left out) and whether it accepts the empty trace."""
    from ltlf2dfa.base import MonaProgram
    from ltlf2dfa.parser.ltlf import LTLfParser

    program = MonaProgram(LTLfParser()(formula)).mona_program()
    path = folder / "f.mona"
    path.write_text(program)
    output = subprocess.run(["mona", "-q", "-u", "-w", str(path)], capture_output=True, text=True, check=True).stdout
    count = int(re.search(r"Automaton has (\d+) states", output).group(1)) - 1
    accepting = re.search(r"Accepting states:(.*)", output).group(1).split()
    return count, "1" in accepting  # state 1 is where the empty trace ends


# -- the tables --------------------------------------------------------------------------


def _ms(seconds: float | None, cap: float) -> str:
    if seconds is None:
        return f"> {cap:g} s (stopped)"
    return f"{seconds * 1e3:,.1f} ms" if seconds < 1 else f"{seconds:,.2f} s"


def translation_table(formulas: list[tuple[str, str]], repeats: int, cap: float) -> list[str]:
    import automata
    from tlkit import parse, to_spot

    automata.translate("F a")  # imports and Spot's start-up are not part of any row
    rows = [
        "| formula | states: tlkit | Spot | MONA | tlkit translate | Spot monolithic | ltlf2dfa + MONA |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    with tempfile.TemporaryDirectory() as folder:
        for label, text in formulas:
            seconds, fsa = median_time(lambda t=text: automata.translate(t), repeats)
            spot_seconds, spot_count = spot_monolithic(to_spot(parse(text)).text, repeats, cap)
            mona_seconds, (mona_count, empty) = median_time(lambda t=text: mona_states(t, Path(folder)), repeats)
            spot_text = "—" if spot_count is None else f"{spot_count:,}"
            if spot_count is not None and spot_count != fsa.n_states:
                raise AssertionError(f"{text}: tlkit has {fsa.n_states} states, Spot {spot_count}")
            mona_text = f"{mona_count:,}" + (" †" if empty else "")
            rows.append(
                f"| {label} | {fsa.n_states:,} | {spot_text} | {mona_text} | {_ms(seconds, cap)} | "
                f"{_ms(spot_seconds, cap)} | {_ms(mona_seconds, cap)} |"
            )
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def rendering_table(repeats: int) -> list[str]:
    import warnings

    import automata

    rows = ["| states | edges | labels | engine | SVG render |", "|---:|---:|---|---|---:|"]
    for k in (3, 6, 8):
        fsa = automata.translate(conjunction(k))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            seconds, drawn = median_time(lambda f=fsa: automata.render(f, "svg"), repeats)
        rows.append(
            f"| {fsa.n_states} | {fsa.n_edges:,} | {'yes' if drawn.labels else 'dropped'} | {drawn.engine} | "
            f"{seconds * 1e3:,.0f} ms |"
        )
    return rows


def files_table(repeats: int) -> list[str]:
    import automata

    rows = ["| automaton | edges | JSON write | JSON read | HOA write | HOA read |", "|---|---:|---:|---:|---:|---:|"]
    cases = [("`F a1 & … & F a12`", lambda: automata.translate(conjunction(12))), ("chain, 10^6 states", lambda: chain(10**6))]
    for label, make in cases:
        times = []
        for write, read in ((automata.to_json, automata.from_json), (automata.to_hoa, automata.from_hoa)):
            write_seconds, text = median_time(lambda w=write, m=make: w(m()), repeats, budget=1.0)
            read_seconds, back = median_time(lambda r=read, t=text: r(t), repeats, budget=1.0)
            if back.n_states != make().n_states:
                raise AssertionError(f"{label}: read back {back.n_states} states")
            times += [write_seconds, read_seconds]
        rows.append(f"| {label} | {make().n_edges:,} | " + " | ".join(_ms(t, 0) for t in times) + " |")
        print(rows[-1], file=sys.stderr, flush=True)
    small = "F a & F b & F c"
    inside, _ = median_time(lambda: automata.translate(small, isolate="never", method="monolithic"), 20)
    child, _ = median_time(lambda: automata.translate(small, isolate="always", method="monolithic"), 20)
    rows += ["", f"`{small}` (monolithic): {_ms(inside, 0)} in process, {_ms(child, 0)} in a child process"]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--spot-cap", type=float, default=60.0, help="seconds for one Spot monolithic run")
    parser.add_argument("--max-k", type=int, default=13)
    parser.add_argument("--spot-worker", help=argparse.SUPPRESS)
    parser.add_argument("--only", choices=("files",), help="print only the file-format table")
    args = parser.parse_args(argv)
    if args.spot_worker is not None:
        spot_worker(args.spot_worker, args.repeats)
        return 0
    if args.only == "files":
        print("\n".join(files_table(args.repeats)))
        return 0
    for tool in ("mona", "dot"):
        if shutil.which(tool) is None:
            sys.exit(f"benchmarks/automata.py: '{tool}' is missing (sudo apt-get install {'graphviz' if tool == 'dot' else tool})")
    formulas = [(f"F a1 & … & F a{k}" if k > 2 else conjunction(k), conjunction(k)) for k in range(1, args.max_k + 1)]
    formulas += [(f"`{text}`", text) for text in PAPER]
    print(f"Python {sys.version.split()[0]}; medians of up to {args.repeats} runs; Spot capped at {args.spot_cap:g} s\n")
    print("\n".join(translation_table(formulas, args.repeats, args.spot_cap)))
    print("\n† MONA accepts the empty trace (the formula holds vacuously on it); Spot, hence tlkit, never")
    print("does, so the minimal DFAs may differ by one state. They accept the same non-empty words.\n")
    print("\n".join(rendering_table(args.repeats)))
    print()
    print("\n".join(files_table(args.repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
