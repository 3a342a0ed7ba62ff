"""The work behind ``tlkit compile``: translate everything, then write everything."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from automata.commands import CommandError
from automata.figures import FORMATS as FIGURES
from automata.figures import MAX_DRAWN_EDGES, RenderWarning, render
from automata.fsa import FSA
from automata.translation import translate
from tlkit.errors import AutomatonTooLargeError, TlkitError
from tlkit.files import atomic_write, ensure_directory
from tlkit.progress import Progress

__all__ = ["compile_all", "outputs"]


def outputs(
    fsa: FSA, formats: Sequence[str], *, explicit: bool, labels: str, timeout: float
) -> tuple[dict[str, bytes], list[str]]:
    """Every requested file's content, and notes for the user."""
    files: dict[str, bytes] = {}
    notes: list[str] = []
    for fmt in formats:
        if fmt == "json":
            files[fmt] = fsa.to_json().encode("utf-8")
        elif fmt == "dot":
            files[fmt] = fsa.to_dot().encode("utf-8")
        elif fmt == "hoa":
            files[fmt] = fsa.to_hoa().encode("utf-8")
        elif fmt in FIGURES:
            if fsa.n_edges > MAX_DRAWN_EDGES and not explicit:
                notes.append(f"no {fmt} figure: {fsa.n_edges:,} edges are too many to draw (limit {MAX_DRAWN_EDGES:,})")
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RenderWarning)
                drawn = render(fsa, fmt, labels=labels, timeout=timeout)
            files[fmt] = drawn.data
            if drawn.note and drawn.note not in notes:
                notes.append(drawn.note)
    return files, notes


_OPTIONS = {"(max_states)": "--max-states", "(memory_limit)": "--spot-memory", "(time_limit)": "--spot-time"}


def _translate(formula: str, where: str | None, limits: dict) -> FSA:
    try:
        return translate(formula, **limits)
    except AutomatonTooLargeError as error:
        message = str(error)
        for tag, option in _OPTIONS.items():
            if tag in message:
                message = message.replace(" " + tag, "") + f"; raise the limit with {option}"
        raise CommandError(_at(where, message)) from error
    except TlkitError as error:
        if where is None:
            raise
        raise CommandError(_at(where, str(error))) from error


def _at(where: str | None, message: str) -> str:
    return message if where is None else f"{where}: {message}"


def compile_all(
    jobs: Sequence[tuple[str, str, str | None]],
    folder: Path,
    formats: Sequence[str],
    *,
    explicit: bool,
    max_states: int,
    labels: str,
    spot_memory: int | None = None,
    spot_time: float | None = None,
    timeout: float,
    out: TextIO,
    err: TextIO,
) -> None:
    """Compile ``(name, formula, where)`` jobs into ``folder/name.<format>``."""
    if folder.exists() and not folder.is_dir():
        raise CommandError(f"{folder} exists and is not a folder")
    results = []
    limits: dict = {"max_states": max_states}
    if spot_memory is not None:
        limits["memory_limit"] = spot_memory << 20
    if spot_time is not None:
        limits["time_limit"] = spot_time
    with Progress(len(jobs), "compiling", stream=err) as bar:
        for name, formula, where in jobs:
            fsa = _translate(formula, where, limits)
            try:
                files, notes = outputs(fsa, formats, explicit=explicit, labels=labels, timeout=timeout)
            except TlkitError as error:
                raise CommandError(_at(where, str(error))) from error
            results.append((name, fsa, files, notes))
            bar.advance()
    ensure_directory(folder)
    written = [atomic_write(folder / f"{name}.{fmt}", data) for name, _, files, _ in results for fmt, data in files.items()]
    _summary(results, written, out, err)


def _summary(results, written: list[Path], out: TextIO, err: TextIO) -> None:
    for name, fsa, _, notes in results:
        facts = [
            f"{fsa.n_states:,} states",
            f"{fsa.n_edges:,} edges",
            "co-safe" if fsa.cosafe else "not co-safe",
            "terminal" if fsa.properties.terminal else "not terminal",
        ]
        label = fsa.formula if len(results) == 1 else f"{name}: {fsa.formula}"
        print(f"{label}\n  {', '.join(facts)}", file=out)
        if not fsa.cosafe:
            notes = [
                f"{fsa.formula!r} is not syntactically co-safe: an episode cannot stop on acceptance "
                "(run it to the horizon)", *notes,
            ]
        for note in notes:
            print(f"tlkit compile: note: {note}", file=err)
    if len(results) == 1:
        print(f"wrote {', '.join(str(p) for p in written)}", file=out)
    else:
        print(f"wrote {len(written)} files to {written[0].parent}", file=out)
