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

from verify.reach import _absorbing, compiled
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


#: Predecessor entries (H x states) kept from the forward pass; beyond, segments are recomputed from checkpoints.
_KEPT = 1 << 23


class _Steps:
    """One max-product step over a chain's transitions, grouped by target state (a compiled kernel)."""

    def __init__(self, matrix: sp.csr_matrix) -> None:
        by_target = sp.csr_matrix(matrix.T)  # row j: the transitions into j
        by_target.sort_indices()
        self.indptr = by_target.indptr.astype(np.int64)
        self.sources = by_target.indices.astype(np.int64)
        self.logs = np.log(by_target.data)
        self.size = matrix.shape[0]
        self._kernel = compiled(_max_product_python)

    def __call__(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``delta_t`` and each state's best predecessor from ``delta_{t-1}``."""
        out = np.empty(self.size)
        best = np.empty(self.size, dtype=np.int64)
        self._kernel(self.indptr, self.sources, self.logs, delta, out, best)
        return out, best


def _max_product_python(indptr, sources, logs, delta, out, best):  # pragma: no cover - compiled by numba
    """``out[j] = max_k delta[sources[k]] + logs[k]`` over the transitions ``k`` into ``j``, and
    ``best[j]`` the source of the first (lowest) of the maxima; -inf and -1 for a state nothing enters."""
    for j in range(indptr.size - 1):
        top = -np.inf
        arg = -1
        for k in range(indptr[j], indptr[j + 1]):
            value = delta[sources[k]] + logs[k]
            if arg == -1 or value > top:
                top = value
                arg = sources[k]
        out[j] = top
        best[j] = arg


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
    keep_all = horizon * size <= _KEPT  # every step's predecessors fit: one pass, no recomputing
    every = horizon if keep_all else max(1, math.isqrt(max(horizon - 1, 0)) + 1)
    delta = np.full(size, -np.inf)
    delta[int(initial)] = 0.0
    checkpoints, kept = {0: delta}, []
    for t in range(1, horizon + 1):
        delta, back = step(delta)
        if keep_all:
            kept.append(back)
        elif t % every == 0:
            checkpoints[t] = delta
    ending = np.where(accepting, -np.inf, delta)
    last = int(np.argmax(ending))
    if not np.isfinite(ending[last]):
        return None
    path = [last]
    for start in sorted(checkpoints, reverse=True):
        if start >= horizon:
            continue
        best = kept
        if not keep_all:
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



def violation_of(chain, horizon: int, names: tuple[str, ...], model=None, policy=None) -> ViolationRecord | None:
    """The most probable violating path of an induced chain (:class:`verify.ProductChain`) as the report shows it.

    A path that ends in a collapsed sink (the ``trap``) has no cell there in the chain; with the
    ``model`` and the ``policy`` the chain was induced by, the cell shown is the most probable one
    of those whose entry led into the sink (the move's probability stays that of all of them).

    Args:
        names: the automaton states' names (:func:`verify.model.state_names`).
    """
    path = most_probable_violation(chain.matrix, chain.accepting, horizon, initial=chain.initial)
    if path is None:
        return None
    cells = np.array(chain.cells[path.states])
    if model is not None and policy is not None and cells.shape[0] >= 2 and (cells[-1] < 0).all():
        entered = _entered(model, policy, cells[-2], int(chain.automaton[path.states[-2]]),
                           int(chain.automaton[path.states[-1]]))
        if entered is not None:
            cells[-1] = entered
    return ViolationRecord(path.log_probability, cells, tuple(names[int(q)] for q in chain.automaton[path.states]),
                           path.steps)


#: Joint successors looked through for the cell entering a sink (beyond, the cell is not shown).
_ENTRIES = 1 << 12


def _entered(model, policy, cells: np.ndarray, q: int, sink: int) -> np.ndarray | None:
    """The most probable joint successor of ``cells`` (automaton state ``q``) whose entry leads to ``sink``."""
    from learners.model.team import joint_states
    from verify.model import check_automaton, checked_actions
    from verify.rollout import Labels

    team = model.team
    actions = checked_actions(policy, cells[None, :], np.array([q]), tuple(int(n) for n in team.action_shape))[0]
    options = []
    for agent, (cell, action) in enumerate(zip(cells, actions, strict=True)):
        successors, probabilities, _ = team.agents[agent].padded()
        keep = probabilities[cell, action] > 0
        options.append((successors[cell, action][keep], probabilities[cell, action][keep]))
    shape = tuple(len(p) for _, p in options)
    if math.prod(shape) > _ENTRIES:
        return None
    picks = joint_states(np.arange(math.prod(shape), dtype=np.int64), shape)  # (M, n_agents) indices into options
    joint = np.column_stack([s[picks[:, i]] for i, (s, _) in enumerate(options)])
    prob = np.prod(np.column_stack([p[picks[:, i]] for i, (_, p) in enumerate(options)]), axis=1)
    table = check_automaton(model.fsa)
    into = table[q, Labels(team).valuation(joint)] == sink
    if not into.any():
        return None
    return joint[np.flatnonzero(into)[np.argmax(prob[into])]]
