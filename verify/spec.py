"""The specification as verify uses it: a formula over the automaton's propositions.

An automaton names each proposition (``fsa.proposition_names``) and says what it stands
for (``fsa.propositions``: name -> predicate text, e.g. ``"x <= 2"`` or just ``"a"``).
Robustness of the spec on a model's proposition-robustness signals needs the spec
written over those names; on a trace file it needs each proposition's own robustness.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from tlkit.errors import InvalidAutomatonError, TraceError
from tlkit.formula import Const, Formula, Predicate, Prop, children, rebuild, subformulas
from tlkit.parser import parse
from tlkit.semantics import robustness

__all__ = ["proposition_atoms", "proposition_signals", "over_propositions", "spec_of"]


def proposition_atoms(fsa) -> dict[str, Prop | Predicate]:
    """Proposition name -> the atom it stands for (a bare name when the table is silent)."""
    table: Mapping[str, str] = getattr(fsa, "propositions", None) or {}
    out: dict[str, Prop | Predicate] = {}
    for name in fsa.proposition_names:
        text = table.get(name, name)
        atom = parse(text) if isinstance(text, str) else text
        if not isinstance(atom, (Prop, Predicate)):
            raise InvalidAutomatonError(f"proposition {name!r} stands for {text!r}, which is not a predicate")
        out[name] = atom
    return out


def over_propositions(spec: Formula, fsa) -> Formula:
    """``spec`` with every atom that an automaton proposition stands for replaced by that proposition.

    Raises:
        InvalidAutomatonError: an atom of ``spec`` that no proposition stands for.
    """
    by_atom = {atom: Prop(name) for name, atom in proposition_atoms(fsa).items()}
    by_atom.update({Prop(name): Prop(name) for name in fsa.proposition_names})
    built: dict[Formula, Formula] = {}
    for node in subformulas(spec):
        if node in built:
            continue
        if isinstance(node, Const):
            built[node] = node
        elif isinstance(node, (Prop, Predicate)):
            if node not in by_atom:
                raise InvalidAutomatonError(f"the spec's atom {node!r} is none of the automaton's propositions")
            built[node] = by_atom[node]
        else:
            built[node] = rebuild(node, (built[child] for child in children(node)))
    return built[spec]


def proposition_signals(fsa, trace: Mapping[str, object]) -> np.ndarray:
    """Robustness of every proposition at every step: ``(B, T, n_props)``.

    Raises:
        TraceError: the trace lacks a signal a proposition needs, or holds NaN/inf.
    """
    columns = []
    for name, atom in proposition_atoms(fsa).items():
        try:
            value = np.asarray(robustness(atom, trace, every_step=True), dtype=np.float64)
        except TraceError as error:
            raise TraceError(f"proposition {name!r}: {error}") from error
        columns.append(np.atleast_2d(value))
    return np.stack(columns, axis=-1)


def spec_of(fsa) -> Formula:
    """The formula an automaton was compiled from (``fsa.formula``, text or formula)."""
    for attribute in ("formula", "formula_text", "source"):
        value = getattr(fsa, attribute, None)
        if value is not None:
            return parse(value) if isinstance(value, str) else value
    raise InvalidAutomatonError("the automaton does not record the formula it was compiled from")
