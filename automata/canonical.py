"""Canonical numbering and names: breadth-first from the initial state, in the paper's style.

States are numbered in the order a breadth-first search discovers them, a state's
successors taken by their first valuation in :func:`automata.guards.valuation_order`
(fewest true propositions first). Equal automata therefore come out identical whichever
way they were built. Names: ``q0`` for the initial state, ``qf`` for the accepting sink,
``trap`` for the rejecting sink, ``q1, q2, ...`` for the rest in numbering order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from automata.delta import ROW_CHUNK_ENTRIES, DenseDelta, LetterDelta, ProductDelta, letter_view
from automata.fsa import FSA, Edge, State
from automata.guards import valuation_rank

__all__ = ["bfs_order", "state_names", "build_fsa"]


def bfs_order(delta: DenseDelta | LetterDelta | ProductDelta, initial: int, n_props: int) -> np.ndarray:
    """The states reachable from ``initial``, in canonical discovery order (old ids).

    Over letters (classes of valuations), a state's successors come in the order of their
    letters' first valuations, which is the order of the successors' own first valuations;
    so rows over letters serve where there are letters, without rows over all valuations.
    """
    letters, rows = _letter_view(delta)
    first = np.full(int(letters.max(initial=0)) + 1, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(first, letters, valuation_rank(n_props))
    order = np.argsort(first)
    n = delta.n_states
    seen = np.zeros(n, dtype=bool)
    seen[initial] = True
    queue = [initial]
    head = 0
    chunk = max(1, ROW_CHUNK_ENTRIES // order.size)
    while head < len(queue) and len(queue) < n:
        batch = np.array(queue[head:head + chunk], dtype=np.int64)
        head += batch.size
        found = _first_seen(rows(batch)[:, order])
        found = found[~seen[found]]
        seen[found] = True
        queue.extend(found.tolist())
    return np.array(queue, dtype=np.int64)


def _first_seen(block: np.ndarray) -> np.ndarray:
    """The distinct entries of ``block`` in reading order (row by row, left to right), each
    once, at its first place: what appending each row's new targets one by one gives."""
    by_target = np.argsort(block, axis=1, kind="stable")
    ordered = np.take_along_axis(block, by_target, axis=1)
    new = np.ones(block.shape, dtype=bool)
    new[:, 1:] = ordered[:, 1:] != ordered[:, :-1]
    row, column = np.nonzero(new)
    place = row * block.shape[1] + by_target[row, column]  # the stable sort keeps each target's first column
    targets = ordered[row, column]
    distinct, first = np.unique(targets, return_index=True)
    return distinct[np.argsort(place[first])]


def _letter_view(delta: DenseDelta | LetterDelta | ProductDelta) -> tuple[np.ndarray, Callable]:
    """The letter of each valuation and a function giving states' rows over letters."""
    letters, rows = letter_view(delta)
    if letters is None:
        width = delta.table.shape[1] if isinstance(delta, DenseDelta) else 1 << delta.n_props
        letters = np.arange(width, dtype=np.int64)
    return letters, rows


def state_names(accepting: np.ndarray, sink: np.ndarray) -> tuple[list[str], int | None]:
    """Names in the paper's style for states in canonical order; also the trap's id."""
    names, counter = [], 0
    qf = trap = None
    for q in range(accepting.size):
        if q > 0 and sink[q] and accepting[q] and qf is None:
            qf = q
            names.append("qf")
        elif q > 0 and sink[q] and not accepting[q] and trap is None:
            trap = q
            names.append("trap")
        else:
            names.append(f"q{counter}")
            counter += 1
    if trap is None and sink[0] and not accepting[0]:
        trap = 0  # an unsatisfiable formula: the initial state q0 is the trap
    return names, trap


def build_fsa(
    delta: DenseDelta | LetterDelta | ProductDelta,
    *,
    initial: int,
    accepting: np.ndarray,
    sink: np.ndarray,
    propositions: Mapping[str, str],
    formula: str | None,
    spot_formula: str | None,
    cosafe: bool | None,
    spot_version: str | None,
    given_edges: tuple[Edge, ...] | None = None,
) -> FSA:
    """Renumber ``delta`` canonically (dropping unreachable states) and wrap it as an FSA."""
    old = bfs_order(delta, initial, len(propositions))
    delta = delta.relabel(old)
    accepting, sink = np.asarray(accepting)[old], np.asarray(sink)[old]
    names, trap = state_names(accepting, sink)
    states = tuple(
        State(q, names[q], q == 0, bool(accepting[q]), q == trap) for q in range(len(names))
    )
    return FSA(
        formula, spot_formula, propositions, states, cosafe, spot_version,
        frozenset(np.flatnonzero(sink).tolist()), delta, given_edges,
    )
