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

__all__ = ["Clash", "fill_table", "distinct_columns", "CHUNK_ENTRIES"]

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
