"""The compiled breadth-first search of :func:`automata.canonical.bfs_order` over a minimized
product (numba; imported only when a product is numbered, so ``import automata`` stays free of it).

Each product state is expanded through the tuples of its factors' distinct successors, never
through its row over all product letters; a test replays it against the search over rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tlkit.jit import Kernel

__all__ = ["product_bfs"]


@njit(cache=True)
def _state_of(code, direct, codes, state_of_code):  # pragma: no cover - compiled
    if direct.size:
        return direct[code]
    # the first place whose code is not below ``code`` (codes sorted, ``code`` among them), written out: numba's
    # np.searchsorted would make the cached kernel import numba's whole lowering library (tlkit.jit)
    low, high = 0, codes.size
    while low < high:
        middle = (low + high) // 2
        if codes[middle] < code:
            low = middle + 1
        else:
            high = middle
    return state_of_code[low]


@njit(cache=True)
def _sift(items, keys, root, count):  # pragma: no cover - compiled
    """Move ``items[root]`` down the max-heap ``items[:count]`` (ordered by ``keys[item]``)."""
    item = items[root]
    while True:
        child = 2 * root + 1
        if child >= count:
            break
        if child + 1 < count and keys[items[child + 1]] > keys[items[child]]:
            child += 1
        if keys[items[child]] <= keys[item]:
            break
        items[root] = items[child]
        root = child
    items[root] = item


@njit(cache=True)
def _sort_by(items, keys, count):  # pragma: no cover - compiled
    """Sort ``items[:count]`` in place by ``keys[item]`` (heapsort: numba's np.argsort allocates, and an
    allocation makes the cached kernel import numba's array implementation, about 50 ms; the keys are
    distinct, so any correct sort gives the one order)."""
    for root in range(count // 2 - 1, -1, -1):
        _sift(items, keys, root, count)
    for last in range(count - 1, 0, -1):
        items[0], items[last] = items[last], items[0]
        _sift(items, keys, 0, last)


def product_bfs(initial, representative, radices, sizes, starts, offsets, successors, firsts, rank,
                direct, codes, state_of_code):
    """Canonical discovery order of the states of a minimized product (old ids), by the compiled search.

    Factor ``j``'s state ``s`` has its distinct successors at ``offsets[starts[j] + s]`` up to
    ``offsets[starts[j] + s + 1]`` in ``successors``, each with ``firsts``, its least-ranked
    (global) valuation over the factor's own propositions. A tuple of successors joins
    those valuations (OR), and a target's key is the least ``rank`` of its tuples. The search's
    arrays are made here, so the compiled code allocates nothing.
    """
    n, m = representative.size, radices.size
    queue = np.empty(n, dtype=np.int64)
    scratch = (queue, np.zeros(n, dtype=np.bool_), np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64),
               np.empty(n, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64),
               np.empty(m, dtype=np.int64))
    tail = _KERNEL(initial, representative, radices, sizes, starts, offsets, successors, firsts, rank,
                   direct, codes, state_of_code, *scratch)
    return queue[:tail]


@njit(cache=True)
def _product_bfs(initial, representative, radices, sizes, starts, offsets, successors, firsts, rank,
                 direct, codes, state_of_code, queue, seen, stamp, best, touched, begin, end,
                 position):  # pragma: no cover - compiled; replayed in the tests
    """:func:`product_bfs` in the arrays it makes: the queue of states (its length is returned), the
    states seen, each target's last source (``stamp``, all -1) and least key (``best``), the targets
    of the state expanded (``touched``), and each factor's range of successors and place in it."""
    n = representative.size
    m = radices.size
    queue[0] = initial
    seen[initial] = True
    head, tail = 0, 1
    while head < tail and tail < n:
        code = representative[queue[head]]
        for j in range(m):
            row = starts[j] + (code // radices[j]) % sizes[j]
            begin[j] = offsets[row]
            end[j] = offsets[row + 1]
            position[j] = begin[j]
        found = 0
        while True:
            target_code = 0
            valuation = 0
            for j in range(m):
                target_code += successors[position[j]] * radices[j]
                valuation |= firsts[position[j]]
            target = _state_of(target_code, direct, codes, state_of_code)
            if not seen[target]:
                key = rank[valuation]
                if stamp[target] != head:
                    stamp[target] = head
                    best[target] = key
                    touched[found] = target
                    found += 1
                elif key < best[target]:
                    best[target] = key
            j = 0
            while j < m:
                position[j] += 1
                if position[j] < end[j]:
                    break
                position[j] = begin[j]
                j += 1
            if j == m:
                break
        _sort_by(touched, best, found)
        for k in range(found):
            target = touched[k]
            seen[target] = True
            queue[tail] = target
            tail += 1
        head += 1
    return tail


#: :func:`_product_bfs`, loaded from numba's cache without its compiler on the first call (:class:`tlkit.jit.Kernel`).
_KERNEL = Kernel(_product_bfs)
