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

from automata.delta import ROW_CHUNK_ENTRIES, DenseDelta, Factor, LetterDelta, ProductDelta, letter_view, spread_index
from automata.fsa import FSA, Edge, State
from automata.guards import valuation_rank

__all__ = ["bfs_order", "state_names", "build_fsa"]


def bfs_order(delta: DenseDelta | LetterDelta | ProductDelta, initial: int, n_props: int) -> np.ndarray:
    """The states reachable from ``initial``, in canonical discovery order (old ids).

    Over letters (classes of valuations), a state's successors come in the order of their
    letters' first valuations, which is the order of the successors' own first valuations;
    so rows over letters serve where there are letters, without rows over all valuations.
    A minimized product is searched through its factors' successors (:func:`_product_order`),
    never through its rows over all product letters, unless those rows are few
    (:data:`SMALL_PRODUCT_ENTRIES`): both searches give the one order.
    """
    if isinstance(delta, ProductDelta) and delta.n_states << n_props > SMALL_PRODUCT_ENTRIES:
        return _product_order(delta, initial, n_props)
    return _row_order(delta, initial, n_props)


#: A product with at most this many (state, valuation) entries is numbered by reading its rows
#: (:func:`_row_order`, under a millisecond at this size) instead of by the compiled search, whose
#: first call in a process loads it from numba's cache (20-30 ms, a tenth of ``tlkit train paper``).
SMALL_PRODUCT_ENTRIES = 1 << 20


def _row_order(delta: DenseDelta | LetterDelta | ProductDelta, initial: int, n_props: int) -> np.ndarray:
    """:func:`bfs_order` by reading states' rows over letters (or valuations) in batches."""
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


def _product_order(delta: ProductDelta, initial: int, n_props: int) -> np.ndarray:
    """:func:`bfs_order` of a minimized product, from each factor's distinct successors.

    A product state's successor on a valuation is the class of the tuple of its factors'
    successors, so its targets are the classes of the tuples in the product of the factors'
    successor sets (a few thousand where its rows have up to 2**P product letters). A
    tuple's first valuation, the one of least :func:`automata.guards.valuation_rank`
    leading there, joins each factor's first valuation to its own successor: the rank orders
    by the number of true propositions (a sum over the factors, least when each factor's
    is least), then by the propositions' order on the bits that differ, each of which one
    factor alone decides. So each target comes in the order of its least-ranked tuple,
    exactly as a search over the rows would find it (compiled: :mod:`automata.order_kernel`).
    """
    from automata.order_kernel import product_bfs

    rank = valuation_rank(n_props)
    lists = [_first_valuations(f, rank) for f in delta.factors]
    sizes = np.array([f.table.shape[0] for f in delta.factors], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes + 1)[:-1]]).astype(np.int64)
    bases = np.concatenate([[0], np.cumsum([offsets[-1] for offsets, _, _ in lists])[:-1]]).astype(np.int64)
    offsets = np.concatenate([offsets + base for (offsets, _, _), base in zip(lists, bases, strict=True)])
    direct = np.zeros(0, dtype=np.int64) if delta.direct is None else delta.direct
    return product_bfs(
        np.int64(initial), delta.representative, delta.radices.astype(np.int64), sizes, starts, offsets,
        np.concatenate([s for _, s, _ in lists]), np.concatenate([v for _, _, v in lists]), rank,
        direct, delta.codes, delta.state_of_code,
    )


def _first_valuations(factor: Factor, rank: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR arrays of each factor state's distinct successors: start offsets, successors, and
    the global valuation (over the factor's propositions alone) of least rank leading there."""
    embedded = spread_index(factor.bits)
    table = factor.table if factor.distinct is None else factor.distinct
    letters = np.arange(embedded.size, dtype=np.int64) if factor.letters is None else factor.letters
    by_rank = np.argsort(rank[embedded])
    present, where = np.unique(letters[by_rank], return_index=True)
    best = embedded[by_rank[where]]  # each letter's valuation of least rank, letters in index order
    if present.size != table.shape[1]:
        raise AssertionError("a factor letter that no valuation takes")
    columns = np.argsort(rank[best])
    n_states = table.shape[0]
    pair = (np.arange(n_states, dtype=np.int64)[:, None] * n_states + table[:, columns]).reshape(-1)
    pairs, position = np.unique(pair, return_index=True)  # the first place of each (state, successor)
    offsets = np.zeros(n_states + 1, dtype=np.int64)
    offsets[1:] = np.cumsum(np.bincount(pairs // n_states, minlength=n_states))
    return offsets, pairs % n_states, best[columns[position % table.shape[1]]]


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
