"""Benchmark: the file formats (FSA JSON, HOA, DOT), written and read by tlkit beside Spot on the same automata.

Prints a Markdown table (not a timed test): for ``F a1 & ... & F a11`` (2,048 states,
177,147 edges) and ``F a1 & ... & F a12`` (4,096 states, 531,441 edges), the median
wall-clock seconds of

* JSON: ``automata.to_json`` (the version-2 file) and ``automata.from_json`` (every check and
  the content hash); Spot has no such file;
* HOA: ``automata.to_hoa`` / ``automata.from_hoa`` beside Spot's ``aut.to_str("hoa")`` /
  ``spot.automaton(text)`` on the same text (tlkit's, which Spot reads);
* DOT: ``automata.to_dot`` beside Spot's ``aut.to_str("dot")``; Spot reads no DOT, and
  tlkit's DOT reader (``automata.from_dot``, for MONA's and LTLf2DFA's drawings, through
  pydot) is timed on ``F a1 & ... & F a6`` only (729 edges), since pydot needs minutes
  for thousands of edges;

and each file's size; the version-1 JSON file (guards spelt out, still read) gets its own
rows. A second table times ``to_hoa`` / ``from_hoa`` beside Spot on automata whose guards range
over 18-20 propositions, most of them several cubes (:data:`MANY`): there the write is the
guards' irredundant sums of products, which Spot takes from its BDDs, and the read builds the
table over letters from the cubes (:func:`automata.tables.fill_letters`). One small automaton
goes through every call first, untimed (imports, caches, compiled kernels). Every write starts from a freshly translated automaton (the
translation is not timed), so the edges and the content hash are derived inside the
timed call. The same run also prints CPU seconds (``time.process_time``) of tlkit's calls,
which a loaded machine inflates less than wall-clock time.

Usage:
    python benchmarks/formats.py [--repeats 3] [--sizes 11 12] [--no-many]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import automata  # noqa: E402
from benchmarks.timing import median_time  # noqa: E402
from benchmarks.translate_paths import FORMULAS  # noqa: E402

#: Formulas whose automata have guards over many propositions: three of
#: benchmarks/translate_paths.py's (19, 19 and 18 propositions) and one over 20.
MANY = [
    *FORMULAS[1:4],
    "G((r1 | r2 | r3) -> F(g1 & !g2 | g3)) & G((s1 | s2) -> F(h1 | h2 & !h3)) & F(a1 & (a2 | a3) & (a4 | a5 | a6))"
    " & G(b1 | b2 | !b3)",
]


def conjunction(k: int) -> str:
    return " & ".join(f"F a{i}" for i in range(1, k + 1))


def _seconds(value: float | None) -> str:
    if value is None:
        return "—"
    if value < 0.01:
        return f"{value * 1000:.1f} ms"
    return f"{value * 1000:.0f} ms" if value < 1 else f"{value:.2f} s"


def _cpu(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.process_time()
        call()
        times.append(time.process_time() - start)
    return statistics.median(times)


def measure(k: int, repeats: int) -> list[tuple[str, str, float | None, float | None, float, str]]:
    """Rows ``(format, direction, tlkit seconds, Spot seconds, tlkit CPU seconds, size)``."""
    import spot

    formula = conjunction(k)
    reference = automata.translate(formula)
    rows = []

    def write(call):
        """Median wall and CPU seconds of ``call`` on a freshly translated automaton (not timed)."""
        walls, cpus, text = [], [], ""
        for _ in range(repeats):
            fsa = automata.translate(formula)
            wall, cpu = time.perf_counter(), time.process_time()
            text = call(fsa)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
        return statistics.median(walls), statistics.median(cpus), text

    layouts = [("JSON", automata.to_json, automata.from_json),
               ("JSON v1", lambda f: automata.to_json(f, version=1), automata.from_json)]
    for name, writer, reader in layouts:
        wall, cpu, text = write(writer)
        rows.append((name, "write", wall, None, cpu, f"{len(text.encode()) / 1e6:.1f} MB"))
        seconds, back = median_time(lambda t=text, r=reader: r(t), repeats, budget=1e9)
        if back != reference:
            raise AssertionError(f"{name}: read back another automaton")
        rows.append((name, "read", seconds, None, _cpu(lambda t=text, r=reader: r(t), 1), ""))
    wall, cpu, hoa = write(automata.to_hoa)
    aut = spot.automaton(hoa)
    spot_write, _ = median_time(lambda: aut.to_str("hoa"), repeats, budget=1e9)
    rows.append(("HOA", "write", wall, spot_write, cpu, f"{len(hoa.encode()) / 1e6:.1f} MB"))
    seconds, back = median_time(lambda: automata.from_hoa(hoa), repeats, budget=1e9)
    if back != reference:
        raise AssertionError("HOA: read back another automaton")
    spot_read, _ = median_time(lambda: spot.automaton(hoa), repeats, budget=1e9)
    rows.append(("HOA", "read", seconds, spot_read, _cpu(lambda: automata.from_hoa(hoa), 1), ""))
    wall, cpu, dot = write(automata.to_dot)
    spot_dot, _ = median_time(lambda: aut.to_str("dot"), repeats, budget=1e9)
    rows.append(("DOT", "write", wall, spot_dot, cpu, f"{len(dot.encode()) / 1e6:.1f} MB"))
    return rows


def many(formulas: list[str], repeats: int) -> list[str]:
    """Markdown rows: HOA written and read by tlkit beside Spot, guards over many propositions."""
    import spot

    rows = ["| formula | states | props | edges | cubes | to_hoa | Spot write | to_hoa CPU | Spot write CPU "
            "| from_hoa | Spot read | from_hoa CPU | Spot read CPU |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for formula in formulas:
        reference = automata.translate(formula)
        cubes = int(reference.edge_arrays().start[-1])
        walls, cpus, hoa = [], [], ""
        for _ in range(repeats):
            fsa = automata.translate(formula)  # fresh: the edges and their guards are derived inside the timed call
            start, cpu = time.perf_counter(), time.process_time()
            hoa = automata.to_hoa(fsa)
            walls.append(time.perf_counter() - start)
            cpus.append(time.process_time() - cpu)
        aut = spot.automaton(hoa)
        spot_write, _ = median_time(lambda a=aut: a.to_str("hoa"), repeats, budget=1e9)
        spot_cpu = _cpu(lambda a=aut: a.to_str("hoa"), repeats)
        read, back = median_time(lambda h=hoa: automata.from_hoa(h), repeats, budget=1e9)
        if back != reference:
            raise AssertionError(f"{formula}: HOA read back another automaton")
        spot_read, _ = median_time(lambda h=hoa: spot.automaton(h), repeats, budget=1e9)
        read_cpu = _cpu(lambda h=hoa: automata.from_hoa(h), repeats)
        spot_read_cpu = _cpu(lambda h=hoa: spot.automaton(h), repeats)
        shown = (formula if len(formula) <= 50 else formula[:47] + "...").replace("|", "\\|")
        rows.append(f"| `{shown}` | {reference.n_states:,} | {len(reference.propositions)} | {reference.n_edges:,} | "
                    f"{cubes:,} | {_seconds(statistics.median(walls))} | {_seconds(spot_write)} | "
                    f"{_seconds(statistics.median(cpus))} | {_seconds(spot_cpu)} | {_seconds(read)} | "
                    f"{_seconds(spot_read)} | {_seconds(read_cpu)} | {_seconds(spot_read_cpu)} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="*", default=[11, 12],
                        help="k of F a1 & ... & F ak (none: only the table of guards over many propositions)")
    parser.add_argument("--no-many", action="store_true", help="skip the table of guards over many propositions")
    args = parser.parse_args(argv)
    warm = automata.translate(conjunction(6))  # first calls pay for imports and caches: not timed
    automata.from_json(automata.to_json(warm)), automata.from_hoa(automata.to_hoa(warm)), automata.to_dot(warm)
    automata.from_json(automata.to_json(automata.translate(conjunction(6)), version=1))
    automata.from_hoa(automata.to_hoa(automata.translate(MANY[0])))  # compiled kernels: loaded once per process
    results = {k: measure(k, args.repeats) for k in args.sizes}
    if not args.sizes:
        print("\n".join(many(MANY, args.repeats)))
        return 0
    head = "| format | | " + " | ".join(f"{1 << k:,} states: tlkit | Spot | tlkit CPU | size" for k in args.sizes) + " |"
    print(head)
    print("|---|---|" + "---:|---:|---:|---:|" * len(args.sizes))
    for i, (name, direction, *_rest) in enumerate(results[args.sizes[0]]):
        cells = []
        for k in args.sizes:
            _, _, mine, spots, cpu, size = results[k][i]
            cells += [_seconds(mine), _seconds(spots), _seconds(cpu), size]
        print(f"| {name} | {direction} | " + " | ".join(cells) + " |")
    small = automata.translate(conjunction(6))
    dot = small.to_dot()
    seconds, _ = median_time(lambda: automata.from_dot(dot), 1, budget=1e9)
    print(f"\nDOT read (`automata.from_dot`, through pydot; Spot reads no DOT): `{conjunction(6)}`, "
          f"{small.n_edges:,} edges: {_seconds(seconds)}")
    if not args.no_many:
        print("\nHOA with guards over many propositions (wall-clock medians):\n")
        print("\n".join(many(MANY, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
