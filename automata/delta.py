"""Transition functions of an FSA: a dense table, a table over letters, or a minimized
product of small tables.

All kinds answer the same questions: the next state of one state on one valuation, and
whole rows (one state, every valuation) in batches. A product keeps one dense table per
group of conjuncts, each over that group's own propositions, so ``F a1 & ... & F a16``
(65,536 states) needs a few megabytes instead of a 65,536 x 65,536 table. A table over
letters keeps one column per class of valuations that no guard tells apart, and the class
of each valuation: a 130-state automaton over 20 propositions whose guards cut the
valuations into 40 letters needs 130 x 40 entries and one array of 2**20, not 130 x 2**20.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["DenseDelta", "LetterDelta", "ProductDelta", "Factor", "local_index", "letter_view", "ROW_CHUNK_ENTRIES"]

#: Rows are computed in batches of at most this many entries, to bound temporary memory.
ROW_CHUNK_ENTRIES = 1 << 22
#: Tuple codes below this bound are looked up in a flat array instead of by search.
DIRECT_LOOKUP_MAX = 1 << 24


def local_index(valuations: np.ndarray, bits: Sequence[int]) -> np.ndarray:
    """For global valuations, the valuation of the propositions ``bits`` (bit k = bits[k])."""
    out = np.zeros(valuations.shape, dtype=np.int64)
    for k, bit in enumerate(bits):
        out |= ((valuations >> bit) & 1) << k
    return out


def spread_index(bits: Sequence[int]) -> np.ndarray:
    """The inverse of :func:`local_index`: for each of the ``2**len(bits)`` valuations of the
    propositions ``bits`` (bit k = bits[k]), the global valuation with the others false."""
    local = np.arange(1 << len(bits), dtype=np.int64)
    out = np.zeros_like(local)
    for k, bit in enumerate(bits):
        out |= ((local >> k) & 1) << bit
    return out


@dataclass(frozen=True, slots=True, eq=False)
class DenseDelta:
    """``table[q, v]``: the next state of ``q`` on valuation ``v`` (read-only int64)."""

    table: np.ndarray

    @property
    def n_states(self) -> int:
        return int(self.table.shape[0])

    def step(self, state: int, valuation: int) -> int:
        return int(self.table[state, valuation])

    def rows(self, states: np.ndarray) -> np.ndarray:
        return self.table[np.asarray(states, dtype=np.int64)]

    def full(self) -> np.ndarray:
        return self.table

    def relabel(self, old_of_new: np.ndarray) -> DenseDelta:
        """Keep states ``old_of_new`` (in that order) and renumber them 0, 1, ..."""
        new_of_old = np.full(self.n_states, -1, dtype=np.int64)
        new_of_old[old_of_new] = np.arange(len(old_of_new))
        table = new_of_old[self.table[old_of_new]]
        if (table < 0).any():
            raise ValueError("relabel drops a state that a kept state reaches")
        table.setflags(write=False)
        return DenseDelta(table)


def _occur_once_or_more(letters: np.ndarray, count: int) -> bool:
    """Whether ``letters`` (non-negative) takes every value ``0..count - 1`` and no other."""
    found = np.bincount(letters)
    return found.size == count and bool(found.all())


@dataclass(frozen=True, slots=True, eq=False)
class LetterDelta:
    """``table[q, letters[v]]``: the next state of ``q`` on valuation ``v``.

    Attributes:
        table: ``(n_states, n_letters)`` read-only int64 next states per letter.
        letters: ``(2**n_props,)`` the letter of each valuation; every letter occurs, so a
            state's row over letters has the same targets as its row over valuations.
    """

    table: np.ndarray
    letters: np.ndarray

    def __post_init__(self) -> None:
        width = int(self.letters.size)
        if self.table.ndim != 2 or self.letters.ndim != 1 or width & (width - 1):
            raise ValueError("a letter table is (states, letters) with one letter per valuation of P propositions")
        if width and (self.letters.min() < 0 or not _occur_once_or_more(self.letters, self.table.shape[1])):
            raise ValueError(f"letters must map the valuations onto 0..{self.table.shape[1] - 1}")

    @property
    def n_states(self) -> int:
        return int(self.table.shape[0])

    @property
    def n_props(self) -> int:
        return int(self.letters.size).bit_length() - 1

    def step(self, state: int, valuation: int) -> int:
        return int(self.table[state, self.letters[valuation]])

    def rows(self, states: np.ndarray) -> np.ndarray:
        return self.table[np.asarray(states, dtype=np.int64)][:, self.letters]

    def full(self) -> np.ndarray:
        return self.rows(np.arange(self.n_states))

    def relabel(self, old_of_new: np.ndarray) -> LetterDelta:
        """Keep states ``old_of_new`` (in that order) and renumber them 0, 1, ..."""
        return LetterDelta(DenseDelta(self.table).relabel(old_of_new).table, self.letters)


@dataclass(frozen=True, slots=True, eq=False)
class Factor:
    """One group's dense table over its own propositions ``bits`` (global indices).

    ``distinct`` optionally gives the table's distinct columns (its letters), which the
    product's minimization needs, and ``letters`` the column of each local valuation
    (``distinct[:, letters] == table``); without them the columns are sorted.
    """

    bits: tuple[int, ...]
    table: np.ndarray
    distinct: np.ndarray | None = None
    letters: np.ndarray | None = None


@dataclass(frozen=True, slots=True, eq=False)
class ProductDelta:
    """A synchronous product of factors over disjoint propositions, with states merged.

    A product state is a tuple of factor states, coded ``sum(t_j * radix_j)``.

    Attributes:
        factors: the groups' tables.
        radices: mixed-radix weights of the tuple code.
        codes: sorted codes of every reachable tuple.
        state_of_code: the FSA state (a class of equivalent tuples) of each code.
        representative: one code per FSA state.
        n_props: number of propositions of the whole FSA.
        direct: code -> FSA state (-1 if unreachable) when the code space is small, else None.
    """

    factors: tuple[Factor, ...]
    radices: np.ndarray
    codes: np.ndarray
    state_of_code: np.ndarray
    representative: np.ndarray
    n_props: int
    direct: np.ndarray | None = None

    @staticmethod
    def direct_lookup(codes: np.ndarray, state_of_code: np.ndarray, radices: np.ndarray, sizes) -> np.ndarray | None:
        space = int(radices[-1]) * int(sizes[-1])
        if space > DIRECT_LOOKUP_MAX:
            return None
        direct = np.full(space, -1, dtype=np.int64)
        direct[codes] = state_of_code
        return direct

    @property
    def n_states(self) -> int:
        return int(self.representative.shape[0])

    def _components(self, codes: np.ndarray, j: int) -> np.ndarray:
        size = self.factors[j].table.shape[0]
        return (codes // self.radices[j]) % size

    def lookup(self, codes: np.ndarray) -> np.ndarray:
        if self.direct is not None:
            return self.direct[codes]
        return self.state_of_code[np.searchsorted(self.codes, codes)]

    def step(self, state: int, valuation: int) -> int:
        code = int(self.representative[state])
        target = 0
        for j, factor in enumerate(self.factors):
            radix = int(self.radices[j])
            here = (code // radix) % factor.table.shape[0]
            local = 0
            for k, bit in enumerate(factor.bits):
                local |= ((valuation >> bit) & 1) << k
            target += int(factor.table[here, local]) * radix
        return int(self.lookup(np.array([target]))[0])

    def rows(self, states: np.ndarray) -> np.ndarray:
        """Next states of ``states`` on every valuation, shape ``(len(states), 2**n_props)``.

        Built as an outer sum of the factors' rows in factor-major valuation order, one
        factor at a time (so the work is about twice the output, not once per factor),
        then permuted to the global bit order if that differs.
        """
        states = np.asarray(states, dtype=np.int64)
        width = 1 << self.n_props
        permutation = self._factor_major()
        chunk = max(1, ROW_CHUNK_ENTRIES // width)
        out = np.empty((states.size, width), dtype=np.int64)
        for start in range(0, states.size, chunk):
            codes = self.representative[states[start:start + chunk]]
            target = np.zeros((codes.size, 1), dtype=np.int64)
            for j, factor in enumerate(self.factors):
                contribution = factor.table[self._components(codes, j)] * self.radices[j]
                target = (contribution[:, :, None] + target[:, None, :]).reshape(codes.size, -1)
            out[start:start + chunk] = self.lookup(target if permutation is None else target[:, permutation])
        return out

    def letter_map(self) -> np.ndarray | None:
        """The product letter of each global valuation (a tuple of the factors' letters,
        the first factor's varying fastest), or None if a factor has no letters."""
        if any(f.letters is None or f.distinct is None for f in self.factors):
            return None
        if self.n_props >= COMPILED_LETTER_MAP_FROM:
            return _letter_map_compiled(self.factors, self.n_props)
        valuations = np.arange(1 << self.n_props, dtype=np.int64)
        out = np.zeros_like(valuations)
        weight = 1
        for factor in self.factors:
            assert factor.letters is not None and factor.distinct is not None
            out += factor.letters[local_index(valuations, factor.bits)] * weight
            weight *= factor.distinct.shape[1]
        return out

    def letter_rows(self, states: np.ndarray) -> np.ndarray:
        """Next states of ``states`` on every product letter (see :meth:`letter_map`)."""
        codes = self.representative[np.asarray(states, dtype=np.int64)]
        target = np.zeros((codes.size, 1), dtype=np.int64)
        for j, factor in enumerate(self.factors):
            assert factor.distinct is not None
            contribution = factor.distinct[self._components(codes, j)] * self.radices[j]
            target = (contribution[:, :, None] + target[:, None, :]).reshape(codes.size, -1)
        return self.lookup(target)

    def _factor_major(self) -> np.ndarray | None:
        """Global valuation -> its index in factor-major order (None if they coincide)."""
        valuations = np.arange(1 << self.n_props, dtype=np.int64)
        index = np.zeros_like(valuations)
        weight = 1
        for factor in self.factors:
            index += local_index(valuations, factor.bits) * weight
            weight *= factor.table.shape[1]
        return None if np.array_equal(index, valuations) else index

    def full(self) -> np.ndarray:
        return self.rows(np.arange(self.n_states))

    def relabel(self, old_of_new: np.ndarray) -> ProductDelta:
        if len(old_of_new) != self.n_states:
            raise ValueError("a minimized product has no unreachable state to drop")
        new_of_old = np.empty(self.n_states, dtype=np.int64)
        new_of_old[old_of_new] = np.arange(len(old_of_new))
        state_of_code = new_of_old[self.state_of_code]
        direct = None if self.direct is None else np.where(self.direct < 0, -1, new_of_old[self.direct])
        return ProductDelta(
            self.factors, self.radices, self.codes, state_of_code,
            self.representative[old_of_new], self.n_props, direct,
        )


#: From this many propositions, :meth:`ProductDelta.letter_map` runs compiled (numba): one pass
#: over the valuations instead of numpy's passes per proposition of each factor.
COMPILED_LETTER_MAP_FROM = 17


def _letter_map_compiled(factors: Sequence[Factor], n_props: int) -> np.ndarray:
    """:meth:`ProductDelta.letter_map` by table lookups: a factor's local valuation is the OR
    of one lookup per byte of the global one (tables of 256 entries per factor and byte)."""
    from automata.guards import _compiled

    n_bytes = (n_props + 7) // 8
    tables = np.zeros((len(factors), n_bytes, 256), dtype=np.int64)
    byte = np.arange(256, dtype=np.int64)
    for j, factor in enumerate(factors):
        for k, bit in enumerate(factor.bits):
            tables[j, bit // 8] |= ((byte >> (bit % 8)) & 1) << k
    letters = [np.asarray(f.letters, dtype=np.int64) for f in factors]
    counts = [0 if f.distinct is None else f.distinct.shape[1] for f in factors]
    start = np.r_[0, np.cumsum([x.size for x in letters])].astype(np.int64)
    weights = np.cumprod(np.array([1, *counts[:-1]], dtype=np.int64))
    flat = np.concatenate(letters)
    return _compiled(_letter_map_python)(n_props, tables, flat, start, weights)


def _letter_map_python(n_props, tables, letters, start, weights):  # pragma: no cover - compiled by numba
    out = np.zeros(1 << n_props, dtype=np.int64)
    n_factors, n_bytes = tables.shape[0], tables.shape[1]
    high = np.zeros(n_factors, dtype=np.int64)
    for upper in range(max(1, (1 << n_props) >> 8)):
        for j in range(n_factors):
            local = 0
            for b in range(1, n_bytes):
                local |= tables[j, b, (upper >> (8 * (b - 1))) & 255]
            high[j] = local
        for lower in range(min(256, 1 << n_props)):
            code = 0
            for j in range(n_factors):
                code += letters[start[j] + (high[j] | tables[j, 0, lower])] * weights[j]
            out[(upper << 8) | lower] = code
    return out


def letter_view(delta: DenseDelta | LetterDelta | ProductDelta):
    """``(letters, rows)``: the letter of each valuation (None when every valuation is its own
    letter) and a function giving states' rows over those letters."""
    if isinstance(delta, LetterDelta):
        return delta.letters, delta.table.__getitem__
    if isinstance(delta, ProductDelta):
        letters = delta.letter_map()
        if letters is not None:
            return letters, delta.letter_rows
    return None, delta.rows
