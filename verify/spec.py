"""The specification as verify uses it: a formula over the automaton's propositions.

An automaton names each proposition (``fsa.proposition_names``) and says what it stands
for (``fsa.propositions``: name -> predicate text, e.g. ``"x <= 2"`` or just ``"a"``).
Robustness of the spec on a model's proposition-robustness signals needs the spec
written over those names; on a trace file it needs each proposition's own robustness.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from automata.spec import spec_of
from automata.valuation import valuation_index
from tlkit.errors import InvalidAutomatonError, TraceError
from tlkit.formula import Const, Formula, Predicate, Prop, children, rebuild, subformulas
from tlkit.parser import parse
from tlkit.semantics import atom_holds, robustness

__all__ = ["proposition_atoms", "proposition_signals", "over_propositions", "spec_of", "Valuations"]


def proposition_atoms(fsa) -> dict[str, Prop | Predicate]:
    """Proposition name -> the atom it stands for (a bare name when the table is silent)."""
    table: Mapping[str, str] = getattr(fsa, "propositions", None) or {}
    out: dict[str, Prop | Predicate] = {}
    for name in fsa.proposition_names:
        text = table.get(name, name)
        atom = Prop(name) if text == name else parse(text) if isinstance(text, str) else text  # a name as is
        if not isinstance(atom, (Prop, Predicate)):
            raise InvalidAutomatonError(f"proposition {name!r} stands for {text!r}, which is not a predicate")
        out[name] = atom
    return out


class Valuations:
    """Proposition robustness -> valuation indices, with each atom's own truth at robustness 0.

    A proposition holds iff its robustness is > 0, except an atom that stands for a non-strict
    predicate (``x <= 3``, ``x >= 3``), which holds at 0 too: ``x <= 3`` holds at ``x = 3``, as
    :func:`tlkit.satisfies`, Spot and the automaton's formula read it. Bit ``i`` of a valuation
    is ``fsa.proposition_names[i]``.
    """

    def __init__(self, fsa) -> None:
        atoms = proposition_atoms(fsa)
        flags = []
        for name in fsa.proposition_names:
            atom = atoms[name]
            flags.append(isinstance(atom, Predicate) and not atom.strict)
        self.inclusive = np.asarray(flags, dtype=np.bool_)

    def holds(self, robustness: np.ndarray) -> np.ndarray:
        """``(..., n_props)`` bool: which propositions hold."""
        return atom_holds(np.asarray(robustness), self.inclusive)

    def __call__(self, robustness: np.ndarray) -> np.ndarray:
        """``(...)`` int64 valuation indices of robustness ``(..., n_props)``."""
        return valuation_index(self.holds(robustness))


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
    if not columns:  # a spec without propositions (true, false): the trace still gives the shape
        steps = np.atleast_2d(np.asarray(robustness(Const(True), trace, every_step=True), dtype=np.float64))
        return np.zeros(steps.shape + (0,))
    return np.stack(columns, axis=-1)
