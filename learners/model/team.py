"""The paper's Markov game, written once: a team of finite MDPs and what their states mean.

A :class:`Team` is a tuple of per-agent finite MDPs (paper Definition 2: agents move
independently, the joint action is the Cartesian product of their actions) and, per agent, the
robustness of every proposition in each of its states (Problem 5: ``-inf`` where the agent
cannot serve the proposition). Learning (the product, the compiled kernels), the PettingZoo
view, rollouts, the induced chain and the exact and optimal probabilities all read this one
model; the grid world (:mod:`learners.model.grid`) and Gymnasium's explicit-model environments
(:mod:`learners.model.toytext`) are two makers of it.

Conventions, used everywhere in tlkit:

* **Transitions** are sparse, CSR-like: row ``r = state * n_actions + action`` of an agent lists
  its successors ``successors[indptr[r]:indptr[r+1]]`` (distinct, increasing) with probabilities
  ``probabilities[...]`` (positive, summing to 1). Never a dense ``(S, A, S)`` tensor.
* **Sampling** draws one uniform ``u`` in ``[0, 1)`` per agent and step and takes the first
  successor whose cumulative probability exceeds ``u`` (:attr:`AgentMDP.cumulative`; the last
  cumulative entry of a row is exactly 1). The compiled kernels and the vectorized rollouts
  apply the same rule, so the same draws give the same moves.
* **Nominal move**: each state-action pair also names one of its successors, the move made
  without noise (:attr:`AgentMDP.nominal`: the grid's intended move; by default the most
  likely successor, the lowest state among ties). Greedy evaluations and the breadth-first
  optimal makespan run on these deterministic moves.
* **Joint index**: joint state ``(s_0, ..., s_{n-1})`` is
  ``numpy.ravel_multi_index(states, (S_0, ..., S_{n-1}))`` — agent 0 most significant, mixed
  radix when agents differ; joint actions likewise over ``(A_0, ..., A_{n-1})``.
* **Labels**: proposition ``p`` has robustness ``max_i robustness[i][p, s_i]`` at joint state
  ``s`` (max over the capable agents); it holds iff that is ``> 0``, so iff it holds for one of
  the agents. A valuation is an int whose bit ``p`` says whether ``propositions[p]`` holds
  (:mod:`automata.valuation`).
* **Derived views** (another name or start, other nominal moves, reordered propositions) come
  from :meth:`AgentMDP.replace` and :meth:`Team.replace`, which keep every field not changed.

The compiled training kernels (:mod:`learners.qlearning.kernels`) hold twins of the sampling
rule, the joint index and the labels; the tests replay them against the methods here.

Example:
    >>> import numpy as np
    >>> line = AgentMDP.deterministic("A", np.array([[0, 1], [0, 2], [1, 2]]), start=0)  # left, right
    >>> team = Team((line, line.renamed("B")), ("end",), (np.array([[-1.0, -1.0, 1.0]]),) * 2)
    >>> team.joint_index(np.array([[0, 2], [2, 1]])).tolist(), team.n_joint_states
    ([2, 7], 9)
    >>> team.valuation(np.array([[0, 2], [1, 1]])).tolist()
    [1, 0]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from automata.valuation import valuation_index
from tlkit.errors import BudgetExceededError, ShapeError

__all__ = ["AgentMDP", "Team", "FlatTeam", "transition_bytes", "joint_weights", "joint_index", "joint_states",
           "proposition_robustness"]

#: Bytes per stored transition: an int64 successor, a float64 probability and its cumulative sum.
_BYTES_PER_TRANSITION = 24


def transition_bytes(rows: int, transitions: int) -> int:
    """Bytes an :class:`AgentMDP` with ``rows`` state-action pairs and ``transitions`` entries holds.

    A row pointer and a nominal successor per state-action pair (int64 each), and
    :data:`_BYTES_PER_TRANSITION` per transition.
    """
    return 8 * (rows + 1) + 8 * rows + _BYTES_PER_TRANSITION * transitions


def joint_weights(shape: Sequence[int]) -> np.ndarray:
    """``(n,)`` int64 place values of the joint index over sizes ``shape``: agent 0 most significant.

    Example:
        >>> joint_weights((3, 4, 5)).tolist()
        [20, 5, 1]
    """
    sizes = np.asarray(tuple(shape), dtype=np.int64)
    return np.concatenate([np.cumprod(sizes[:0:-1])[::-1], [1]]).astype(np.int64)


def joint_index(states: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """``(...)`` int64 joint indices of in-range ``states (..., n)`` over sizes ``shape`` (unchecked).

    The same as ``numpy.ravel_multi_index(states, shape)``; :meth:`Team.joint_index` checks first.
    """
    return np.asarray(states, dtype=np.int64) @ joint_weights(shape)


def joint_states(index: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """``(..., n)`` int64 states of joint indices ``index (...)`` over sizes ``shape`` (the inverse)."""
    index = np.asarray(index, dtype=np.int64)
    return np.stack(np.unravel_index(index, tuple(shape)), axis=-1).astype(np.int64, copy=False)


def proposition_robustness(tables: Sequence[np.ndarray], states: np.ndarray) -> np.ndarray:
    """``(B, n_props)`` robustness of each proposition at in-range joint states ``states (B, n)`` (unchecked).

    Per proposition ``p`` the max over the agents ``i`` of ``tables[i][p, states[:, i]]`` (paper
    Problem 5; ``-inf`` where no agent serves it): one gather per agent. :meth:`Team.proposition_robustness`
    checks the states first.
    """
    out = np.full((states.shape[0], tables[0].shape[0]), -np.inf)
    for i, table in enumerate(tables):
        np.maximum(out, table[:, states[:, i]].T, out=out)
    return out


def _most_likely(indptr: np.ndarray, successors: np.ndarray, probabilities: np.ndarray, rows: int) -> np.ndarray:
    """Per row, the successor of largest probability (the first, so the lowest state, among ties)."""
    counts = np.diff(indptr)
    best = np.maximum.reduceat(probabilities, indptr[:-1]) if rows else np.zeros(0)
    top = np.flatnonzero(probabilities == np.repeat(best, counts))
    rows_of_top = np.repeat(np.arange(rows), counts)[top]
    first = np.unique(rows_of_top, return_index=True)[1]
    return successors[top[first]]


def _running_sums(probabilities: np.ndarray, indptr: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Cumulative probabilities within each row, summed left to right (exactly as a loop over the row would).

    One array step per position in a row (the largest out-degree), not per row.
    """
    out = probabilities.copy()
    for k in range(1, int(counts.max()) if counts.size else 0):
        at = indptr[:-1][counts > k] + k
        out[at] = out[at - 1] + probabilities[at]
    return out


def _frozen(array: Any, dtype: Any) -> np.ndarray:
    out = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class AgentMDP:
    """One agent's finite MDP with sparse transitions (validated on construction).

    Attributes:
        name: the agent's name.
        n_states, n_actions: sizes; states are ``0..n_states-1``, actions ``0..n_actions-1``.
        start: the start state.
        indptr: ``(n_states * n_actions + 1,)`` int64 row pointers (row ``s * n_actions + a``).
        successors: ``(nnz,)`` int64 successor states, distinct and increasing within a row.
        probabilities: ``(nnz,)`` float64, positive, each row summing to 1 (within 1e-9).
        action_names: one name per action (default ``a0, a1, ...``).
        nominal: ``(n_states, n_actions)`` int64, the move made without noise: a successor of each
            pair (default: its most likely successor, the lowest state among ties).
        cumulative: ``(nnz,)`` float64 cumulative probabilities within each row (running sums, left
            to right), the last exactly 1.
    """

    name: str
    n_states: int
    n_actions: int
    start: int
    indptr: np.ndarray = field(repr=False)
    successors: np.ndarray = field(repr=False)
    probabilities: np.ndarray = field(repr=False)
    action_names: tuple[str, ...] = ()
    nominal: np.ndarray | None = field(default=None, repr=False)
    cumulative: np.ndarray = field(init=False, repr=False)
    _width: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        for key in ("n_states", "n_actions", "start"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ShapeError(f"agent {self.name!r}: {key} must be an integer, found {value!r}")
            put(self, key, int(value))
        if self.n_states < 1 or self.n_actions < 1:
            raise ShapeError(f"agent {self.name!r}: needs at least one state and one action, "
                             f"found {self.n_states} states and {self.n_actions} actions")
        if not 0 <= self.start < self.n_states:
            raise ShapeError(f"agent {self.name!r}: start {self.start} is outside [0, {self.n_states})")
        indptr = _frozen(self.indptr, np.int64)
        successors = _frozen(self.successors, np.int64)
        probabilities = _frozen(self.probabilities, np.float64)
        rows = self.n_states * self.n_actions
        if indptr.shape != (rows + 1,) or indptr[0] != 0 or indptr[-1] != successors.size:
            raise ShapeError(f"agent {self.name!r}: indptr must have {rows + 1} entries from 0 to the number of "
                             f"transitions ({successors.size}), found shape {indptr.shape}")
        counts = np.diff(indptr)
        if (counts < 1).any():
            s, a = divmod(int(np.flatnonzero(counts < 1)[0]), self.n_actions)
            raise ShapeError(f"agent {self.name!r}: state {s}, action {a} has no successor")
        if successors.shape != probabilities.shape or successors.ndim != 1:
            raise ShapeError(f"agent {self.name!r}: successors {successors.shape} and probabilities "
                             f"{probabilities.shape} must be equal 1-D shapes")
        if successors.size and (successors.min() < 0 or successors.max() >= self.n_states):
            raise ShapeError(f"agent {self.name!r}: successors must be states in [0, {self.n_states})")
        if not np.isfinite(probabilities).all() or (probabilities <= 0).any():
            raise ShapeError(f"agent {self.name!r}: transition probabilities must be finite and positive")
        row_of = np.repeat(np.arange(rows), counts)
        first = np.zeros(successors.size, dtype=bool)
        first[indptr[:-1]] = True
        if (~first & (np.diff(successors, prepend=-1) <= 0)).any():
            raise ShapeError(f"agent {self.name!r}: successors must be distinct and increasing within each row")
        sums = np.bincount(row_of, weights=probabilities, minlength=rows)
        bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-9)
        if bad.size:
            s, a = divmod(int(bad[0]), self.n_actions)
            raise ShapeError(f"agent {self.name!r}: the probabilities of state {s}, action {a} sum to "
                             f"{float(sums[bad[0]])!r}, not 1")
        cumulative = _running_sums(probabilities, indptr, counts)
        cumulative[indptr[1:] - 1] = 1.0
        names = tuple(str(n) for n in self.action_names) or tuple(f"a{k}" for k in range(self.n_actions))
        if len(names) != self.n_actions:
            raise ShapeError(f"agent {self.name!r}: {len(names)} action names for {self.n_actions} actions")
        nominal = (_most_likely(indptr, successors, probabilities, rows).reshape(self.n_states, self.n_actions)
                   if self.nominal is None else self.nominal)
        nominal = _frozen(nominal, np.int64)
        if nominal.shape != (self.n_states, self.n_actions):
            raise ShapeError(f"agent {self.name!r}: nominal moves must have shape ({self.n_states}, "
                             f"{self.n_actions}), found {nominal.shape}")
        keys = row_of * self.n_states + successors  # increasing: rows in order, successors within each
        wanted = np.arange(rows, dtype=np.int64) * self.n_states + nominal.ravel()
        at = np.minimum(np.searchsorted(keys, wanted), max(keys.size - 1, 0))
        missing = np.flatnonzero(keys[at] != wanted)
        if missing.size:
            s, a = divmod(int(missing[0]), self.n_actions)
            raise ShapeError(f"agent {self.name!r}: the nominal move {int(nominal.ravel()[missing[0]])} of state {s}, "
                             f"action {a} is not one of its successors")
        for key, value in (("indptr", indptr), ("successors", successors), ("probabilities", probabilities),
                           ("cumulative", _frozen(cumulative, np.float64)), ("action_names", names),
                           ("nominal", nominal), ("_width", int(counts.max()))):
            put(self, key, value)

    # -- makers ---------------------------------------------------------------------------------

    @classmethod
    def deterministic(cls, name: str, moves: np.ndarray, *, start: int,
                      action_names: Sequence[str] = ()) -> AgentMDP:
        """An agent whose action ``a`` in state ``s`` always leads to ``moves[s, a]``."""
        moves = np.asarray(moves, dtype=np.int64)
        if moves.ndim != 2:
            raise ShapeError(f"agent {name!r}: moves must be (n_states, n_actions), found {moves.shape}")
        rows = moves.size
        return cls(name, moves.shape[0], moves.shape[1], start, np.arange(rows + 1), moves.ravel(),
                   np.ones(rows), tuple(action_names), moves)

    @classmethod
    def from_entries(cls, name: str, n_states: int, n_actions: int, rows: np.ndarray, successors: np.ndarray,
                     probabilities: np.ndarray, *, start: int, action_names: Sequence[str] = (),
                     nominal: np.ndarray | None = None) -> AgentMDP:
        """From unordered ``(row, successor, probability)`` entries; duplicates are summed, zeros dropped.

        ``row = state * n_actions + action``; ``nominal`` as in :class:`AgentMDP`.
        """
        rows, successors = np.asarray(rows, dtype=np.int64), np.asarray(successors, dtype=np.int64)
        probabilities = np.asarray(probabilities, dtype=np.float64)
        if not rows.shape == successors.shape == probabilities.shape or rows.ndim != 1:
            raise ShapeError(f"agent {name!r}: rows, successors and probabilities must be equal 1-D shapes")
        n_rows = int(n_states) * int(n_actions)
        if rows.size and (rows.min() < 0 or rows.max() >= n_rows):
            raise ShapeError(f"agent {name!r}: rows must be in [0, {n_rows})")
        if successors.size and (successors.min() < 0 or successors.max() >= n_states):
            raise ShapeError(f"agent {name!r}: successors must be states in [0, {n_states})")
        key = rows * int(n_states) + successors
        unique, inverse = np.unique(key, return_inverse=True)
        summed = np.bincount(inverse, weights=probabilities, minlength=unique.size)
        keep = summed > 0
        unique, summed = unique[keep], summed[keep]
        row_of, succ = np.divmod(unique, int(n_states))
        indptr = np.concatenate([[0], np.cumsum(np.bincount(row_of, minlength=n_rows))])
        return cls(name, int(n_states), int(n_actions), start, indptr, succ, summed, tuple(action_names), nominal)

    @classmethod
    def from_dense(cls, name: str, transition: np.ndarray, *, start: int, action_names: Sequence[str] = (),
                   nominal: np.ndarray | None = None) -> AgentMDP:
        """From ``transition (n_states, n_actions, n_states)`` (for small hand-written models)."""
        transition = np.asarray(transition, dtype=np.float64)
        if transition.ndim != 3 or transition.shape[0] != transition.shape[2]:
            raise ShapeError(f"agent {name!r}: transition must be (n_states, n_actions, n_states), "
                             f"found {transition.shape}")
        s, a, t = np.nonzero(transition)
        return cls.from_entries(name, transition.shape[0], transition.shape[1], s * transition.shape[1] + a, t,
                                transition[s, a, t], start=start, action_names=action_names, nominal=nominal)

    def replace(self, **changes: Any) -> AgentMDP:
        """This MDP with ``changes`` to some of its fields (``name``, ``start``, ``nominal``, ...).

        Every field not named is kept as it is (the nominal moves included); the result is
        validated again. The way to derive an agent from another one: never rebuild it by hand.

        Raises:
            ShapeError: an inconsistent result (a nominal move that is no successor, ...).
        """
        return dataclasses.replace(self, **changes)

    def renamed(self, name: str, *, start: int | None = None) -> AgentMDP:
        """The same MDP under another agent name (and, if given, from another start state)."""
        return self.replace(name=name) if start is None else self.replace(name=name, start=start)

    # -- reading --------------------------------------------------------------------------------

    @property
    def n_transitions(self) -> int:
        return int(self.successors.size)

    @property
    def nbytes(self) -> int:
        return transition_bytes(self.n_states * self.n_actions, self.n_transitions)

    @property
    def max_successors(self) -> int:
        """The most successors of a state-action pair (1: deterministic)."""
        return self._width

    @property
    def is_deterministic(self) -> bool:
        return self.max_successors == 1

    def distribution(self, state: int, action: int) -> tuple[np.ndarray, np.ndarray]:
        """Successors and probabilities of one state-action pair."""
        row = int(state) * self.n_actions + int(action)
        lo, hi = self.indptr[row], self.indptr[row + 1]
        return self.successors[lo:hi], self.probabilities[lo:hi]

    def padded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(successors, probabilities, cumulative)`` each ``(n_states, n_actions, K)``, K the largest row.

        Padding repeats a row's last successor with probability 0 and cumulative 2, so that
        ``(cumulative <= u).sum(-1)`` for ``u`` in ``[0, 1)`` picks a real successor by the
        sampling rule.
        """
        counts = np.diff(self.indptr)
        width = int(counts.max())
        offset = np.arange(width)[None, :]
        inside = offset < counts[:, None]
        index = np.minimum(self.indptr[:-1, None] + offset, self.indptr[1:, None] - 1)
        succ = self.successors[index]
        prob = np.where(inside, self.probabilities[index], 0.0)
        cum = np.where(inside, self.cumulative[index], 2.0)
        shape = (self.n_states, self.n_actions, width)
        return succ.reshape(shape), prob.reshape(shape), cum.reshape(shape)

    def sample(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next states for arrays of states, actions and uniforms in ``[0, 1)`` (the sampling rule).

        The successors whose cumulative probability is ``<= u`` are a prefix of the row (the sums
        never decrease, and the last is 1), so the first one past ``u`` is the row's start plus
        their count: one array step per position in the longest row, not per state.
        """
        rows = np.asarray(states, dtype=np.int64) * self.n_actions + np.asarray(actions, dtype=np.int64)
        lo = self.indptr[rows]
        last = self.indptr[rows + 1] - 1
        pick = lo.copy()
        for k in range(self._width - 1):  # the out-degree (4 with slip), not the batch
            pick += self.cumulative[np.minimum(lo + k, last)] <= u
        return self.successors[pick]

    def dense(self) -> np.ndarray:
        """``(n_states, n_actions, n_states)`` float64 ``P(next | state, action)``, for small models only."""
        out = np.zeros((self.n_states, self.n_actions, self.n_states))
        rows = np.repeat(np.arange(self.n_states * self.n_actions), np.diff(self.indptr))
        out.reshape(-1, self.n_states)[rows, self.successors] = self.probabilities
        return out


@dataclass(frozen=True, slots=True)
class FlatTeam:
    """A team's arrays concatenated over agents, for compiled code.

    Agent ``i``'s row ``s * n_actions[i] + a`` is global row ``row_offset[i] + s * n_actions[i] + a``
    of ``indptr``/``successors``/``cumulative`` and of ``nominal`` (the nominal successors);
    ``robustness`` is ``(n_agents, n_props, max_states)`` padded with ``-inf``.
    """

    n_states: np.ndarray
    n_actions: np.ndarray
    start: np.ndarray
    row_offset: np.ndarray
    indptr: np.ndarray
    successors: np.ndarray
    cumulative: np.ndarray
    robustness: np.ndarray
    nominal: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class Team:
    """A team of agents (per-agent MDPs) and the robustness of each proposition in each agent state.

    Args:
        agents: the agents' MDPs, in the order of every joint axis.
        propositions: proposition names; bit ``p`` of a valuation is ``propositions[p]``.
        robustness: per agent, ``(n_props, n_states_i)`` float64; ``-inf`` where the agent cannot
            serve the proposition. NaN is refused.
        layout: optional facts about where the team lives, for figures and reports (the grid
            maker puts a :class:`learners.model.grid.GridLayout` here); not part of the dynamics.

    Attributes:
        bits: per agent ``(n_states_i,)`` int64, the valuation bits the agent makes true in each
            state (derived from ``robustness``; :meth:`agent_bits`).

    Raises:
        ShapeError: inconsistent shapes, duplicate names, NaN robustness.
    """

    agents: tuple[AgentMDP, ...]
    propositions: tuple[str, ...]
    robustness: tuple[np.ndarray, ...] = field(repr=False)
    layout: Any = field(default=None, repr=False)
    bits: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        agents = tuple(self.agents)
        if not agents or not all(isinstance(a, AgentMDP) for a in agents):
            raise ShapeError("a team needs at least one AgentMDP")
        names = [a.name for a in agents]
        if len(set(names)) != len(names):
            raise ShapeError(f"agent names must be distinct, found {names}")
        props = tuple(str(p) for p in self.propositions)
        if len(set(props)) != len(props):
            raise ShapeError(f"proposition names must be distinct, found {list(props)}")
        if len(self.robustness) != len(agents):
            raise ShapeError(f"robustness needs one table per agent ({len(agents)}), found {len(self.robustness)}")
        tables = []
        for agent, table in zip(agents, self.robustness, strict=True):
            table = _frozen(table, np.float64)
            if table.shape != (len(props), agent.n_states):
                raise ShapeError(f"agent {agent.name!r}: robustness must have shape ({len(props)}, "
                                 f"{agent.n_states}), found {table.shape}")
            if np.isnan(table).any():
                raise ShapeError(f"agent {agent.name!r}: robustness contains NaN")
            tables.append(table)
        put(self, "agents", agents)
        put(self, "propositions", props)
        put(self, "robustness", tuple(tables))
        put(self, "bits", tuple(_frozen(valuation_index((t > 0).T), np.int64) for t in tables))

    def replace(self, **changes: Any) -> Team:
        """This team with ``changes`` to some of its fields (``agents``, ``propositions``, ...), the rest kept.

        The result is validated again. Derive a team from another one this way, never by hand.
        """
        return dataclasses.replace(self, **changes)

    # -- sizes ----------------------------------------------------------------------------------

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def n_props(self) -> int:
        return len(self.propositions)

    @property
    def agent_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.agents)

    @property
    def state_shape(self) -> tuple[int, ...]:
        """``(S_0, ..., S_{n-1})``."""
        return tuple(a.n_states for a in self.agents)

    @property
    def action_shape(self) -> tuple[int, ...]:
        """``(A_0, ..., A_{n-1})``."""
        return tuple(a.n_actions for a in self.agents)

    @property
    def n_joint_states(self) -> int:
        """Exact (a Python int, however large)."""
        return math.prod(self.state_shape)

    @property
    def n_joint_actions(self) -> int:
        return math.prod(self.action_shape)

    @property
    def start(self) -> np.ndarray:
        """``(n_agents,)`` int64 start states."""
        return np.array([a.start for a in self.agents], dtype=np.int64)

    @property
    def nbytes(self) -> int:
        """Bytes of the transitions and robustness tables."""
        return sum(a.nbytes for a in self.agents) + sum(t.nbytes for t in self.robustness)

    @property
    def capable(self) -> np.ndarray:
        """``(n_agents, n_props)`` bool: agent i can make proposition p hold somewhere."""
        return np.array([(t > 0).any(axis=1) for t in self.robustness]).reshape(self.n_agents, self.n_props)

    # -- joint indices --------------------------------------------------------------------------

    def joint_index(self, states: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 joint index of ``states (B, n)``, agent 0 most significant (:func:`joint_index`).

        Raises:
            ShapeError / ValueError: see :meth:`check_states`.
        """
        states = self.check_states(states)
        self._check_joint_fits()
        return joint_index(states, self.state_shape)

    def joint_states(self, index: np.ndarray) -> np.ndarray:
        """``(B, n)`` int64 states of joint indices ``(B,)`` (the inverse of :meth:`joint_index`)."""
        self._check_joint_fits()
        return joint_states(index, self.state_shape)

    def joint_action_index(self, actions: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 joint action of ``actions (B, n)``, agent 0 most significant."""
        return joint_index(self.check_actions(actions), self.action_shape)

    def joint_actions(self, index: np.ndarray) -> np.ndarray:
        """``(B, n)`` int64 actions of joint action indices ``(B,)``."""
        return joint_states(index, self.action_shape)

    def _check_joint_fits(self) -> None:
        if self.n_joint_states >= 2**63:
            raise BudgetExceededError(f"the joint state space has {self.n_joint_states:.3g} states, "
                                      "beyond 64-bit indices")

    # -- labels ---------------------------------------------------------------------------------

    def proposition_robustness(self, states: np.ndarray) -> np.ndarray:
        """``(B, n_props)`` robustness of each proposition, maxed over the agents (Problem 5)."""
        return proposition_robustness(self.robustness, self.check_states(states))

    def valuation(self, states: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 valuation index: bit p set iff proposition p's robustness is > 0.

        The max over the agents is > 0 iff one agent's is, so this is the bitwise or of the
        agents' :attr:`bits`: one gather per agent.
        """
        states = self.check_states(states)
        bits = self.agent_bits()
        out = bits[0][states[:, 0]]
        for i in range(1, self.n_agents):
            out = out | bits[i][states[:, i]]
        return out

    def agent_bits(self) -> tuple[np.ndarray, ...]:
        """Per agent ``(n_states_i,)`` int64: the valuation bits the agent makes true in each state.

        The valuation of a joint state is the bitwise or of its agents' bits.
        """
        return self.bits

    # -- dynamics -------------------------------------------------------------------------------

    def sample(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Next joint states ``(B, n)``: one uniform per agent and step, drawn as ``rng.random((B, n))``."""
        states = self.check_states(states)
        actions = self.check_actions(actions, states.shape[0])
        return self._move(states, actions, rng.random(states.shape))

    def move(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next joint states ``(B, n)`` for given uniforms ``u (B, n)`` in ``[0, 1)`` (the sampling rule)."""
        states = self.check_states(states)
        actions = self.check_actions(actions, states.shape[0])
        u = np.asarray(u, dtype=np.float64)
        if u.shape != states.shape:
            raise ShapeError(f"u must have the shape of states {states.shape}, found {u.shape}")
        return self._move(states, actions, u)

    def _move(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.empty_like(states)
        for i, agent in enumerate(self.agents):  # agents move independently
            out[:, i] = agent.sample(states[:, i], actions[:, i], u[:, i])
        return out

    def check_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as int64 ``(B, n_agents)`` in range.

        Raises:
            ShapeError: not ``(B, n_agents)`` integers.
            ValueError: a state outside its agent's range.
        """
        return self._check(states, self.state_shape, "states")

    def check_actions(self, actions: np.ndarray, batch: int | None = None) -> np.ndarray:
        """``actions`` as int64 ``(B, n_agents)`` in range (and ``B == batch`` if given)."""
        out = self._check(actions, self.action_shape, "actions")
        if batch is not None and out.shape[0] != batch:
            raise ShapeError(f"actions must have shape ({batch}, {self.n_agents}), found {out.shape}")
        return out

    def _check(self, values: np.ndarray, sizes: tuple[int, ...], what: str) -> np.ndarray:
        array = np.asarray(values)
        if array.ndim != 2 or array.shape[1] != self.n_agents:
            raise ShapeError(f"{what} must have shape (B, {self.n_agents}), found {array.shape}")
        if array.size and not np.issubdtype(array.dtype, np.integer):
            raise ShapeError(f"{what} must be integers, found dtype {array.dtype}")
        if array.size:
            low = array.min(axis=0)
            high = array.max(axis=0)
            for i, size in enumerate(sizes):
                if low[i] < 0 or high[i] >= size:
                    raise ValueError(f"{what} of agent {self.agents[i].name!r} must be in [0, {size}), "
                                     f"found {low[i]}..{high[i]}")
        return array.astype(np.int64, copy=False)

    # -- views ----------------------------------------------------------------------------------

    def with_propositions(self, names: Sequence[str]) -> Team:
        """The same team with its robustness rows in the order of ``names`` (an automaton's).

        Raises:
            ShapeError: a name the team does not label.
        """
        missing = [n for n in names if n not in self.propositions]
        if missing:
            raise ShapeError(f"the team labels no proposition {missing[0]!r} (it labels: "
                             f"{', '.join(self.propositions) or 'none'})")
        order = [self.propositions.index(n) for n in names]
        return self.replace(propositions=tuple(names), robustness=tuple(t[order] for t in self.robustness))

    def flat(self) -> FlatTeam:
        """The arrays of every agent concatenated, for compiled code (see :class:`FlatTeam`)."""
        rows = np.array([a.n_states * a.n_actions for a in self.agents], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(rows)[:-1]])
        nnz = np.concatenate([[0], np.cumsum([a.n_transitions for a in self.agents])[:-1]])
        indptr = np.concatenate([a.indptr[:-1] + base for a, base in zip(self.agents, nnz, strict=True)]
                                + [[sum(a.n_transitions for a in self.agents)]]).astype(np.int64)
        robustness = np.full((self.n_agents, self.n_props, max(self.state_shape)), -np.inf)
        for i, table in enumerate(self.robustness):
            robustness[i, :, :table.shape[1]] = table
        nominal: list[np.ndarray] = []
        for a in self.agents:
            assert a.nominal is not None  # filled in on construction
            nominal.append(a.nominal.ravel())
        return FlatTeam(
            n_states=np.array(self.state_shape, dtype=np.int64), n_actions=np.array(self.action_shape, dtype=np.int64),
            start=self.start, row_offset=offsets.astype(np.int64), indptr=indptr,
            successors=np.concatenate([a.successors for a in self.agents]),
            cumulative=np.concatenate([a.cumulative for a in self.agents]), robustness=robustness,
            nominal=np.concatenate(nominal))
