"""The most probable violating path of an induced chain: the counterexample of an exact verdict.

A path of the chain ``s_0 s_1 ... s_H`` (``s_0`` its initial state, ``H`` moves) *violates* the
spec when ``s_H`` is not accepting: the chain's exact probability (:func:`verify.verifier.exact_fields`)
is that of the paths that end accepting, so the paths that do not are what a probability below 1
is made of. Of those, the most probable is found by max-product dynamic programming (Viterbi's
algorithm) over the ``H`` moves, in log space, where products become sums and nothing
underflows:

    delta_0(s) = 0 at the initial state, -inf elsewhere;
    delta_t(j) = max_i delta_{t-1}(i) + log P(i, j);

the path ends at the non-accepting state of largest ``delta_H`` and is read back through each
step's best predecessor (ties: the lowest state number, so the path is reproducible). Each step
is one pass over the chain's transitions, grouped by target. Memory stays at about
``2 sqrt(H)`` vectors of the chain's size: ``delta`` is kept every ``k = ceil(sqrt(H))`` steps
and each segment's predecessors are recomputed from its checkpoint when the path is read back.

A path that enters an absorbing state (the collapsed ``trap``, or the ``accept`` sink) stays
there with probability 1, so the path is reported up to that state only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from verify.reach import _absorbing
from verify.results import ViolationRecord

__all__ = ["ViolatingPath", "most_probable_violation", "violation_of"]


@dataclass(frozen=True, slots=True)
class ViolatingPath:
    """The most probable path of the chain that does not end accepting.

    Attributes:
        log_probability: the natural logarithm of its probability.
        states: ``(L,)`` the chain's states along it, ``L <= H + 1`` (it stops at an absorbing state).
        steps: ``(L,)`` the probability of each move into ``states[t]`` (1 at ``t = 0``).
    """

    log_probability: float
    states: np.ndarray
    steps: np.ndarray

    @property
    def probability(self) -> float:
        return math.exp(self.log_probability)


class _Steps:
    """One max-product step over a chain's transitions, grouped by target state."""

    def __init__(self, matrix: sp.csr_matrix) -> None:
        by_target = sp.csr_matrix(matrix.T)  # row j: the transitions into j
        by_target.sort_indices()
        self.sources = by_target.indices.astype(np.int64)
        self.logs = np.log(by_target.data)
        counts = np.diff(by_target.indptr)
        self.targets = np.flatnonzero(counts)
        self.starts = by_target.indptr[:-1][self.targets]
        self.counts = counts[self.targets]
        self.size = matrix.shape[0]

    def __call__(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``delta_t`` and each state's best predecessor from ``delta_{t-1}``."""
        values = delta[self.sources] + self.logs
        out = np.full(self.size, -np.inf)
        best = np.full(self.size, -1, dtype=np.int64)
        if self.targets.size:
            top = np.maximum.reduceat(values, self.starts)
            out[self.targets] = top
            where = np.where(values == np.repeat(top, self.counts), np.arange(values.size), values.size)
            best[self.targets] = self.sources[np.minimum.reduceat(where, self.starts)]
        return out, best


def most_probable_violation(matrix: sp.csr_matrix, accepting: np.ndarray, horizon: int, *,
                            initial: int = 0) -> ViolatingPath | None:
    """The most probable ``horizon``-move path from ``initial`` that ends outside ``accepting``.

    Args:
        matrix: ``(S, S)`` row-stochastic CSR (an induced chain's ``matrix``).
        accepting: ``(S,)`` bool, the accepting states.
        horizon: the moves ``H >= 0``.
        initial: the first state.

    Returns:
        The path, or None when every path ends accepting (the exact probability is 1).
    """
    accepting = np.asarray(accepting, dtype=bool)
    size, horizon = int(matrix.shape[0]), int(horizon)
    step = _Steps(sp.csr_matrix(matrix))
    every = max(1, math.isqrt(max(horizon - 1, 0)) + 1)
    delta = np.full(size, -np.inf)
    delta[int(initial)] = 0.0
    checkpoints = {0: delta}
    for t in range(1, horizon + 1):
        delta = step(delta)[0]
        if t % every == 0:
            checkpoints[t] = delta
    ending = np.where(accepting, -np.inf, delta)
    last = int(np.argmax(ending))
    if not np.isfinite(ending[last]):
        return None
    path = [last]
    for start in sorted(checkpoints, reverse=True):
        if start >= horizon:
            continue
        delta, best = checkpoints[start], []
        for _ in range(start, min(start + every, horizon)):
            delta, back = step(delta)
            best.append(back)
        for back in reversed(best):
            path.append(int(back[path[-1]]))
    states = np.array(path[::-1], dtype=np.int64)
    probabilities = np.ones(states.size)
    rows = sp.csr_matrix(matrix)
    for t in range(1, states.size):
        probabilities[t] = rows[states[t - 1], states[t]]
    absorbing = _absorbing(rows)
    stop = np.flatnonzero(absorbing[states])
    length = int(stop[0]) + 1 if stop.size else states.size
    return ViolatingPath(float(ending[last]), states[:length], probabilities[:length])



def violation_of(chain, horizon: int, names: tuple[str, ...]) -> ViolationRecord | None:
    """The most probable violating path of an induced chain (:class:`verify.ProductChain`) as the report shows it.

    Args:
        names: the automaton states' names (:func:`verify.model.state_names`).
    """
    path = most_probable_violation(chain.matrix, chain.accepting, horizon, initial=chain.initial)
    if path is None:
        return None
    return ViolationRecord(path.log_probability, np.asarray(chain.cells[path.states]),
                           tuple(names[int(q)] for q in chain.automaton[path.states]), path.steps)
