"""HOA (Hanoi Omega-Automata format) both ways, in linear time.

HOA has no finite-word acceptance, so the file uses Spot's state-based Buchi encoding
with the convention **final = states marked {0}** (what Spot's ``to_finite`` writes),
stated in a comment and in an optional ``tlkit-acceptance`` header. The formula goes in
``name:``; the formula sent to Spot, the Spot version and the predicate behind each
renamed proposition go in optional headers (``tlkit-spot-formula``,
``tlkit-spot-version``, ``tlkit-proposition: "p0" "x <= 3"``), which other HOA readers
ignore. The text is printed and parsed by :mod:`automata.hoa_text`; Spot reads only
bodies in shapes that module leaves to it. Reading renumbers the states canonically
(:mod:`automata.canonical`), so ``from_hoa(fsa.to_hoa()) == fsa``.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import numpy as np

from automata import hoa_text, spot_backend
from automata.canonical import build_fsa
from automata.delta import DenseDelta, LetterDelta
from automata.tables import compact
from tlkit.errors import ParseError
from tlkit.normal import is_cosafe
from tlkit.parser import parse

if TYPE_CHECKING:
    from automata.fsa import FSA

__all__ = ["to_hoa", "from_hoa", "DEFAULT_MAX_HOA_STATES"]

_STRING = r'"((?:[^"\\]|\\.)*)"'
_PROPOSITION = re.compile(rf"^tlkit-proposition:\s*{_STRING}\s+{_STRING}\s*$", re.MULTILINE)
_SPOT_FORMULA = re.compile(rf"^tlkit-spot-formula:\s*{_STRING}\s*$", re.MULTILINE)
_SPOT_VERSION = re.compile(rf"^tlkit-spot-version:\s*{_STRING}\s*$", re.MULTILINE)
#: Largest table a HOA file may describe (states x valuations).
MAX_HOA_ENTRIES = 1 << 26
#: Default limit on the states of a HOA file read.
DEFAULT_MAX_HOA_STATES = 1_000_000


def _unescape(text: str) -> str:
    return re.sub(r"\\(.)", r"\1", text)


def to_hoa(fsa: FSA) -> str:
    """The automaton as HOA text; final states carry the acceptance mark ``{0}``."""
    headers: list[tuple[str, tuple[str, ...]]] = []
    if fsa.spot_formula is not None:
        headers.append(("tlkit-spot-formula", (fsa.spot_formula,)))
    if fsa.spot_version is not None:
        headers.append(("tlkit-spot-version", (fsa.spot_version,)))
    headers += [("tlkit-proposition", (name, text)) for name, text in fsa.propositions.items() if name != text]
    return hoa_text.write_hoa(
        fsa.proposition_names,
        [s.name for s in fsa.states],
        fsa.initial,
        [s.accepting for s in fsa.states],
        fsa.edge_arrays(),
        title=fsa.formula,
        headers=headers,
    )


def from_hoa(text: str, *, max_states: int = DEFAULT_MAX_HOA_STATES, marks: str | None = None) -> FSA:
    """Read a deterministic finite automaton from HOA (v1 or v1.1); final states are those marked ``{0}``.

    The acceptance condition must be ``Acceptance: 1 Inf(0)``, and the file must say that its
    marks are final states of a finite-word automaton: tlkit's files do (a
    ``tlkit-acceptance`` header); for another tool's (Spot's ``to_finite``), say so with
    ``marks="final"``, since to Spot and most tools the same header is Buchi acceptance on
    infinite words, another language. The formula is taken from ``name:`` when it parses
    as a tlkit formula. Missing transitions go to an added rejecting state (unless the
    header claims ``properties: complete``); unreachable states are dropped.

    Raises:
        InvalidAutomatonError: not HOA, several or universal initial states, another
            acceptance condition or marks of unknown meaning, an ``AP:`` count its names
            contradict, no ``--END--`` (truncated), not deterministic, or not state-based.
        AutomatonTooLargeError: more than ``max_states`` states.
    """
    header, body = hoa_text.read_header(text, marks=marks)
    letters: np.ndarray | None
    found = hoa_text.read_body(header, body, max_states=max_states, max_entries=MAX_HOA_ENTRIES)
    if found is None:
        parsed = spot_backend.read_hoa(text, max_entries=MAX_HOA_ENTRIES)
        names, accepting, initial = parsed.names, parsed.block.accepting, parsed.block.initial
        table, letters = parsed.block.letter_table, parsed.block.letters
    else:
        (table, letters, accepting), names, initial = found, header.names, header.initial
    head = text.split("--BODY--", 1)[0]
    table, accepting = _complete(table, accepting)
    if letters is not None:
        table, letters = compact(table, letters)
    predicates = {_unescape(n): _unescape(p) for n, p in _PROPOSITION.findall(head)}
    spot_formula, spot_version = _SPOT_FORMULA.search(head), _SPOT_VERSION.search(head)
    formula, cosafe = _formula(header.title)
    table.setflags(write=False)
    sink = (table == np.arange(table.shape[0])[:, None]).all(axis=1)
    return build_fsa(
        DenseDelta(table) if letters is None else LetterDelta(table, letters),
        initial=initial,
        accepting=accepting,
        sink=sink,
        propositions={name: predicates.get(name, name) for name in names},
        formula=formula,
        spot_formula=_unescape(spot_formula.group(1)) if spot_formula else None,
        cosafe=cosafe,
        spot_version=_unescape(spot_version.group(1)) if spot_version else None,
    )


def _complete(table: np.ndarray, accepting: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Send missing transitions (-1) to an added rejecting state."""
    if not (table < 0).any():
        return table, np.asarray(accepting, dtype=bool)
    n = table.shape[0]
    table = np.vstack([table, np.full((1, table.shape[1]), n, dtype=np.int64)])
    table[table < 0] = n
    return table, np.append(np.asarray(accepting, dtype=bool), False)


def _formula(title: str | None) -> tuple[str | None, bool | None]:
    if not title:
        return None, None
    try:
        return title, is_cosafe(parse(title))
    except ParseError:
        return None, None
