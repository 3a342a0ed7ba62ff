"""DOT automata written by other tools, read into an FSA (through ``pydot``).

Two label syntaxes are understood, the two that finite-trace tools write:

* LTLf2DFA (``LTLfParser()(f).to_dfa()``): Boolean formulas over proposition names,
  ``~a & b``, ``a | ~c``, ``true``;
* MONA (``mona -gw``): bit vectors, one character per free variable in the order of the
  program's ``var2`` declaration, ``0``/``1`` for false/true and ``X`` for either, lines
  separated by ``\\n`` (``"X\\n0"``), several vectors on one edge side by side
  (``"0 1\\nX X"``). The DOT does not name the variables, so
  ``variables`` must. MONA's pre-initial state (the ``box`` that ``init`` points to, left
  on any letter to state 1) is skipped, as LTLf2DFA does: it reads no letter of the trace.

Accepting states are the ``doublecircle`` nodes; the initial state is the target of the
edge from the ``init`` node (any node with ``shape = plaintext`` and an empty label).
Missing transitions go to an added rejecting state. MONA and LTLf2DFA accept the empty
trace when a formula holds on it vacuously; tlkit's translation never does, so compare
on non-empty words.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from automata.canonical import build_fsa
from automata.delta import DenseDelta
from automata.guards import evaluate_guard, formula_cubes
from automata.tables import fill_table
from tlkit.errors import DependencyNotInstalled, InvalidAutomatonError, ParseError
from tlkit.parser import parse

if TYPE_CHECKING:
    from automata.fsa import FSA

__all__ = ["from_dot", "MAX_DOT_STATES"]

#: Largest DOT automaton read (states); DOT files of tools are drawings, not storage.
MAX_DOT_STATES = 100_000
_BITS = re.compile(r"[01X](?:[ ,][01X])*(?:\\n[01X](?:[ ,][01X])*)*\Z")
_SEPARATORS = re.compile(r"\\n")


def _pydot():
    try:
        import pydot
    except ImportError as error:
        raise DependencyNotInstalled("reading DOT automata needs pydot: pip install pydot") from error
    return pydot


def _strip(text: str | None) -> str:
    text = "" if text is None else str(text).strip()
    return text[1:-1] if len(text) >= 2 and text[0] == text[-1] == '"' else text


def _graph(source: str | os.PathLike[str]):
    text = str(source)
    if isinstance(source, os.PathLike) or ("{" not in text and Path(text).exists()):
        try:
            text = Path(source).read_text(encoding="utf-8")
        except UnicodeDecodeError as error:
            raise InvalidAutomatonError(f"{source}: not a UTF-8 text file") from error
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):  # pydot prints its parse errors, then returns None
            graphs = _pydot().graph_from_dot_data(text)
    except Exception as error:  # noqa: BLE001 - pydot raises pyparsing's and its own errors
        raise InvalidAutomatonError(f"DOT: cannot parse the text ({type(error).__name__}: {error})") from error
    if graphs is None:
        reason = [line.strip() for line in printed.getvalue().splitlines() if line.strip()]
        raise InvalidAutomatonError(f"DOT: cannot parse the text ({reason[-1] if reason else 'pydot found no graph'})")
    if not graphs:
        raise InvalidAutomatonError("DOT: no graph in the text")
    if len(graphs) > 1:
        raise InvalidAutomatonError(f"DOT: {len(graphs)} graphs in the text; expected one automaton")
    return graphs[0]


def _shapes(graph) -> tuple[dict[str, str], dict[str, str]]:
    """Node name -> shape and -> label, as Graphviz reads them: statements in file order
    (pydot groups them by name; its sequence numbers restore the order), a ``node [...]``
    default applying to nodes first mentioned after it, explicit attributes overriding."""
    shapes: dict[str, str] = {}
    labels: dict[str, str] = {}
    default = "ellipse"
    for node in sorted(graph.get_nodes(), key=lambda n: n.obj_dict.get("sequence", 0)):
        name = _strip(node.get_name())
        attributes = node.get_attributes()
        if name == "node":
            default = _strip(attributes.get("shape", default))
            continue
        if name in ("graph", "edge"):
            continue
        if "shape" in attributes:
            shapes[name] = _strip(attributes["shape"])
        else:
            shapes.setdefault(name, default)
        if "label" in attributes:
            labels[name] = _strip(attributes["label"])
    return shapes, labels


def from_dot(source: str | os.PathLike[str], *, variables: Sequence[str] | None = None) -> FSA:
    """Read a DFA that MONA or LTLf2DFA wrote as DOT.

    Args:
        source: DOT text, or the path of a DOT file.
        variables: MONA's free variables in declaration order (the DOT does not name
            them); for Boolean labels, the proposition order (default: as first seen).

    Returns:
        The FSA, numbered canonically; ``formula`` is None.

    Raises:
        InvalidAutomatonError: not DOT, no ``init`` arrow, a label in neither syntax,
            MONA labels without ``variables``, or a nondeterministic state.
        DependencyNotInstalled: pydot is missing.

    Example:
        >>> fsa = from_dot('digraph { node [shape = doublecircle]; 2; node [shape = circle]; 1; '
        ...                'init [shape = plaintext, label = ""]; init -> 1; '
        ...                '1 -> 1 [label="~a"]; 1 -> 2 [label="a"]; 2 -> 2 [label="true"]; }')
        >>> fsa.accepts([set(), {"a"}]), fsa.accepts([set()])
        (True, False)
    """
    graph = _graph(source)
    shapes, labels = _shapes(graph)
    edges = [(_strip(e.get_source()), _strip(e.get_destination()), _strip(e.get("label"))) for e in graph.get_edges()]
    starts = {name for name, shape in shapes.items() if shape in ("plaintext", "none", "point") and not labels.get(name)}
    initial = [target for source_name, target, _ in edges if source_name in starts]
    if len(initial) != 1:
        raise InvalidAutomatonError(
            f"DOT: expected one arrow from an 'init' node to the initial state, found {len(initial)}"
        )
    edges = [e for e in edges if e[0] not in starts]
    start = initial[0]
    mona = bool(edges) and all(_BITS.match(label) for _, _, label in edges)
    if mona:
        start, edges = _skip_pre_initial(start, shapes, edges)
    names = _proposition_names(edges, variables, mona)
    states = list(dict.fromkeys([start, *(n for n, s in shapes.items() if n not in starts), *(x for e in edges for x in e[:2])]))
    if len(states) > MAX_DOT_STATES:
        raise InvalidAutomatonError(f"DOT: {len(states):,} states, over the limit of {MAX_DOT_STATES:,}")
    return _build(states, start, shapes, edges, names, mona)


def _skip_pre_initial(start: str, shapes: dict[str, str], edges):
    """MONA's state 0: a box left on every letter to one state, which becomes initial."""
    out = [e for e in edges if e[0] == start]
    if shapes.get(start) == "box" and len(out) == 1 and set(out[0][2]) <= {"X", "\\", "n", " ", ","}:
        if not any(e[1] == start for e in edges):
            return out[0][1], [e for e in edges if e[0] != start]
    return start, edges


def _proposition_names(edges, variables: Sequence[str] | None, mona: bool) -> tuple[str, ...]:
    if mona:
        widths = {len(_SEPARATORS.split(label)) for _, _, label in edges}
        if variables is None:
            raise InvalidAutomatonError(
                "DOT: MONA's bit-vector labels do not name their variables; pass variables=[...] in the order "
                "of the MONA program's var2 declaration"
            )
        if widths != {len(variables)}:
            raise InvalidAutomatonError(
                f"DOT: labels have {sorted(widths)} bits, but {len(variables)} variables were given"
            )
        return tuple(variables)
    seen: dict[str, None] = {}
    for _, _, label in edges:
        for name in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", label):
            if name not in ("true", "false"):
                seen.setdefault(name, None)
    if variables is not None:
        missing = [n for n in seen if n not in variables]
        if missing:
            raise InvalidAutomatonError(f"DOT: label proposition {missing[0]!r} is not among the variables given")
        return tuple(variables)
    return tuple(seen)


def _cubes(label: str, names: tuple[str, ...], mona: bool, index: dict[str, int]) -> list[tuple[int, int]]:
    if mona:  # one row per variable; several bit vectors on one edge are columns
        rows = [re.split(r"[ ,]", row) for row in _SEPARATORS.split(label)]
        if len({len(row) for row in rows}) != 1:
            raise InvalidAutomatonError(f"DOT: MONA label {label!r} has rows of different lengths")
        cubes = []
        for column in zip(*rows, strict=True):
            mask = value = 0
            for i, bit in enumerate(column):
                if bit != "X":
                    mask |= 1 << i
                    value |= (bit == "1") << i
            cubes.append((mask, value))
        return cubes

    try:
        guard = parse(label.replace("~", "!"))
    except ParseError as error:
        raise InvalidAutomatonError(f"DOT: label {label!r}: {error.reason}") from error
    found = formula_cubes(guard, index)
    if found is None:
        full = (1 << len(names)) - 1
        member = evaluate_guard(guard, index, len(names), f"DOT: label {label!r}")
        found = [(full, int(v)) for v in np.flatnonzero(member)]
    return found


def _build(states, start, shapes, edges, names, mona) -> FSA:
    number = {name: i for i, name in enumerate(states)}
    index = {name: i for i, name in enumerate(names)}
    known: dict[str, list[tuple[int, int]]] = {}
    rows = []
    for source, target, label in edges:
        if label not in known:
            known[label] = _cubes(label, names, mona, index)
        rows += [(number[source], number[target], m, v) for m, v in known[label]]
    arrays = [np.array([r[k] for r in rows], dtype=np.int64) for k in range(4)]
    table, clash = fill_table(len(states), len(names), *arrays)
    if clash is not None:
        raise InvalidAutomatonError(
            f"DOT: state {states[int(arrays[0][clash.cube])]} is not deterministic "
            f"(edges to {states[int(arrays[1][clash.cube])]} and {states[clash.other_target]})"
        )
    accepting = np.array([shapes.get(s) == "doublecircle" for s in states], dtype=bool)
    if (table < 0).any():
        table = np.vstack([table, np.full((1, table.shape[1]), len(states), dtype=np.int64)])
        table[table < 0] = len(states)
        accepting = np.append(accepting, False)
    table.setflags(write=False)
    sink = (table == np.arange(table.shape[0])[:, None]).all(axis=1)
    return build_fsa(
        DenseDelta(table), initial=number[start], accepting=accepting, sink=sink,
        propositions={n: n for n in names}, formula=None, spot_formula=None, cosafe=None, spot_version=None,
    )
