"""A spec, however it is given: formula text, a parsed formula, an automaton, or an FSA file.

:func:`load_spec` is the one place that decides what a spec argument is and turns it into the
formula and its automaton; scenarios, verify's trace and environment checks and the commands
all go through it.

Example:
    >>> from tlkit.printer import to_text
    >>> formula, fsa = load_spec("F a & F b")
    >>> to_text(formula), fsa.n_states
    ('F a & F b', 4)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from automata.json_format import load
from automata.translation import translate
from tlkit.errors import InvalidAutomatonError
from tlkit.formula import Formula
from tlkit.parser import parse

__all__ = ["load_spec", "spec_of"]


def spec_of(fsa: Any) -> Formula:
    """The formula an automaton was compiled from (``fsa.formula``, text or formula)."""
    for attribute in ("formula", "formula_text", "source"):
        value = getattr(fsa, attribute, None)
        if value is not None:
            return parse(value) if isinstance(value, str) else value
    raise InvalidAutomatonError("the automaton does not record the formula it was compiled from")


def load_spec(spec: Any) -> tuple[Formula, Any]:
    """``(formula, automaton)`` of ``spec``.

    ``spec`` is a path (``os.PathLike``: always an FSA file), a string (an FSA file when it ends
    in ``.json`` or names an existing file, else formula text, parsed), a parsed formula
    (translated: the automaton records the formula's canonical text), or an automaton (its
    recorded formula, :func:`spec_of`). A scenario's formula is translated as written
    (:func:`automata.translate` of the text, or :func:`automata.load` of its ``spec.file``: the
    scenario says which), since its runs record that automaton's hash.

    Raises:
        InvalidAutomatonError: an FSA file that does not exist or is malformed, or an automaton
            that does not record its formula.
        ParseError, TranslationError, AutomatonTooLargeError: as :func:`automata.translate`.
    """
    if isinstance(spec, str | os.PathLike):
        path = Path(spec)
        if not isinstance(spec, str) or spec.endswith(".json") or path.is_file():
            if not path.is_file():
                raise InvalidAutomatonError(f"FSA file not found: {spec}")
            fsa = load(path)
            return spec_of(fsa), fsa
        spec = parse(spec)
    if isinstance(spec, Formula):
        return spec, translate(spec)
    return spec_of(spec), spec
