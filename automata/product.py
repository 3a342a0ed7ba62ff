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

The second half builds sub-formulas' DFAs over *shared* propositions, each kept over its
letters (:class:`LetterDFA`): :func:`boolean_product` for the Boolean connectives,
:func:`next_dfa` and :func:`until_dfa` for the temporal operators, each result minimized.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from automata.delta import Factor, ProductDelta, local_index
from automata.worker import DEFAULT_MEMORY_LIMIT, available_memory
from tlkit.errors import AutomatonTooLargeError
from tlkit.units import format_bytes

__all__ = ["ProductResult", "minimal_product", "CodeOverflow", "LetterDFA", "letter_dfa", "boolean_product", "OPERATORS",
           "rejecting_empty_word", "with_empty_word", "next_dfa", "until_dfa", "MAX_UNTIL_STATES"]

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
        max_states: limit on the minimal automaton, times 8 on reachable tuples (the minimal
            automaton's own size is the caller's to check: :func:`automata.worker.check_states`).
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
    """Dense ids 0..k-1 of the distinct rows of a non-negative integer matrix.

    Rows are compared as raw bytes in the narrowest integer type that holds them (one sort
    of ``n`` keys, 15x faster than sorting column by column on 1,024 columns); the ids'
    order is arbitrary.
    """
    if matrix.shape[1] == 1:
        return np.unique(matrix[:, 0], return_inverse=True)[1].reshape(-1)
    top = int(matrix.max(initial=0))
    narrow = np.uint8 if top < 1 << 8 else np.uint16 if top < 1 << 16 else np.uint32 if top < 1 << 32 else np.int64
    rows = np.ascontiguousarray(matrix, dtype=narrow)
    keys = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).reshape(-1)
    return np.unique(keys, return_inverse=True)[1].reshape(-1)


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


# --- Boolean combinations over shared propositions --------------------------------------------
#
# ``phi op psi`` for any Boolean ``op``, whatever propositions the two sides share: the product
# of their minimal complete DFAs over the union of their propositions, minimized at once. Each
# side's transitions are kept over its letters (classes of valuations its guards treat alike),
# so a product's letters are the distinct pairs of the sides' letters that some valuation of
# the union takes, usually far fewer than the valuations. Complement is free on a complete DFA.


@dataclass(frozen=True, slots=True, eq=False)
class LetterDFA:
    """A minimal complete DFA over some propositions, transitions given per letter.

    Attributes:
        bits: the propositions it reads (global indices, ascending); others do not matter.
        table: ``(n_states, n_letters)`` int64 next states.
        letters: ``(2**len(bits),)`` the letter of each valuation of ``bits`` (bit ``k`` of
            the index is proposition ``bits[k]``); every letter occurs.
        accepting: ``(n_states,)`` final states.
        initial: the initial state.
    """

    bits: tuple[int, ...]
    table: np.ndarray
    letters: np.ndarray
    accepting: np.ndarray
    initial: int

    @property
    def n_states(self) -> int:
        return int(self.table.shape[0])

    def complement(self) -> LetterDFA:
        return LetterDFA(self.bits, self.table, self.letters, ~self.accepting, self.initial)

    def global_letters(self, n_props: int) -> np.ndarray:
        """The letter of each valuation of all ``n_props`` propositions."""
        return self.letters[local_index(np.arange(1 << n_props, dtype=np.int64), self.bits)]


#: The Boolean operators :func:`boolean_product` combines, as functions of the two sides' finality.
OPERATORS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "and": np.logical_and,
    "or": np.logical_or,
    "iff": np.equal,
    "implies": lambda a, b: ~a | b,
}


def letter_dfa(bits: Sequence[int], table: np.ndarray, letters: np.ndarray, accepting: np.ndarray,
               initial: int) -> LetterDFA:
    """A complete DFA (not necessarily minimal) as a minimal :class:`LetterDFA`."""
    return _reduced(tuple(bits), *_minimize(np.asarray(table, dtype=np.int64), np.asarray(accepting, dtype=bool),
                                           int(initial)), np.asarray(letters, dtype=np.int64))


def boolean_product(a: LetterDFA, b: LetterDFA, operator: str, *, max_states: int,
                    memory_limit: int = DEFAULT_MEMORY_LIMIT) -> LetterDFA:
    """The minimal DFA of ``a operator b`` (``operator`` one of :data:`OPERATORS`).

    Raises:
        AutomatonTooLargeError: more than ``8 * max_states`` reachable pairs, or tables over
            the memory limit (checked before they are made).
    """
    budget = available_memory(memory_limit)
    bits, pair_a, pair_b, letters = _pair_letters(a, b, budget)
    step_a, step_b = a.table[:, pair_a], b.table[:, pair_b]
    pairs = _reachable_pairs(step_a, step_b, a.initial * b.n_states + b.initial, b.n_states,
                             tuple_limit=8 * max_states, budget=budget)
    _check_memory(pairs.size * pair_a.size, 0, budget, "to minimize")
    left, right = pairs // b.n_states, pairs % b.n_states
    targets = step_a[left] * b.n_states + step_b[right]
    table = _index_of(pairs, targets, a.n_states * b.n_states)
    accepting = OPERATORS[operator](a.accepting[left], b.accepting[right])
    start = int(np.searchsorted(pairs, a.initial * b.n_states + b.initial))
    return _reduced(bits, *_minimize(table, accepting, start), letters)


def _pair_letters(a: LetterDFA, b: LetterDFA, budget: int):
    """The union's propositions, the two sides' letter of each product letter, and the
    product letter of each valuation of the union."""
    bits = tuple(sorted(set(a.bits) | set(b.bits)))
    _check_memory(3 << len(bits), 0, budget, f"to tabulate the letters of {len(bits)} propositions")
    width = int(b.table.shape[1])
    pair = (_spread(a.letters, a.bits, bits) * width + _spread(b.letters, b.bits, bits)).reshape(-1)
    space = int(a.table.shape[1]) * width
    if space <= 1 << 24:  # rank the pairs that occur through a flat array: no sort
        used = np.zeros(space, dtype=bool)
        used[pair] = True
        codes = np.flatnonzero(used)
        rank = np.cumsum(used) - 1
        letters = rank[pair]
    else:
        codes, letters = np.unique(pair, return_inverse=True)
    return bits, codes // width, codes % width, letters.reshape(-1).astype(np.int64)


def _spread(letters: np.ndarray, own: Sequence[int], bits: Sequence[int]) -> np.ndarray:
    """``letters`` over the valuations of ``own`` as a broadcastable array over those of
    ``bits`` (a superset): one axis per proposition, the last one bit 0 (C order)."""
    shape = [2 if bit in own else 1 for bit in reversed(bits)]
    return letters.reshape(shape)


def _reachable_pairs(step_a: np.ndarray, step_b: np.ndarray, start: int, n_b: int, *, tuple_limit: int,
                     budget: int) -> np.ndarray:
    """Sorted codes ``a * n_b + b`` of the pairs reachable from ``start``."""
    space = step_a.shape[0] * n_b
    flat = space <= 1 << 26
    seen_mask = np.zeros(space if flat else 0, dtype=bool)
    seen = np.array([start], dtype=np.int64)
    if flat:
        seen_mask[start] = True
    frontier, count = seen, 1
    while frontier.size:
        _check_memory(frontier.size * step_a.shape[1], seen.nbytes, budget, "to explore the reachable states")
        targets = np.unique(step_a[frontier // n_b] * n_b + step_b[frontier % n_b])
        if flat:
            frontier = targets[~seen_mask[targets]]
            seen_mask[frontier] = True
        else:
            frontier = np.setdiff1d(targets, seen, assume_unique=True)
            seen = np.union1d(seen, frontier)
        count += frontier.size
        if count > tuple_limit:
            raise AutomatonTooLargeError(
                f"the product of two sub-formulas' automata has more than {tuple_limit:,} reachable states "
                f"before minimization (limit: 8 x max_states)"
            )
    return np.flatnonzero(seen_mask) if flat else seen


def _index_of(sorted_codes: np.ndarray, codes: np.ndarray, space: int) -> np.ndarray:
    if space <= 1 << 26:
        direct = np.full(space, -1, dtype=np.int64)
        direct[sorted_codes] = np.arange(sorted_codes.size)
        return direct[codes]
    return np.searchsorted(sorted_codes, codes)


def _minimize(table: np.ndarray, accepting: np.ndarray, initial: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Moore's partition refinement of a complete DFA whose states are all reachable:
    the quotient's table, final states and initial state."""
    classes = accepting.astype(np.int64)
    if classes.size and not classes.all():
        classes = np.unique(classes, return_inverse=True)[1].reshape(-1)
    else:
        classes = np.zeros(classes.size, dtype=np.int64)
    count = int(classes.max(initial=-1)) + 1
    while True:
        signature = np.concatenate([classes[:, None], classes[table]], axis=1)
        refined = _row_ids(signature) if signature.shape[1] > 1 else classes
        refined_count = int(refined.max(initial=-1)) + 1
        if refined_count == count:
            break
        classes, count = refined, refined_count
    first = np.unique(classes, return_index=True)[1]
    return classes[table[first]], accepting[first], int(classes[initial])


def _reduced(bits: tuple[int, ...], table: np.ndarray, accepting: np.ndarray, initial: int,
             letters: np.ndarray) -> LetterDFA:
    """Merge letters that act alike and drop the propositions no letter depends on."""
    ids = _row_ids(table.T)
    first = np.unique(ids, return_index=True)[1]
    columns = np.ascontiguousarray(table[:, first])
    letters = ids[letters]
    kept = list(bits)
    if columns.shape[1] == 1:
        letters, kept = np.zeros(1, dtype=np.int64), []
    else:
        for k in reversed(range(len(bits))):
            halves = letters.reshape(-1, 2, 1 << k)
            if np.array_equal(halves[:, 0], halves[:, 1]):
                letters = np.ascontiguousarray(halves[:, 0]).reshape(-1)
                del kept[k]
    columns.setflags(write=False)
    return LetterDFA(tuple(kept), columns, letters, accepting, initial)


def rejecting_empty_word(dfa: LetterDFA) -> LetterDFA:
    """The minimal DFA of the same non-empty words that rejects the empty one.

    LTLf has no empty trace, and Spot's DFAs reject it; a complement or a product may make
    the initial state final. Then the initial state gets a non-final copy (its own row),
    which becomes the initial state, and the result is minimized again.
    """
    return with_empty_word(dfa, False)


def with_empty_word(dfa: LetterDFA, accepted: bool) -> LetterDFA:
    """The minimal DFA of the same non-empty words, accepting the empty word iff ``accepted``."""
    if bool(dfa.accepting[dfa.initial]) == accepted:
        return dfa
    n = dfa.n_states
    table = np.concatenate([dfa.table, dfa.table[dfa.initial][None, :]])
    accepting = np.concatenate([dfa.accepting, [accepted]])
    return _trimmed(dfa.bits, table, accepting, n, dfa.letters)


def _trimmed(bits: tuple[int, ...], table: np.ndarray, accepting: np.ndarray, initial: int,
             letters: np.ndarray) -> LetterDFA:
    """The minimal DFA of the part of a complete DFA reachable from ``initial``."""
    reached = np.zeros(table.shape[0], dtype=bool)
    reached[initial] = True
    frontier = np.array([initial])
    while frontier.size:
        targets = np.unique(table[frontier])
        frontier = targets[~reached[targets]]
        reached[frontier] = True
    kept = np.flatnonzero(reached)
    new_of_old = np.cumsum(reached) - 1
    return _reduced(bits, *_minimize(new_of_old[table[kept]], accepting[kept], int(new_of_old[initial])), letters)


def _inclusion(dfa: LetterDFA) -> list[int]:
    """Per state ``s``, the bits of the other states ``t`` whose language strictly contains
    or equals ``s``'s (``L(s) <= L(t)``, for ``t != s``): a run in ``s`` beside one in ``t`` adds nothing.

    The greatest fixpoint of: ``(s, t)`` holds if ``s`` final implies ``t`` final, and every
    letter leads to a pair that holds.
    """
    n = dfa.n_states
    holds = ~(dfa.accepting[:, None] & ~dfa.accepting[None, :])
    while True:
        refined = holds & holds[dfa.table[:, None, :], dfa.table[None, :, :]].all(axis=2)
        if np.array_equal(refined, holds):
            break
        holds = refined
    np.fill_diagonal(holds, False)
    weights = np.int64(1) << np.arange(n, dtype=np.int64)
    return [int(np.sum(weights[holds[s]])) for s in range(n)]


def _maximal(subset: int, covers: list[int]) -> int:
    """``subset`` without the states whose language another member's contains (minimal DFAs:
    two states never have equal languages, so no pair removes each other)."""
    kept, members = subset, subset
    while members:
        low = members & -members
        if covers[low.bit_length() - 1] & subset:
            kept &= ~low
        members ^= low
    return kept


# --- Temporal operators over a sub-formula's DFA ------------------------------------------------
#
# Words are finite traces; the DFA of ``phi`` read from position ``i`` decides ``w[i:] |= phi``
# (a non-empty suffix, so its initial state's finality never matters here).


def next_dfa(dfa: LetterDFA, *, strong: bool) -> LetterDFA:
    """``X phi`` (strong: a next step exists and satisfies phi) or ``WX phi`` (weak: or there is none)."""
    inner = with_empty_word(dfa, not strong)
    fresh = np.full((1, inner.table.shape[1]), inner.initial, dtype=np.int64)
    table = np.concatenate([inner.table, fresh])
    accepting = np.concatenate([inner.accepting, [False]])
    return _trimmed(inner.bits, table, accepting, inner.n_states, inner.letters)


#: The subset construction of :func:`until_dfa` tracks sets of the operand's states as bits of an
#: int64, beside one bit for whether the left side held so far.
MAX_UNTIL_STATES = 61


def until_dfa(hold: np.ndarray, hold_bits: Sequence[int], dfa: LetterDFA, *, max_states: int,
              memory_limit: int = DEFAULT_MEMORY_LIMIT) -> LetterDFA:
    """``psi U phi`` for a propositional ``psi``, given by its truth value ``hold`` on each
    valuation of ``hold_bits``: phi at some step, psi at every step before it.

    Deterministic by a subset construction: a state is whether psi held at every step so far,
    and the set of phi's states reached by runs started at each step where it did (as bits).
    Final: some run is in a final state of phi.

    Raises:
        ValueError: phi's DFA has more than :data:`MAX_UNTIL_STATES` states (the caller asks Spot).
        AutomatonTooLargeError: more than ``8 * max_states`` subsets.
    """
    if dfa.n_states > MAX_UNTIL_STATES:
        raise ValueError(f"until over {dfa.n_states} states")
    budget = available_memory(memory_limit)
    gate = LetterDFA(tuple(hold_bits), np.zeros((1, 2), dtype=np.int64), hold.astype(np.int64),
                     np.zeros(1, dtype=bool), 0)
    bits, holds, own, letters = _pair_letters(gate, dfa, budget)
    step = dfa.table[:, own]  # (states of phi, product letters)
    # runs in the rejecting sink are dropped; a run in the accepting sink accepts for good, so
    # the subset becomes that sink alone and stops starting runs
    loops = (dfa.table == np.arange(dfa.n_states)[:, None]).all(axis=1)
    trap, done = loops & ~dfa.accepting, loops & dfa.accepting
    rows = np.where(trap[step], 0, np.int64(1) << step)  # one run from each state, per letter
    start_row = rows[dfa.initial]
    done_mask = int(np.sum(np.int64(1) << np.flatnonzero(done).astype(np.int64)))
    done_one = done_mask & -done_mask
    covers = _inclusion(dfa)
    final_mask = int(np.sum(np.int64(1) << np.flatnonzero(dfa.accepting).astype(np.int64)))
    index: dict[tuple[bool, int], int] = {(True, 0): 0}
    queue: list[tuple[bool, int]] = [(True, 0)]
    table_rows: list[np.ndarray] = []
    head = 0
    while head < len(queue):
        alive, subset = queue[head]
        head += 1
        successor = np.zeros(step.shape[1], dtype=np.int64)
        members = subset = _maximal(subset, covers)
        while members:
            low = members & -members
            successor |= rows[low.bit_length() - 1]
            members ^= low
        if alive:
            successor |= start_row
        keys = np.where(successor & done_mask, done_one * 2, successor * 2 + ((holds == 1) & alive))
        distinct, inverse = np.unique(keys, return_inverse=True)  # a few subsets over many letters
        found = np.empty(distinct.size, dtype=np.int64)
        for k, code in enumerate(distinct.tolist()):
            key = (bool(code & 1), code >> 1)
            where = index.get(key)
            if where is None:
                where = index[key] = len(queue)
                queue.append(key)
                if len(queue) > 8 * max_states:
                    raise AutomatonTooLargeError(
                        f"an until's subset construction has more than {8 * max_states:,} states "
                        f"before minimization (limit: 8 x max_states)"
                    )
            found[k] = where
        targets = found[inverse.reshape(-1)]
        table_rows.append(targets)
        _check_memory(len(table_rows) * step.shape[1], 0, budget, "for an until's subsets")
    table = np.stack(table_rows)
    accepting = np.array([bool(mask & final_mask) for _, mask in queue])
    return _reduced(bits, *_minimize(table, accepting, 0), letters)
