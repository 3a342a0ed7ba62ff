"""Figures of automata: SVG, PNG or PDF through Graphviz, never hanging.

Graphviz's ``dot`` draws the paper-style figure (Fig. 1, Fig. 4) in a fraction of a
second up to 64 states with labels, but its spline routing does not finish for 256
states even without labels. So above ``max_labeled_states`` the figure is drawn without
edge labels by ``sfdp`` (force-directed, straight edges: 256 states in ~0.2 s), and the
returned :class:`Rendering` (and a warning) says so. Every Graphviz run has a time limit.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tlkit.errors import AutomatonTooLargeError, DependencyNotInstalled, RenderError
from tlkit.files import atomic_write

if TYPE_CHECKING:
    from automata.fsa import FSA

__all__ = ["render", "Rendering", "RenderError", "RenderWarning", "FORMATS", "figure_format"]

FORMATS = ("svg", "png", "pdf")
#: Edge labels are drawn up to this many states (``labels="auto"``).
MAX_LABELED_STATES = 64
#: Figures with more edges are refused (the drawing would be unreadable and huge).
MAX_DRAWN_EDGES = 100_000
DEFAULT_TIMEOUT = 60.0


class RenderWarning(UserWarning):
    """A figure was drawn differently from what was asked (e.g. without edge labels)."""


@dataclass(frozen=True, slots=True)
class Rendering:
    """A drawn figure.

    Attributes:
        format: ``svg``, ``png`` or ``pdf``.
        data: the file's bytes.
        path: where it was written (None if not written).
        labels: whether edge labels were drawn.
        engine: the Graphviz layout engine used.
        note: what was changed and why (None if the figure is as asked).
    """

    format: str
    data: bytes
    path: Path | None
    labels: bool
    engine: str
    note: str | None


def figure_format(target: str | os.PathLike[str]) -> str:
    """The format named by ``target``: ``svg``/``png``/``pdf`` itself or a path's suffix.

    Raises:
        RenderError: the suffix is not one of them.
    """
    text = str(target)
    if text.lower() in FORMATS:
        return text.lower()
    suffix = Path(text).suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise RenderError(f"cannot tell the figure format of {text!r}: expected a .svg, .png or .pdf file")
    return suffix


def _plan(fsa: FSA, labels: str, max_labeled_states: int) -> tuple[bool, str, str | None]:
    if labels not in ("auto", "always", "never"):
        raise ValueError(f"labels must be 'auto', 'always' or 'never', found {labels!r}")
    if labels == "never":
        return False, "dot", None
    if labels == "always" or fsa.n_states <= max_labeled_states:
        return True, "dot", None
    note = (
        f"edge labels dropped: {fsa.n_states:,} states is over the limit of {max_labeled_states} for "
        "labelled figures (Graphviz cannot route that many labelled edges); drawn with sfdp instead"
    )
    return False, "sfdp", note


def render(
    fsa: FSA,
    target: str | os.PathLike[str],
    *,
    labels: str = "auto",
    max_labeled_states: int = MAX_LABELED_STATES,
    timeout: float = DEFAULT_TIMEOUT,
) -> Rendering:
    """Draw ``fsa``; write the figure if ``target`` is a path.

    Args:
        fsa: the automaton.
        target: a path ending in ``.svg``/``.png``/``.pdf`` (written atomically), or one
            of ``"svg"``, ``"png"``, ``"pdf"`` to get the bytes only.
        labels: ``"auto"`` (labels up to ``max_labeled_states`` states), ``"always"``
            or ``"never"``.
        max_labeled_states: see ``labels``.
        timeout: seconds Graphviz may take.

    Returns:
        The :class:`Rendering`; ``note`` says if labels were dropped.

    Raises:
        DependencyNotInstalled: Graphviz's ``dot`` is not on the PATH.
        AutomatonTooLargeError: more than ``MAX_DRAWN_EDGES`` edges.
        RenderError: Graphviz failed or took longer than ``timeout``.
    """
    fmt = figure_format(target)
    if fsa.n_edges > MAX_DRAWN_EDGES:
        raise AutomatonTooLargeError(
            f"the automaton has {fsa.n_edges:,} edges, too many to draw (limit {MAX_DRAWN_EDGES:,})"
        )
    with_labels, engine, note = _plan(fsa, labels, max_labeled_states)
    data = _graphviz(fsa.to_dot(labels=with_labels), fmt, engine, timeout, fsa.n_states)
    path = None
    if str(target).lower() not in FORMATS:
        path = atomic_write(target, data)
    if note:
        warnings.warn(note, RenderWarning, stacklevel=2)
    return Rendering(fmt, data, path, with_labels, engine, note)


def _graphviz(dot_text: str, fmt: str, engine: str, timeout: float, n_states: int) -> bytes:
    program = shutil.which("dot")
    if program is None:
        raise DependencyNotInstalled(
            "Graphviz's 'dot' is needed to draw figures: sudo apt-get install graphviz (or brew install graphviz)"
        )
    command = [program, f"-K{engine}", f"-T{fmt}"]
    if engine == "sfdp":
        command.append("-Goverlap=prism")
    try:
        result = subprocess.run(command, input=dot_text.encode("utf-8"), capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired as error:
        raise RenderError(
            f"Graphviz did not finish drawing {n_states:,} states within {timeout:g} s; "
            "draw without labels (labels='never') or allow more time"
        ) from error
    if result.returncode != 0:
        message = result.stderr.decode("utf-8", "replace").strip().splitlines()
        raise RenderError(f"Graphviz failed: {message[-1] if message else f'exit code {result.returncode}'}")
    return result.stdout


# -- notebooks ------------------------------------------------------------------------------


def _source(fsa: FSA):
    """A ``graphviz.Source`` of the paper-style figure planned as :func:`render` plans it,
    or None when the automaton is too large to draw (or Graphviz is missing)."""
    if fsa.n_edges > MAX_DRAWN_EDGES:
        return None
    try:
        import graphviz
    except ImportError:
        return None
    with_labels, engine, _ = _plan(fsa, "auto", MAX_LABELED_STATES)
    return graphviz.Source(fsa.to_dot(labels=with_labels), engine=engine)


def svg_text(fsa: FSA) -> str | None:
    """The figure as SVG text through the ``graphviz`` package (None if it cannot be drawn)."""
    source = _source(fsa)
    if source is None:
        return None
    try:
        return source.pipe(format="svg", encoding="utf-8")
    except Exception:  # noqa: BLE001 - graphviz.ExecutableNotFound or a failed run: show the text repr
        return None


def mimebundle(fsa: FSA) -> dict[str, str]:
    """What Jupyter shows for an FSA: the SVG figure (when drawable) and the text repr."""
    bundle = {"text/plain": repr(fsa)}
    drawn = svg_text(fsa)
    if drawn is not None:
        bundle["image/svg+xml"] = drawn
    return bundle
