"""Exact bounded reachability on a sparse Markov chain: ``P=? [F<=H target]``.

Value iteration backwards from the target: ``x_0`` is 1 on the target and 0 elsewhere,
``x_j = P x_{j-1}`` off the target (1 on it), and the answer is ``x_H`` at the initial
state. The iteration runs on the chain's own CSR arrays (no copy); four savings keep it
exact:

* Rows that are never needed are never computed: the target (fixed at 1), absorbing
  states off it (fixed at 0), and states farther than ``H - 1`` moves from the initial
  state.
* States are taken in breadth-first order ``d`` from the initial state (the numbering
  :func:`verify.chain.induced_chain` already produces; any other chain is renumbered
  once); ``x_j`` is needed only where ``d <= H - j``, a prefix of the rows, so late
  iterations shrink.
* A state ``b`` moves from the target has ``x_j = 0`` exactly for ``j < b``, so it joins
  the iteration at ``j = b``, and a state that cannot reach it never does (numba
  engine; ``b`` from one backward breadth-first search).
* Iteration stops early once ``x_j`` equals ``x_{j-1}`` bit for bit on the rows still
  needed: every later iterate would be the same numbers.

The matrix-vector products run in a compiled numba kernel when numba is installed (the
rows of each product shared out among the cores: 2.4x on two idle cores, about even when
another process holds one), else through scipy. The kernel reads 32-bit column indices and, in place of each
probability, its index in the table of distinct ones: one byte per entry instead of
eight when there are at most 256 (a grid product has a handful).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from tlkit.errors import DependencyNotInstalled
from tlkit.interrupts import call_interruptibly
from tlkit.jit import Kernel, kinds_of

__all__ = ["Reachability", "bounded_reachability", "numba_available"]

_numba: ModuleType | None
try:  # optional accelerator
    import numba

    _numba, _prange = numba, numba.prange
except ImportError:  # pragma: no cover - exercised through engine="scipy"
    _numba, _prange = None, range

#: ``start`` of a row that is never computed.
_NEVER = np.iinfo(np.int32).max


def numba_available() -> bool:
    """Whether the numba kernel can be used."""
    return _numba is not None


@dataclass(frozen=True, slots=True)
class Reachability:
    """The result of :func:`bounded_reachability`.

    Attributes:
        probability: ``P(F<=H target)`` from the initial state.
        iterations: matrix-vector products done (``<= H``; fewer after an early stop).
        states: rows computed at some iteration.
        transitions: non-zeros in those rows.
        engine: ``"numba"`` or ``"scipy"``.
    """

    probability: float
    iterations: int
    states: int
    transitions: int
    engine: str


@dataclass(frozen=True, slots=True)
class _Plan:
    """The chain in breadth-first order, what to compute, and when.

    ``rows[j - 1]``: rows ``[0, rows[j - 1])`` hold every state needed at iteration ``j``;
    ``start[i]``: the first iteration that computes row ``i`` (``_NEVER`` for fixed rows).
    """

    matrix: sp.csr_matrix
    x0: np.ndarray
    start: np.ndarray
    rows: np.ndarray
    initial: int


def _depths(order: np.ndarray, predecessors: np.ndarray, size: int) -> np.ndarray:
    """Breadth-first depth of every node in ``order`` (``-1`` elsewhere).

    In breadth-first order each layer is a run, and the predecessors' positions never
    decrease, so layer ``d + 1`` starts at the first node whose predecessor sits at or
    after the start of layer ``d``: one binary search per layer.
    """
    position = np.empty(size, dtype=np.int64)
    position[order] = np.arange(order.size)
    parent = np.concatenate([[-1], position[predecessors[order[1:]]]])
    bounds = [0, 1]
    while bounds[-1] < order.size:  # the node at bounds[-1] has an earlier parent: progress
        bounds.append(int(np.searchsorted(parent, bounds[-1], side="left")))
    depth = np.full(size, -1, dtype=np.int64)
    depth[order] = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
    return depth


def _absorbing(matrix: sp.csr_matrix) -> np.ndarray:
    """States whose row is a single self-loop."""
    length = np.diff(matrix.indptr)
    out = length == 1
    out[out] = matrix.indices[matrix.indptr[:-1][out]] == np.flatnonzero(out)
    return out


def _permuted(matrix: sp.csr_matrix, order: np.ndarray) -> sp.csr_matrix:
    """``P[order][:, order]``."""
    position = np.empty(order.size, dtype=np.int64)
    position[order] = np.arange(order.size)
    rows = matrix[order]
    return sp.csr_matrix((rows.data, position[rows.indices], rows.indptr), shape=matrix.shape)


def _plan(matrix: sp.csr_matrix, target: np.ndarray, horizon: int, initial: int) -> _Plan:
    order, pred = breadth_first_order(matrix, initial, directed=True, return_predecessors=True)
    depth = _depths(order, pred, matrix.shape[0])
    fixed = target | _absorbing(matrix)
    live = ~fixed & (depth >= 0) & (depth < horizon)
    where = np.flatnonzero(live)
    if np.any(np.diff(depth[where]) < 0):  # not numbered breadth-first: renumber once
        key = np.where(live, depth, horizon)
        perm = np.argsort(key, kind="stable")
        matrix, target, fixed, live, depth = (_permuted(matrix, perm), target[perm], fixed[perm], live[perm],
                                              depth[perm])
        initial = int(np.flatnonzero(perm == initial)[0])
        where = np.flatnonzero(live)
    needed = needed_prefix(depth[where], horizon)
    rows = np.where(needed > 0, where[np.maximum(needed - 1, 0)] + 1 if where.size else 0, 0)
    start = np.where(live, 1, _NEVER).astype(np.int32)
    return _Plan(matrix, target.astype(np.float64), start, rows.astype(np.int64), initial)


def needed_prefix(depth: np.ndarray, horizon: int) -> np.ndarray:
    """Per iteration ``j = 1..H``, how many of the states ``depth`` (their moves from the start, in
    breadth-first order) it computes: those at most ``H - j`` moves away, a prefix that shrinks.

    The rule of both value iterations, the chain's here and the optimum's (:mod:`verify.optimal`)."""
    return np.searchsorted(depth, horizon - np.arange(1, horizon + 1), side="right")


def joins(indptr: np.ndarray, indices: np.ndarray, start: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The first iteration that computes each row: its moves to ``target`` (at least 1), as its value is
    exactly 0 until then; ``_NEVER`` for a row that cannot reach it or is never computed (``start``).

    One backward breadth-first search over the rows' entries (``indptr``/``indices``, unsigned), shared by
    the chain's iteration and the optimum's."""
    moves = _compiled("_backward_python")(indptr, indices, start, target)
    return np.where(start == _NEVER, _NEVER, np.maximum(moves, 1)).astype(np.int32)


def _iterate_scipy(plan: _Plan) -> tuple[np.ndarray, int, np.ndarray]:
    x, matrix = plan.x0.copy(), plan.matrix
    computed = plan.start != _NEVER
    for j, r in enumerate(plan.rows):
        if r == 0:
            return x, j, plan.start
        end = matrix.indptr[r]
        view = sp.csr_matrix((matrix.data[:end], matrix.indices[:end], matrix.indptr[: r + 1]), shape=(r, matrix.shape[1]))
        new = np.where(computed[:r], view @ x, x[:r])
        if np.array_equal(new, x[:r]):
            return x, j + 1, plan.start
        x[:r] = new
    return x, len(plan.rows), plan.start


_KERNELS: dict[tuple[str, bool], _Kernel] = {}


#: Below this many matrix entries an iteration runs on one thread: sharing a few thousand rows
#: out among the cores costs more than it saves, and much more when the cores are busy (a
#: 3,659-state chain took 0.5-1.0 s on two threads of a loaded machine against 12 ms on one).
#: The result does not depend on it: each row is summed by one thread in entry order either way.
PARALLEL_MIN_ENTRIES = 1 << 18


def _compiled(name: str, *, parallel: bool = False, iterates: bool = False):
    """The numba version of ``name`` (compiled once per process, cached on disk by numba)."""
    return compiled(globals()[name], parallel=parallel, iterates=iterates)


def compiled(function, *, parallel: bool = False, iterates: bool = False):
    """The numba version of a kernel ``function`` of verify (compiled once per process, cached on disk by numba).

    The one place verify's kernels are compiled: the chain's state index (:mod:`verify.chain`),
    the optimum's value iteration (:mod:`verify.optimal`), the counterexample's step
    (:mod:`verify.counterexample`) and the iterations here.

    A call that may take long runs on the process's work thread while the main thread waits
    (:func:`tlkit.interrupts.call_interruptibly`, as the learners' kernels do; these hold no GIL), so
    Ctrl-C and SIGTERM end the command at once: the first call with each kind of arguments (numba's
    compilation, seconds on a cold cache), every call of a kernel that ``iterates`` (a whole value
    iteration in one call, whose time follows the horizon), and any call over
    :data:`WORK_THREAD_ENTRIES` array entries or more. The others (a pass over fewer entries, milliseconds;
    a chain's layer or a counterexample's step, called thousands of times) are called directly, sparing
    the hand-over (about 35 µs). Verify's kernels have no stop flag: the call a signal lands in is
    abandoned (its output arrays are never read) and runs on in the background, which the command
    line's exit ends; a program that catches the ``KeyboardInterrupt`` and goes on finds its next call
    on the work thread waiting for it.
    """
    key = (f"{function.__module__}.{function.__qualname__}", parallel)
    if key not in _KERNELS:
        if _numba is None:
            raise DependencyNotInstalled("exact analysis needs numba: pip install numba")
        _KERNELS[key] = _Kernel(_numba.njit(cache=True, nogil=True, parallel=parallel)(function), iterates)
    return _KERNELS[key]


#: A call of a verify kernel over this many array entries or more runs on the work thread (see :func:`compiled`).
WORK_THREAD_ENTRIES = 1 << 22


class _Kernel(Kernel):
    """A kernel whose calls that may take long run on the work thread (:func:`compiled`)."""

    __slots__ = ("iterates",)

    def __init__(self, dispatcher, iterates: bool) -> None:
        super().__init__(dispatcher)
        self.iterates = iterates

    def __call__(self, *args):
        if self.iterates or kinds_of(args) not in self.seen or \
                sum(a.size for a in args if isinstance(a, np.ndarray)) >= WORK_THREAD_ENTRIES:
            return call_interruptibly(super().__call__, *args, stop=None)  # made ready there too
        return self.dispatcher(*args)


def _backward_python(indptr, indices, start, target):  # pragma: no cover - compiled by numba
    """Moves from each row to the target along rows with ``start < _NEVER``; ``_NEVER`` if none.

    A breadth-first search backwards from the target over the reversed edges of the
    computed rows (a counting-sort transpose, then a queue).
    """
    size = indptr.size - 1
    count = np.zeros(size + 1, dtype=np.int64)
    for i in range(size):
        if start[i] != _NEVER:
            for k in range(indptr[i], indptr[i + 1]):
                count[indices[k] + 1] += 1
    for i in range(size):
        count[i + 1] += count[i]
    fill = count[:-1].copy()
    sources = np.empty(count[size], dtype=np.int32)
    for i in range(size):
        if start[i] != _NEVER:
            for k in range(indptr[i], indptr[i + 1]):
                sources[fill[indices[k]]] = i
                fill[indices[k]] += 1
    distance = np.full(size, _NEVER, dtype=np.int32)
    queue = np.empty(size, dtype=np.int64)
    head, tail = 0, 0
    for i in range(size):
        if target[i]:
            distance[i] = 0
            queue[tail] = i
            tail += 1
    while head < tail:
        node = queue[head]
        head += 1
        for k in range(count[node], count[node + 1]):
            s = sources[k]
            if distance[s] == _NEVER:
                distance[s] = distance[node] + 1
                queue[tail] = s
                tail += 1
    return distance


def _distinct_python(data, bits, limit):  # pragma: no cover - compiled by numba
    """The distinct values of ``data`` (unsorted), or an empty array when there are more than ``limit``.

    One pass through an open-addressing hash set keyed by the values' bits (``bits`` is
    ``data`` viewed as uint64): no sorted copy of the whole array.
    """
    size = 1
    while size < 2 * limit:
        size *= 2
    keys = np.empty(size, dtype=np.float64)
    used = np.zeros(size, dtype=np.bool_)
    count = 0
    for k in range(data.size):
        slot = ((bits[k] * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(40)) & np.uint64(size - 1)
        while used[slot] and keys[slot] != data[k]:
            slot = (slot + np.uint64(1)) & np.uint64(size - 1)
        if not used[slot]:
            if count == limit:
                return keys[:0]
            used[slot] = True
            keys[slot] = data[k]
            count += 1
    return keys[used]


def _codes_python(data, values, out):  # pragma: no cover - compiled by numba
    """``out[k]``: the index of ``data[k]`` in the sorted table ``values``."""
    for k in _prange(data.size):
        lo, hi = 0, values.size - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if values[mid] < data[k]:
                lo = mid + 1
            else:
                hi = mid
        out[k] = lo
    return out


def _iterate_python(indptr, indices, codes, values, start, rows, x, y):  # pragma: no cover - compiled by numba
    """Iterate in place; returns (steps done, 0 if the newest iterate is in x else 1).

    Entry ``k`` is ``values[codes[k]]``. Unsigned indices spare numba's negative-index
    fix-up on every access (measured 1.6x faster). The rows of an iteration are shared out
    among the cores; each row is still summed by one thread in entry order, so the numbers
    do not depend on the number of threads.
    """
    for j in range(rows.size):
        r = rows[j]
        if r == 0:
            return j, j % 2
        changed = 0
        for i in _prange(r):
            if start[i] > j + 1:
                continue
            acc = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                acc += values[codes[k]] * x[indices[k]]
            y[i] = acc
            if acc != x[i]:
                changed += 1
        if changed == 0:
            return j + 1, (j + 1) % 2
        x, y = y, x
    return rows.size, rows.size % 2


def _table(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(codes, values)`` with ``data == values[codes]``: the sorted distinct probabilities, and
    per entry its index in the smallest unsigned type that holds it."""
    values = np.sort(_compiled("_distinct_python")(data, data.view(np.uint64), 1 << 16))
    if data.size and not values.size:  # more than 65,536 distinct values: sort them all
        ordered = np.sort(data)
        values = ordered[np.concatenate([[True], ordered[1:] != ordered[:-1]])]
    kind = next(t for t in (np.uint8, np.uint16, np.uint32, np.uint64) if values.size <= np.iinfo(t).max + 1)
    return _compiled("_codes_python", parallel=data.size >= PARALLEL_MIN_ENTRIES)(
        data, values, np.empty(data.size, dtype=kind)), values


def _iterate_numba(plan: _Plan) -> tuple[np.ndarray, int, np.ndarray]:
    matrix = plan.matrix
    indptr = matrix.indptr.astype(np.uint64)
    # the same bits read as unsigned (indices are never negative): a view, not a copy
    indices = matrix.indices.view(np.uint32 if matrix.indices.dtype == np.int32 else np.uint64)
    start = joins(indptr, indices, plan.start, plan.x0 > 0)
    codes, values = _table(matrix.data)
    buffers = (plan.x0.copy(), plan.x0.copy())
    parallel = matrix.nnz >= PARALLEL_MIN_ENTRIES
    done, which = _compiled("_iterate_python", parallel=parallel, iterates=True)(indptr, indices, codes, values, start, plan.rows,
                                                                  *buffers)
    return buffers[which], int(done), start


def bounded_reachability(
    matrix: sp.spmatrix,
    target: np.ndarray,
    horizon: int,
    *,
    initial: int = 0,
    engine: str = "auto",
) -> Reachability:
    """``P(F<=horizon target)`` from ``initial`` in the chain ``matrix``.

    Args:
        matrix: ``(S, S)`` row-stochastic sparse matrix.
        target: ``(S,)`` bool.
        horizon: ``H >= 0`` steps.
        initial: the start state.
        engine: ``"numba"``, ``"scipy"`` or ``"auto"`` (numba when installed).

    Example:
        >>> import numpy as np, scipy.sparse as sp
        >>> chain = sp.csr_matrix(np.array([[0.5, 0.5], [0.0, 1.0]]))
        >>> bounded_reachability(chain, np.array([False, True]), 3, engine="scipy").probability
        0.875
    """
    matrix = sp.csr_matrix(matrix, dtype=np.float64)
    target = np.asarray(target, dtype=bool)
    if target.shape != (matrix.shape[0],) or matrix.shape[0] != matrix.shape[1]:
        raise ValueError(f"matrix {matrix.shape} and target {target.shape} do not describe one chain")
    if engine not in ("auto", "numba", "scipy"):
        raise ValueError(f"engine must be 'auto', 'numba' or 'scipy', found {engine!r}")
    use_numba = engine == "numba" or (engine == "auto" and _numba is not None)
    name = "numba" if use_numba else "scipy"
    if target[initial]:
        return Reachability(1.0, 0, 0, 0, name)
    if horizon == 0:
        return Reachability(0.0, 0, 0, 0, name)
    if not matrix.has_canonical_format:
        matrix = matrix.copy()
        matrix.sum_duplicates()
    plan = _plan(matrix, target, int(horizon), int(initial))
    if use_numba:
        if _numba is None:
            raise DependencyNotInstalled("engine='numba' needs numba: pip install numba")
        x, done, start = _iterate_numba(plan)
    else:
        x, done, start = _iterate_scipy(plan)
    computed = start != _NEVER
    probability = min(1.0, max(0.0, float(x[plan.initial])))  # sums of probabilities can overshoot 1 by an ulp
    nnz = int(np.diff(plan.matrix.indptr)[computed].sum())
    return Reachability(probability, done, int(computed.sum()), nnz, name)
