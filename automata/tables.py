"""Guards given as cubes -> a dense transition table, in time linear in the table.

Readers (FSA files, HOA, Spot's BDDs) turn every edge guard into cubes ``(mask, value)``
(see :mod:`automata.guards`). Writing the table cube by cube with one array operation per
distinct mask costs about one operation per table entry, however many edges there are;
the older way, evaluating each guard over all ``2**P`` valuations, cost edges x ``2**P``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from automata.guards import cube_valuations, popcount

__all__ = ["Clash", "fill_table", "fill_letters", "distinct_columns", "compact", "keeps_letters", "CHUNK_ENTRIES",
           "LETTERS_FROM"]

#: Positions expanded at once (bounds temporary memory to a few hundred MB).
CHUNK_ENTRIES = 1 << 23


@dataclass(frozen=True, slots=True)
class Clash:
    """Two cubes from one state with different targets share ``valuation``.

    Attributes:
        cube: index of one of the two cubes (in the arrays given to :func:`fill_table`).
        other_target: the target of the other cube.
        valuation: a shared valuation.
    """

    cube: int
    other_target: int
    valuation: int


def _positions(n_props: int, source, value, mask) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``(cube indices, flat table positions (cubes, valuations))`` by groups of equal mask."""
    width = 1 << n_props
    if mask.size == 0:
        return
    order = np.argsort(mask, kind="stable")
    sorted_mask = mask[order]
    starts = np.flatnonzero(np.r_[True, sorted_mask[1:] != sorted_mask[:-1]])
    ends = np.r_[starts[1:], mask.size].astype(np.int64)
    for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
        offsets = cube_valuations((int(sorted_mask[start]), 0), n_props)
        step = max(1, CHUNK_ENTRIES // offsets.size)
        for lo in range(start, end, step):
            cubes = order[lo:min(end, lo + step)]
            base = source[cubes] * width + value[cubes]
            yield cubes, base[:, None] + offsets[None, :]


def fill_table(
    n_states: int, n_props: int, source: np.ndarray, target: np.ndarray, mask: np.ndarray, value: np.ndarray
) -> tuple[np.ndarray, Clash | None]:
    """The table ``(n_states, 2**n_props)`` the cubes describe, -1 where none holds.

    Args:
        source, target, mask, value: one entry per cube (int64 arrays of equal length);
            cube ``k`` sends ``source[k]`` to ``target[k]`` on the valuations ``v`` with
            ``v & mask[k] == value[k]``. Overlapping cubes with equal targets are fine.

    Returns:
        The table (writable), and the first clash found (None if deterministic).
    """
    source, target, mask, value = (np.asarray(a, dtype=np.int64) for a in (source, target, mask, value))
    value = value & mask
    table = np.full(n_states << n_props, -1, dtype=np.int64)
    for cubes, positions in _positions(n_props, source, value, mask):
        table[positions] = target[cubes][:, None]
    if not (table < 0).any() and _disjoint(n_states, n_props, source, mask):
        return table.reshape(n_states, -1), None  # every entry written once: no two cubes share one
    for cubes, positions in _positions(n_props, source, value, mask):
        wrong = table[positions] != target[cubes][:, None]
        if wrong.any():
            row, column = (int(x[0]) for x in np.nonzero(wrong))
            position = int(positions[row, column])
            return table.reshape(n_states, -1), Clash(int(cubes[row]), int(table[position]), position & ((1 << n_props) - 1))
    return table.reshape(n_states, -1), None


def _disjoint(n_states: int, n_props: int, source: np.ndarray, mask: np.ndarray) -> bool:
    """Whether each state's cubes together have exactly as many valuations as the state has:
    with every entry of the table written, they then cover each valuation once."""
    free = n_props - popcount(mask)
    sizes = np.zeros(n_states, dtype=np.float64)
    np.add.at(sizes, source, np.exp2(free))
    return bool((sizes == float(1 << n_props)).all())


def distinct_columns(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(columns, letters)``: the distinct columns of ``table`` and the index of each column's
    copy, so ``columns[:, letters] == table``; by hashing columns, checked (sorting on a clash)."""
    weights = np.random.default_rng(0).integers(1, 1 << 62, size=table.shape[0], dtype=np.int64)
    with np.errstate(over="ignore"):
        codes = weights @ table  # wraps modulo 2**64
    _, first, letters = np.unique(codes, return_index=True, return_inverse=True)
    columns = np.ascontiguousarray(table[:, first])
    if not np.array_equal(columns[:, letters], table):
        columns, letters = np.unique(table, axis=1, return_inverse=True)
    return columns, letters.reshape(-1).astype(np.int64)


# -- letters straight from the cubes, for wide rows --------------------------------------
#: From this many valuations a reader builds the table over letters from the cubes
#: (:func:`fill_letters`) instead of writing every valuation of every state; readers keep the
#: table over letters (:func:`compact`) when there are at most half as many letters.
LETTERS_FROM = 1 << 14


def keeps_letters(n_letters: int, width: int) -> bool:
    """Whether a reader keeps a table over ``n_letters`` letters of ``width`` valuations as such:
    when the rows are wide (:data:`LETTERS_FROM`) and the letters at most half the valuations."""
    return width >= LETTERS_FROM and 2 * n_letters <= width


def compact(columns: np.ndarray, letters: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """``(table, letters)`` to store for a table given over letters: the same if
    :func:`keeps_letters`, else the table over valuations and None."""
    if keeps_letters(columns.shape[1], letters.size):
        return columns, letters
    return np.ascontiguousarray(columns[:, letters]), None


def fill_letters(
    n_states: int, n_props: int, source: np.ndarray, target: np.ndarray, mask: np.ndarray, value: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`fill_table`'s table as ``(columns, letters)`` (``columns[:, letters]`` is the
    table, -1 where no cube holds; no two columns alike), found without writing
    ``n_states * 2**n_props`` entries; None when two cubes of a state with different targets
    share a valuation (the caller then asks :func:`fill_table` which).

    The valuations are split on one proposition at a time (:func:`_fill_letters_python`), each
    part keeping the cubes that hold somewhere in it, until a cube covers the part for each of
    their states: the part is then one letter (its column: each state's target there). The
    work is the cubes times the parts they reach, not the table's entries.
    """
    from automata.guards import _compiled

    arrays = [np.ascontiguousarray(a, dtype=np.int64) for a in (source, target, mask, value)]
    arrays[3] = arrays[3] & arrays[2]
    weights = np.random.default_rng(0).integers(1, 1 << 63, size=max(n_states, 1), dtype=np.uint64)
    changes = (arrays[0][1:] != arrays[0][:-1]) | (arrays[1][1:] != arrays[1][:-1])
    edge = np.r_[0, np.cumsum(changes)].astype(np.int64)[:arrays[0].size]  # runs of one source and target
    letters, columns, count, clash = _compiled(_fill_letters_python)(n_states, n_props, *arrays, edge, weights)
    if clash:
        return None
    return np.ascontiguousarray(columns[:count].T), letters


#: Runs of at most this many cubes of one edge in a part are checked for cubes inside others.
_SUBSUMED_RUN = 512
#: ``_BIT_INDEX[(b * _DE_BRUIJN) >> 58]`` is ``log2(b)`` for a power of two ``b < 2**64``.
_DE_BRUIJN = np.uint64(0x03F79D71B4CB0A89)
_BIT_INDEX = np.zeros(64, dtype=np.int64)
_BIT_INDEX[(((np.uint64(1) << np.arange(64, dtype=np.uint64)) * _DE_BRUIJN) >> np.uint64(58)).astype(np.int64)] = np.arange(64)


def _fill_letters_python(n_states, n_props, source, target, mask, value, edge, weights):  # pragma: no cover - numba
    """:func:`fill_letters`' kernel: ``(letters, columns (letter, state), letter count, clash)``;
    ``edge`` numbers the runs of cubes of one source and target.

    A part is the cube ``(fixed, at)`` of valuations; the cubes kept for it are those that
    hold somewhere in it. A cube holding on the whole part settles its source there: the
    source's other cubes are dropped (a clash if one has another target) and the first such
    cube is kept, for the column. Of the others, a cube that holds, in the part, only where
    another of its edge holds is dropped (it would split the part where the other settles
    it). A part where every kept cube settles its source is one letter, found by a hash of
    its column and checked entry by entry; any other is split on the proposition most of its
    unsettled cubes constrain.
    """
    width = 1 << n_props
    every = width - 1
    n_cubes = source.size
    letters = np.zeros(width, dtype=np.int64)
    active = np.empty(max(16, 4 * n_cubes), dtype=np.int64)
    for c in range(n_cubes):
        active[c] = c
    depth = 2 * (n_props + 2)  # depth-first, each split leaves its second half on the stack
    s_fixed = np.zeros(depth, dtype=np.int64)
    s_at = np.zeros(depth, dtype=np.int64)
    s_start = np.zeros(depth, dtype=np.int64)
    s_end = np.zeros(depth, dtype=np.int64)
    top = 1
    s_end[0] = n_cubes
    n = max(n_states, 1)
    stamp = np.full(n, -1, dtype=np.int64)
    settled = np.zeros(n, dtype=np.int64)
    votes = np.zeros(n_props + 1, dtype=np.int64)
    columns = np.full((16, n), -1, dtype=np.int64)
    sizes = np.zeros(16, dtype=np.int64)
    hashes = np.zeros(16, dtype=np.uint64)
    slots = np.full(64, -1, dtype=np.int64)
    count = 0
    node = 0
    while top > 0:
        top -= 1
        fixed, at, start, end = s_fixed[top], s_at[top], s_start[top], s_end[top]
        free = every & ~fixed
        node += 1
        # the cubes that settle their source in this part, first one per source; then the rest
        if end + 3 * (end - start) > active.size:
            grown = np.empty(2 * active.size + 3 * (end - start), dtype=np.int64)
            grown[:end] = active[:end]
            active = grown
        kept = end
        for k in range(start, end):
            c = active[k]
            if mask[c] & free == 0:
                q = source[c]
                if stamp[q] != node:
                    stamp[q] = node
                    settled[q] = target[c]
                    active[kept] = c
                    kept += 1
                elif settled[q] != target[c]:
                    return letters, columns, count, True
        covers = kept
        for x in range(n_props):
            votes[x] = 0
        for k in range(start, end):
            c = active[k]
            if mask[c] & free != 0:
                q = source[c]
                if stamp[q] == node:
                    if settled[q] != target[c]:
                        return letters, columns, count, True
                    continue
                active[kept] = c
                kept += 1
        # a cube inside another of its edge here is dropped: it settles nothing the other does not
        run = covers
        last = covers
        while run < kept:
            run_end = run + 1
            while run_end < kept and edge[active[run_end]] == edge[active[run]]:
                run_end += 1
            if run_end - run <= _SUBSUMED_RUN:
                for i in range(run, run_end):
                    c = active[i]
                    if c < 0:
                        continue
                    inside = mask[c] & free
                    for j in range(run, run_end):
                        d = active[j]
                        if j != i and d >= 0 and inside & ~mask[d] == 0 and (value[c] ^ value[d]) & inside == 0:
                            active[j] = -1
            for i in range(run, run_end):
                if active[i] >= 0:
                    active[last] = active[i]
                    last += 1
            run = run_end
        kept = last
        for k in range(covers, kept):
            bits = mask[active[k]] & free
            while bits:
                low = bits & -bits
                votes[_BIT_INDEX[(np.uint64(low) * _DE_BRUIJN) >> np.uint64(58)]] += 1
                bits ^= low
        if kept == covers:  # one letter: each settled source goes to its target
            signature = np.uint64(0)
            for k in range(end, covers):
                c = active[k]
                signature += weights[source[c]] * np.uint64(target[c] + 2)
            distinct = covers - end
            slot = np.int64(signature & np.uint64(slots.size - 1))
            found = -1
            while slots[slot] >= 0:
                letter = slots[slot]
                if hashes[letter] == signature and sizes[letter] == distinct:
                    same = True
                    for k in range(end, covers):
                        c = active[k]
                        if columns[letter, source[c]] != target[c]:
                            same = False
                            break
                    if same:
                        found = letter
                        break
                slot = (slot + 1) & (slots.size - 1)
            if found < 0:
                if count == columns.shape[0]:
                    more = np.full((2 * count, n), -1, dtype=np.int64)
                    more[:count] = columns
                    columns = more
                    sizes = np.concatenate((sizes, np.zeros(count, dtype=np.int64)))
                    hashes = np.concatenate((hashes, np.zeros(count, dtype=np.uint64)))
                found = count
                count += 1
                for k in range(end, covers):
                    c = active[k]
                    columns[found, source[c]] = target[c]
                sizes[found], hashes[found] = distinct, signature
                slots[slot] = found
                if 2 * count > slots.size:  # rehash into twice the slots
                    slots = np.full(2 * slots.size, -1, dtype=np.int64)
                    for letter in range(count):
                        slot = np.int64(hashes[letter] & np.uint64(slots.size - 1))
                        while slots[slot] >= 0:
                            slot = (slot + 1) & (slots.size - 1)
                        slots[slot] = letter
            sub = 0
            while True:  # every valuation of the part
                letters[at | sub] = found
                sub = (sub - free) & free
                if sub == 0:
                    break
            continue
        split = 0
        for x in range(1, n_props):
            if votes[x] > votes[split]:
                split = x
        bit = 1 << split
        # the halves' cubes go after this part's: the settling ones hold on both
        first = kept
        for k in range(end, kept):
            c = active[k]
            if not mask[c] & bit or value[c] & bit:
                active[first] = c
                first += 1
        second = first
        for k in range(end, kept):
            c = active[k]
            if not mask[c] & bit or not value[c] & bit:
                active[second] = c
                second += 1
        s_fixed[top], s_at[top], s_start[top], s_end[top] = fixed | bit, at | bit, kept, first
        top += 1
        s_fixed[top], s_at[top], s_start[top], s_end[top] = fixed | bit, at, first, second
        top += 1
    return letters, columns, count, False
