"""Translation coverage on the SYNTCOMP LTLf benchmarks (finite-trace track), beside Spot's own pipeline.

Every formula gets one of: translated, refused by a size limit (states, propositions, memory),
refused by the time limit, another tlkit error, or a failure (a bare ``MemoryError``, any other
exception, an abort). Spot's monolithic pipeline (``from_ltlf``, ``translate``, ``to_finite``)
runs on the same text in a subprocess under the same time and memory limits; where both finish,
the state counts are compared (both are minimal DFAs, so they must be equal).

The formulas are not part of tlkit. They are the TLSF files of
https://github.com/SYNTCOMP/benchmarks, folder ``tlsf-fin/`` (Random/Lydia, Random/Syft,
Two-player-Game, Patterns, ...)::

    git clone --depth 1 https://github.com/SYNTCOMP/benchmarks syntcomp
    python benchmarks/syntcomp.py syntcomp/tlsf-fin --sample 40 --time-limit 10

Files in TLSF's basic form are read (``INPUTS``, ``OUTPUTS``, ``ASSUMPTIONS``, ``GUARANTEES``);
the spec is ``(assumptions) -> (guarantees)``. In these files ``X[!]`` is strong next (tlkit's
``X``) and ``X`` weak next (tlkit's ``WX``), as in Spot's LTLf syntax. Parametric files
(``GLOBAL``: chomp, Scutella) need syfco and are counted as skipped.

``--files-from LIST`` reads the files from a list (one path a line); ``--peer TREE`` runs another
checkout's tlkit (its own ``.venv``, e.g. ``main``) on each file right after this one, one at a
time, and prints both times and outcomes side by side::

    python benchmarks/syntcomp.py --files-from slow.txt --no-spot --peer ../main

Usage:
    python benchmarks/syntcomp.py PATH... [--sample N] [--seed S] [--time-limit 45] [--memory 4GiB] [--tabulable]
                                          [--no-spot | --no-tlkit] [--part K/N] [--files-from LIST] [--peer TREE]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import resource
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # a clone runs as is

from benchmarks.timing import spot_worker  # noqa: E402

_SECTION = re.compile(r"\b(INPUTS|OUTPUTS|ASSUMPTIONS|ASSUME|GUARANTEES|GUARANTEE)\s*\{([^{}]*)\}", re.S)
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
OUTCOMES = ("translated", "refused: size", "refused: time", "other tlkit error", "failure")


class Skipped(ValueError):
    """A file this reader does not take (parametric TLSF)."""


def read_tlsf(path: Path) -> str:
    """The spec of a TLSF file in its basic form, as tlkit formula text.

    Raises:
        Skipped: a parametric file (``GLOBAL`` section), or one without guarantees.
    """
    text = _COMMENT.sub(" ", path.read_text(encoding="utf-8"))
    if re.search(r"\bGLOBAL\s*\{", text):
        raise Skipped(f"{path}: parametric TLSF (GLOBAL): convert it with syfco first")
    parts: dict[str, list[str]] = {}
    for name, body in _SECTION.findall(text):
        key = {"ASSUME": "ASSUMPTIONS", "GUARANTEE": "GUARANTEES"}.get(name, name)
        parts.setdefault(key, []).extend(f.strip() for f in body.split(";") if f.strip())
    guarantees = [_tlkit_syntax(f) for f in parts.get("GUARANTEES", [])]
    if not guarantees:
        raise Skipped(f"{path}: no GUARANTEES")
    spec = " & ".join(f"({g})" for g in guarantees)
    assumptions = [_tlkit_syntax(f) for f in parts.get("ASSUMPTIONS", [])]
    return f"({' & '.join(f'({a})' for a in assumptions)}) -> ({spec})" if assumptions else spec


def _tlkit_syntax(formula: str) -> str:
    """Spot's LTLf next operators in tlkit's words: ``X[!]`` -> ``X``, ``X`` -> ``WX``."""
    weak = re.sub(r"\bX\b(?!\s*\[!\])", "WX", formula)
    return re.sub(r"\bX\s*\[!\]", "X ", weak)


def _propositions(path: Path) -> int:
    """How many propositions a TLSF file declares (inputs and outputs); parametric files count as 0."""
    text = _COMMENT.sub(" ", path.read_text(encoding="utf-8"))
    return sum(len([x for x in body.split(";") if x.strip()]) for name, body in _SECTION.findall(text)
               if name in ("INPUTS", "OUTPUTS"))


def formula_files(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for path in paths:
        files += sorted(path.rglob("*.tlsf")) if path.is_dir() else [path]
    return files


def tlkit_outcome(text: str, time_limit: float, memory: int) -> tuple[str, str, int | None]:
    """``(outcome, detail, states)`` of ``automata.translate`` with its default isolation."""
    import automata
    from tlkit import AutomatonTooLargeError, TlkitError

    try:
        fsa = automata.translate(text, time_limit=time_limit, memory_limit=memory)
    except AutomatonTooLargeError as error:
        kind = "refused: time" if "(time_limit)" in str(error) else "refused: size"
        return kind, str(error)[-160:], None
    except TlkitError as error:
        return "other tlkit error", f"{type(error).__name__}: {str(error)[:160]}", None
    except Exception as error:  # noqa: BLE001 - what the benchmark is there to find
        return "failure", f"{type(error).__name__}: {str(error)[:160]}", None
    return "translated", "", fsa.n_states


def spot_outcome(text: str, time_limit: float, memory: int) -> tuple[str, int | None]:
    """Spot's own pipeline on the same formula, in a subprocess under the same limits."""
    from tlkit import parse, to_spot

    try:
        spot_text = to_spot(parse(text)).text
    except Exception:  # noqa: BLE001 - tlkit cannot read it, so neither side is given it
        return "not run", None

    def limit_memory() -> None:
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        cap = memory + (2 << 30)  # Python, numpy and Spot's own libraries take about 1-2 GB of address space
        resource.setrlimit(resource.RLIMIT_AS, (cap if soft == resource.RLIM_INFINITY else min(cap, soft), hard))

    command = [sys.executable, __file__, "--spot-worker", "-"]  # the text on stdin: some are longer than argv takes
    try:
        done = subprocess.run(command, input=spot_text, capture_output=True, text=True, timeout=time_limit,
                              preexec_fn=limit_memory)
    except subprocess.TimeoutExpired:
        return "no answer in time", None
    if done.returncode != 0:
        return f"ended (exit {done.returncode})", None
    return "translated", int(json.loads(done.stdout.strip().splitlines()[-1])["states"])


_ROW = re.compile(r"^\s*([0-9.]+) s  (.+?)\s+spot: ")


def peer_outcome(tree: Path, path: Path, time_limit: float, memory: str) -> tuple[float | None, str]:
    """``(seconds, outcome)`` of another checkout's tlkit on one file: its own benchmark row."""
    script = tree / "benchmarks" / "syntcomp.py"
    command = [str(tree / ".venv" / "bin" / "python"), str(script), str(path), "--no-spot",
               "--time-limit", f"{time_limit:g}", "--memory", memory]
    done = subprocess.run(command, capture_output=True, text=True, timeout=4 * time_limit + 120)
    for line in done.stderr.splitlines():
        found = _ROW.match(line)
        if found:
            return float(found[1]), found[2].strip()
    return None, f"no row (exit {done.returncode})"


def _files_from(parser: argparse.ArgumentParser, listing: Path) -> list[Path]:
    try:
        lines = listing.read_text(encoding="utf-8").splitlines()
    except OSError as error:
        parser.error(f"--files-from: cannot read {listing}: {error.strerror}")
    return [Path(line.strip()) for line in lines if line.strip() and not line.lstrip().startswith("#")]


def _part(parser: argparse.ArgumentParser, text: str) -> tuple[int, int]:
    found = re.fullmatch(r"(\d+)/(\d+)", text)
    if not found or not 1 <= int(found[1]) <= int(found[2]):
        parser.error(f"--part takes K/N with 1 <= K <= N, found {text!r}")
    return int(found[1]), int(found[2])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", type=Path, help="TLSF files or folders (e.g. syntcomp/tlsf-fin)")
    parser.add_argument("--sample", type=int, help="a random sample of this many files (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=45.0, help="seconds per formula, each side")
    parser.add_argument("--memory", default="4GiB", help="memory per formula, each side (default 4GiB)")
    parser.add_argument("--no-spot", action="store_true", help="skip Spot's own pipeline")
    parser.add_argument("--no-tlkit", action="store_true",
                        help="skip tlkit (Spot's column alone, e.g. run beside a --no-spot run of the same files)")
    parser.add_argument("--tabulable", action="store_true",
                        help="only formulas tlkit can tabulate (at most automata.MAX_PROPOSITIONS propositions), "
                             "the others counted as skipped")
    parser.add_argument("--part", default="1/1", metavar="K/N",
                        help="only the K-th of N consecutive slices of the files (after --sample), to run a set "
                             "as N processes side by side and add their tables (each formula keeps its own limits)")
    parser.add_argument("--files-from", type=Path, metavar="LIST", help="also the files listed in LIST, one a line")
    parser.add_argument("--peer", type=Path, metavar="TREE",
                        help="another checkout (with its .venv) whose tlkit runs on each file too, printed beside")
    parser.add_argument("--spot-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.spot_worker is not None:
        spot_worker(sys.stdin.read() if args.spot_worker == "-" else args.spot_worker, repeats=1, budget=0.0)
        return 0
    if args.no_spot and args.no_tlkit:
        parser.error("--no-spot and --no-tlkit leave nothing to run")
    from tlkit.units import format_bytes, parse_bytes

    memory = parse_bytes(args.memory)
    files = formula_files(args.paths) + (_files_from(parser, args.files_from) if args.files_from else [])
    if args.peer is not None and not (args.peer / ".venv" / "bin" / "python").exists():
        parser.error(f"--peer: {args.peer} has no .venv/bin/python (run make setup there)")
    if not files:
        parser.error("no .tlsf files under the paths given")
    import automata

    if args.tabulable:
        files = [f for f in files if _propositions(f) <= automata.MAX_PROPOSITIONS]
    if args.sample is not None and args.sample < len(files):
        files = sorted(random.Random(args.seed).sample(files, args.sample))
    part, parts = _part(parser, args.part)
    files = files[len(files) * (part - 1) // parts:len(files) * part // parts]

    automata.translate("F a & F b & F c")  # imports, Spot's start-up and compiling the product numbering: in no row
    ours: Counter[str] = Counter()
    theirs: Counter[str] = Counter()
    skipped, late, disagree, slowest = 0, 0, [], 0.0
    side_by_side: list[tuple[Path, float, str, float | None, str]] = []
    print(f"{len(files)} files; {args.time_limit:g} s and {format_bytes(memory)} per formula, each side",
          file=sys.stderr)
    load_before = os.getloadavg()
    wall = time.perf_counter()
    for path in files:
        try:
            text = read_tlsf(path)
        except Skipped as why:
            skipped += 1
            print(f"skip  {why}", file=sys.stderr)
            continue
        began = time.perf_counter()
        outcome, detail, states = (("skipped", "", None) if args.no_tlkit
                                   else tlkit_outcome(text, args.time_limit, memory))
        seconds = time.perf_counter() - began
        slowest = max(slowest, seconds)
        late += seconds > args.time_limit + 5.0  # the limit, plus the fork, the kill and the answer's way back
        ours[outcome] += 1
        spot, spot_states = ("skipped", None) if args.no_spot else spot_outcome(text, args.time_limit, memory)
        theirs[spot] += 1
        if states is not None and spot_states is not None and states != spot_states:
            disagree.append(path)
        print(f"{seconds:7.2f} s  {outcome:<17}  spot: {spot:<18} {path}  {detail}", file=sys.stderr, flush=True)
        if args.peer is not None:
            peer_seconds, peer = peer_outcome(args.peer, path, args.time_limit, args.memory)
            side_by_side.append((path, seconds, outcome, peer_seconds, peer))
    read = len(files) - skipped
    answered = ours["translated"] + ours["refused: size"] + ours["refused: time"] + ours["other tlkit error"]
    print(f"\nSYNTCOMP LTLf: {read} formulas read ({skipped} parametric files skipped), "
          f"{args.time_limit:g} s and {format_bytes(memory)} each; {time.perf_counter() - wall:,.0f} s in all, "
          f"load average {load_before[0]:.1f} at the start and {os.getloadavg()[0]:.1f} at the end on "
          f"{os.cpu_count()} cores (the limits are wall-clock: under load each formula gets less)\n")
    print("| outcome | tlkit (`automata.translate`) | Spot's pipeline alone |")
    print("|---|---:|---:|")
    print(f"| translated | {ours['translated']} | {theirs['translated']} |")
    print(f"| refused by a size limit (states, propositions, memory) | {ours['refused: size']} | |")
    print(f"| refused by the time limit | {ours['refused: time']} | |")
    print(f"| another tlkit error | {ours['other tlkit error']} | |")
    print(f"| no answer in time | | {theirs['no answer in time']} |")
    print(f"| failure (bare exception, abort) | {ours['failure']} | "
          f"{sum(n for k, n in theirs.items() if k.startswith('ended'))} |")
    print(f"\nanswered (a DFA or a tlkit error): {answered}/{read}; translated or refused by size: "
          f"{ours['translated'] + ours['refused: size']}/{read}; answers later than the limit + 5 s: {late}; "
          f"slowest {slowest:.1f} s; state counts that differ from Spot's: {len(disagree)}")
    if side_by_side:
        print(f"\n| file | peer {args.peer} (s) | peer outcome | this tree (s) | outcome |")
        print("|---|---:|---|---:|---|")
        for path, seconds, outcome, peer_seconds, peer in side_by_side:
            shown = "-" if peer_seconds is None else f"{peer_seconds:.1f}"
            print(f"| {path} | {shown} | {peer} | {seconds:.1f} | {outcome} |")
    return 1 if disagree or ours["failure"] else 0


if __name__ == "__main__":
    sys.exit(main())
