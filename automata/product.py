"""The product of DFAs over disjoint propositions, minimized without tabulating it.

The conjunction ``phi_1 & ... & phi_m`` of formulas over disjoint propositions is
accepted by the synchronous product of their DFAs. Its transition function on a global
valuation factors into one local valuation per group, so the product is explored and
minimized group by group (a quasi-reduced multi-valued decision diagram whose levels are
the groups), never over all ``2**P`` valuations at once:

* reachable tuples: breadth-first, expanding one group's coordinate at a time and
  de-duplicating in between;
* minimization: Moore's partition refinement. The signature of a tuple, the function
  from valuations to classes of successors, is given a canonical integer bottom-up: at
  level ``j`` a node is a tuple whose first ``j`` coordinates are already successors; its
  value is the vector, over group ``j``'s letters, of its children's values.

Moore's algorithm needs as many rounds as the longest shortest distinguishing word, which
is 1 or 2 for typical task formulas (``F a1 & ... & F a12``: 3 rounds).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from automata.delta import Factor, ProductDelta
from automata.worker import DEFAULT_MEMORY_LIMIT, available_memory
from tlkit.errors import AutomatonTooLargeError
from tlkit.units import format_bytes

__all__ = ["ProductResult", "minimal_product", "CodeOverflow"]

#: Refuse intermediate level tables larger than this (entries).
_LEVEL_BUDGET = 1 << 27
#: Bytes a step needs per entry of the table it makes: the int64 table, and the copies and
#: index arrays ``np.unique(..., return_inverse=True)`` makes while sorting it (measured peak: 5-6).
_BYTES_PER_ENTRY = 8 * 6


def _check_memory(entries: int, kept: int, budget: int, what: str) -> None:
    """Refuse, before it is allocated, a table of ``entries`` made beside ``kept`` bytes already held."""
    needed = entries * _BYTES_PER_ENTRY + kept
    if needed > budget:
        raise AutomatonTooLargeError(
            f"the product needs about {format_bytes(needed)} {what}, over the memory limit of "
            f"{format_bytes(budget)} (memory_limit)"
        )


class CodeOverflow(Exception):
    """The tuples cannot be coded in 63 bits; the caller translates monolithically."""


@dataclass(frozen=True, slots=True, eq=False)
class ProductResult:
    """A minimized product: its transition function and per-state flags (arbitrary order)."""

    delta: ProductDelta
    accepting: np.ndarray
    sink: np.ndarray
    initial: int
    reachable_tuples: int


def minimal_product(
    factors: Sequence[Factor],
    accepting: Sequence[np.ndarray],
    initial: Sequence[int],
    n_props: int,
    *,
    max_states: int,
    memory_limit: int = DEFAULT_MEMORY_LIMIT,
) -> ProductResult:
    """Build and minimize the product of complete DFAs over disjoint propositions.

    Args:
        factors: each group's table over its own propositions.
        accepting: each group's final states.
        initial: each group's initial state.
        n_props: number of propositions in all.
        max_states: limit on the minimal automaton (and, times 8, on reachable tuples).
        memory_limit: bytes the product's tables may take (lowered to what the process's own
            address-space limit leaves); each table is checked before it is made.

    Raises:
        CodeOverflow: the product of the groups' sizes does not fit in 63 bits.
        AutomatonTooLargeError: over the limits.
    """
    sizes = [f.table.shape[0] for f in factors]
    radices = _radices(sizes)
    start = int(sum(int(s) * int(r) for s, r in zip(initial, radices, strict=True)))
    budget = available_memory(memory_limit)
    tuples = _reachable(factors, radices, start, tuple_limit=8 * max_states, budget=budget)
    final = np.ones(tuples.size, dtype=bool)
    for j, size in enumerate(sizes):
        final &= accepting[j][(tuples // radices[j]) % size]
    # Letters that act alike, once: a group's distinct columns, given or found by sorting.
    tables = [np.unique(f.table, axis=1) if f.distinct is None else f.distinct for f in factors]
    children, last = _levels(tuples, tables, radices, budget)
    classes = _refine(final.astype(np.int64), children, last)
    n_classes = int(classes.max()) + 1
    if n_classes > max_states:
        raise AutomatonTooLargeError(
            f"the automaton has {n_classes:,} states, over the limit of {max_states:,} (max_states)"
        )
    sink = _sinks(classes, children, last, n_classes)
    first = np.unique(classes, return_index=True)[1]
    direct = ProductDelta.direct_lookup(tuples, classes, radices, sizes)
    delta = ProductDelta(tuple(factors), radices, tuples, classes, tuples[first], n_props, direct)
    class_final = np.zeros(n_classes, dtype=bool)
    class_final[classes] = final
    start_class = int(classes[np.searchsorted(tuples, start)])
    return ProductResult(delta, class_final, sink, start_class, int(tuples.size))


def _radices(sizes: Sequence[int]) -> np.ndarray:
    radices, weight = [], 1
    for size in sizes:
        radices.append(weight)
        weight *= int(size)
        if weight >= 1 << 62:
            raise CodeOverflow(f"product of {len(sizes)} groups is too large to code")
    return np.array(radices, dtype=np.int64)


def _successor_lists(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR arrays (start offsets, successor states) of each state's distinct successors."""
    lists = [np.unique(row) for row in table]
    offsets = np.zeros(len(lists) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(x) for x in lists])
    return offsets, np.concatenate(lists).astype(np.int64)


def _expand(codes: np.ndarray, radix: int, size: int, offsets: np.ndarray, succ: np.ndarray,
            budget: int) -> np.ndarray:
    """Replace one coordinate of every code by each of its distinct successors."""
    here = (codes // radix) % size
    degree = offsets[here + 1] - offsets[here]
    _check_memory(int(degree.sum()), 0, budget, "to explore the reachable states")
    owner = np.repeat(np.arange(codes.size), degree)
    within = np.arange(owner.size) - np.repeat(np.cumsum(degree) - degree, degree)
    new = succ[offsets[here][owner] + within]
    return np.unique(codes[owner] + (new - here[owner]) * radix)


def _reachable(factors: Sequence[Factor], radices: np.ndarray, start: int, *, tuple_limit: int,
               budget: int) -> np.ndarray:
    csr = [_successor_lists(f.table) for f in factors]
    seen = np.array([start], dtype=np.int64)
    frontier = seen
    while frontier.size:
        keys = frontier
        for j, factor in enumerate(factors):
            keys = _expand(keys, int(radices[j]), factor.table.shape[0], *csr[j], budget)
        frontier = np.setdiff1d(keys, seen, assume_unique=True)
        seen = np.union1d(seen, frontier)
        if seen.size > tuple_limit:
            raise AutomatonTooLargeError(
                f"the product of {len(factors)} conjunct automata has more than {tuple_limit:,} "
                f"reachable states before minimization (limit: 8 x max_states)"
            )
    return seen


def _levels(tuples: np.ndarray, tables: Sequence[np.ndarray], radices: np.ndarray, budget: int):
    """Child indices of every level, and the position in ``tuples`` of the last level."""
    keys = tuples
    children: list[np.ndarray] = []
    for j, table in enumerate(tables):
        # the levels kept so far, and Moore's rounds over them later, live beside this one
        _check_memory(keys.size * table.shape[1], 2 * sum(c.nbytes for c in children), budget, "to minimize")
        here = (keys // radices[j]) % table.shape[0]
        child = keys[:, None] + (table[here] - here[:, None]) * radices[j]
        if child.size > _LEVEL_BUDGET:
            raise AutomatonTooLargeError(
                f"the product needs a level table of {child.size:,} entries to minimize (limit {_LEVEL_BUDGET:,})"
            )
        keys, inverse = np.unique(child, return_inverse=True)
        children.append(inverse.reshape(child.shape))
    last = np.searchsorted(tuples, keys)
    if not np.array_equal(tuples[np.minimum(last, tuples.size - 1)], keys):
        raise AssertionError("successor tuples outside the reachable set")
    return children, last


def _row_ids(matrix: np.ndarray) -> np.ndarray:
    """Dense ids 0..k-1 of the distinct rows of an integer matrix."""
    ids = np.unique(matrix[:, 0], return_inverse=True)[1]
    for c in range(1, matrix.shape[1]):
        column = matrix[:, c]
        ids = np.unique(ids * (int(column.max()) + 1) + column, return_inverse=True)[1]
    return ids.reshape(-1)


def _refine(classes: np.ndarray, children: list[np.ndarray], last: np.ndarray) -> np.ndarray:
    classes = _row_ids(classes[:, None])
    count = int(classes.max()) + 1
    while True:
        values = classes[last]
        for child in reversed(children):
            values = _row_ids(values[child])
        refined = _row_ids(np.stack([classes, values], axis=1))
        refined_count = int(refined.max()) + 1
        if refined_count == count:
            return classes
        classes, count = refined, refined_count


def _sinks(classes: np.ndarray, children: list[np.ndarray], last: np.ndarray, n_classes: int) -> np.ndarray:
    """Per class: whether every valuation leads back to the class itself."""
    low = high = classes[last]
    for child in reversed(children):
        low, high = low[child].min(axis=1), high[child].max(axis=1)
    member_sink = (low == classes) & (high == classes)
    sink = np.zeros(n_classes, dtype=bool)
    sink[classes] = member_sink
    return sink
