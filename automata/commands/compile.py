"""Translate formulas into FSA files and figures.

For one FORMULA, writes OUTDIR/fsa.json, fsa.dot, fsa.hoa and fsa.svg (or the --format
list). With -f FILE, compiles every line "name: formula" of FILE (blank lines and lines
starting with # are skipped) into OUTDIR/NAME.json, NAME.dot, ... Everything is checked
and computed before the first file is written, so a bad input writes nothing.

Example:
  tlkit compile "F a & F b & F c" -o out
  tlkit compile "F p2 & (!p2 U p1)" -o fig1 --format json,pdf
  tlkit compile -f tasks.txt -o automata --format json,svg
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from tlkit.commands.arguments import output_path, positive_int, seconds

FORMATS = ("json", "dot", "hoa", "svg", "png", "pdf")
DEFAULT_FORMATS = ("json", "dot", "hoa", "svg")
DEFAULT_MAX_STATES = 10_000
#: Same as automata.worker's defaults (not imported here, to keep --help fast).
DEFAULT_SPOT_MEMORY_MB = 4096
DEFAULT_SPOT_SECONDS = 600.0
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")


def _formats(text: str) -> tuple[str, ...]:
    chosen = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",") if part.strip()))
    unknown = [f for f in chosen if f not in FORMATS]
    if unknown or not chosen:
        raise argparse.ArgumentTypeError(
            f"unknown format {unknown[0]!r}; choose from {', '.join(FORMATS)}" if unknown else "no format given"
        )
    return chosen


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("formula", nargs="?", help="the formula, e.g. 'F a & F b & F c'")
    source.add_argument("-f", "--file", type=Path, help="a file of 'name: formula' lines")
    parser.add_argument("-o", "--output", required=True, type=output_path, metavar="OUTDIR", help="output folder")
    parser.add_argument(
        "--format", type=_formats, default=None, metavar="LIST",
        help=f"comma-separated, from {','.join(FORMATS)} (default {','.join(DEFAULT_FORMATS)})",
    )
    parser.add_argument(
        "--max-states", type=positive_int, default=DEFAULT_MAX_STATES, metavar="N",
        help=f"refuse automata with more states (default {DEFAULT_MAX_STATES:,})",
    )
    parser.add_argument(
        "--labels", choices=("auto", "always", "never"), default="auto",
        help="edge labels in figures: auto draws them up to 64 states (default auto)",
    )
    parser.add_argument("--timeout", type=seconds, default=60.0, metavar="S", help="seconds Graphviz may take")
    parser.add_argument(
        "--spot-memory", type=positive_int, default=DEFAULT_SPOT_MEMORY_MB, metavar="MB",
        help=f"memory Spot may use on a large formula (default {DEFAULT_SPOT_MEMORY_MB:,} MB)",
    )
    parser.add_argument(
        "--spot-time", type=seconds, default=DEFAULT_SPOT_SECONDS, metavar="S",
        help=f"seconds Spot may take on a large formula (default {DEFAULT_SPOT_SECONDS:g})",
    )


def run(args: argparse.Namespace) -> int:
    from automata.commands._compile import compile_all

    formats = args.format or DEFAULT_FORMATS
    jobs = _read_jobs(args.file) if args.file is not None else [("fsa", args.formula, None)]
    compile_all(
        jobs, Path(args.output), formats, explicit=args.format is not None, max_states=args.max_states,
        labels=args.labels, timeout=args.timeout, out=sys.stdout, err=sys.stderr,
        spot_memory=args.spot_memory, spot_time=args.spot_time,
    )
    return 0


def _read_jobs(path: Path) -> list[tuple[str, str, str]]:
    """``(name, formula, where)`` for each line ``name: formula`` of ``path``."""
    from automata.commands import CommandError

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise CommandError(f"{path}: not a UTF-8 text file") from error
    jobs: list[tuple[str, str, str]] = []
    seen: dict[str, int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{path}:{number}"
        name, colon, formula = stripped.partition(":")
        name, formula = name.strip(), formula.strip()
        if not colon or not formula:
            raise CommandError(f"{where}: expected 'name: formula', found {stripped!r}")
        if not _NAME.match(name):
            raise CommandError(f"{where}: {name!r} cannot name output files (use letters, digits, _ . -)")
        if name in seen:
            raise CommandError(f"{where}: the name {name!r} is already used on line {seen[name]}")
        seen[name] = number
        jobs.append((name, formula, where))
    if not jobs:
        raise CommandError(f"{path}: no 'name: formula' lines")
    return jobs
