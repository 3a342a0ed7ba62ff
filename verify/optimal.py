"""The best achievable probability of acceptance within the horizon (the optimality gap).

Value iteration on the product MDP (paper Definition 6) over joint actions:
``V_0(s, q) = [q accepting]`` and

``V_{k+1}(s, q) = max_a sum_{s'} P(s' | s, a) V_k(s', δ(q, L(s')))``,

the optimum over all (history-dependent, centralized) joint policies of the probability
that the trace is accepted after ``k`` more moves. Agents move independently, so
``P(s' | s, a) = prod_i P_i(s'_i | s_i, a_i)`` and the sum is a sequence of one-agent
contractions, each a sparse ``(S_i * A_i, S_i)`` matrix (agent ``i``'s CSR transitions)
times the values reshaped along agent ``i``'s axis — never a dense transition tensor and
never the joint matrix. Joint states are numbered agent 0 first (:mod:`verify.model`);
agents may differ in their numbers of states and actions.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from learners.model.team import joint_index, joint_states
from tlkit.errors import AutomatonTooLargeError
from verify.model import check_automaton, check_model, sink_states
from verify.rollout import Labels

__all__ = ["DEFAULT_MAX_ENTRIES", "optimal_probability", "optimal_probabilities", "product_entries"]

#: Limit on the entries of the largest intermediate array, ``n_q * prod_i(S_i * A_i)``.
DEFAULT_MAX_ENTRIES = 30_000_000


def product_entries(team, n_q: int) -> int:
    """Entries of the largest array of one backup: ``n_q * prod_i(S_i * A_i)`` (exact)."""
    return int(n_q) * math.prod(int(s) * int(a) for s, a in zip(team.state_shape, team.action_shape, strict=True))


def _matrices(team) -> list[sp.csr_matrix]:
    """Per agent the CSR ``(S_i * A_i, S_i)``: row ``s * A_i + a`` is ``P_i(. | s, a)``."""
    out = []
    for agent in team.agents:
        rows = agent.n_states * agent.n_actions
        out.append(sp.csr_matrix((np.asarray(agent.probabilities), np.asarray(agent.successors),
                                  np.asarray(agent.indptr)), shape=(rows, agent.n_states)))
    return out


def _backup(values: np.ndarray, next_q: np.ndarray, matrices: list[sp.csr_matrix], team) -> np.ndarray:
    """One Bellman step: ``values (n_q, J)`` -> ``(n_q, J)``."""
    n_q, joint = next_q.shape
    states, actions = tuple(team.state_shape), tuple(team.action_shape)
    w = values[next_q, np.arange(joint)[None, :]].reshape((n_q,) + states)
    for i, matrix in enumerate(matrices):  # contract agent i's next state into its (state, action) pair
        front = np.moveaxis(w, 1 + i, 0)
        rest = front.shape[1:]
        w = np.moveaxis(np.asarray(matrix @ front.reshape(front.shape[0], -1)).reshape((-1,) + rest), 0, 1 + i)
    w = w.reshape((n_q,) + tuple(x for pair in zip(states, actions, strict=True) for x in pair))
    return w.max(axis=tuple(range(2, 2 + 2 * len(states), 2))).reshape(n_q, joint)


def optimal_probability(model, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> float:
    """Maximal ``P(accepted within model.horizon)`` over joint policies, from the start.

    Raises:
        AutomatonTooLargeError: one backup's arrays would exceed ``max_entries`` entries
            (checked before anything is allocated).
    """
    start = np.asarray(model.team.start, dtype=np.int64)[None, :]
    return float(optimal_probabilities(model, start, max_entries=max_entries)[0])


def optimal_probabilities(model, starts: np.ndarray, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> np.ndarray:
    """:func:`optimal_probability` from each of ``starts`` ``(k, n_agents)``: one value iteration for all of them.

    The values of every joint state come out of the same backups, so a model verified from
    several start states (a random initial state) costs one iteration, not one per start.

    Raises:
        AutomatonTooLargeError: as :func:`optimal_probability`.
    """
    check_model(model)
    table = check_automaton(model.fsa)
    team = model.team
    size = product_entries(team, table.shape[0])
    if size > max_entries:
        raise AutomatonTooLargeError(
            f"the product MDP needs {size:,} entries per iteration, over the limit of {max_entries:,}"
        )
    shape = tuple(int(n) for n in team.state_shape)
    joint = np.arange(math.prod(shape), dtype=np.int64)
    states = joint_states(joint, shape)
    valuation = Labels(team).valuation(states)
    next_q = table[:, valuation]
    final = np.zeros(table.shape[0], dtype=bool)
    final[list(model.fsa.accepting)] = True
    sinks = sink_states(table)
    values = np.repeat(final.astype(np.float64)[:, None], joint.size, axis=1)
    matrices = _matrices(team)
    for _ in range(int(model.horizon)):
        values = _backup(values, next_q, matrices, team)
        values[sinks] = final[sinks, None]  # keep sinks exact (no 0.9999999999999999)
    first = joint_index(np.asarray(starts, dtype=np.int64).reshape(-1, len(shape)), shape)
    q = table[int(model.fsa.initial), valuation[first]]
    return np.minimum(1.0, values[q, first])
