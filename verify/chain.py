"""The Markov chain a deterministic policy induces on (joint state × automaton state).

Built breadth-first from the start with array operations only: the Python loop runs once
per breadth-first layer, each layer one batched ``policy.act`` call and a few array
operations over all of the layer's states and their joint successors. Product states
whose automaton state is an accepting sink collapse into one ``accept`` state, those in
a rejecting sink (the trap) into one ``trap`` state: nothing after them changes the
verdict, and the chain shrinks by a factor of the number of joint cells for each.

The successors of a layer come from each agent's padded sparse transitions
(``AgentMDP.padded()``), combined agent by agent (a Kronecker product batched over the
layer): never a dense transition tensor. Joint indices follow the team's convention, agent
0 most significant (:func:`learners.model.team.joint_index`).

Two tables keep the layers cheap when they fit in memory (they do for the products that
exact analysis can afford): the automaton state that entering each joint state leads to
from each automaton state (the valuation computed once per joint state), and a dense
key -> state index table, so that finding the new states of a layer costs a gather rather
than a sort of everything seen so far. Larger key spaces fall back to an open-addressing hash
table of the keys seen (sized by the states found, not by the key space) and to computing the
valuations of each layer's successors: either way a layer costs time in proportion to its own
states and successors, so the whole chain costs time in proportion to its reachable part.

Sizes are checked before they are allocated: before a layer is expanded, its successor
entries are counted from the agents' own branching (a product over agents per state), and the
chain is refused once they would pass ``max_transitions``; the layer is then expanded in
chunks of at most ``_CHUNK_ENTRIES`` padded entries, and refused as soon as its states pass
``max_states``. Either refusal names the limit and the option that raises it.

State numbering: 0 is the initial state; then breadth-first order (within a layer by chunk,
within a chunk by increasing key); then ``accept`` and ``trap`` when reachable. Rows come out in that
order, so the CSR matrix is written directly, without a COO detour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from learners.model.team import joint_index, joint_states, joint_weights
from tlkit.errors import AutomatonTooLargeError
from tlkit.units import format_bytes
from verify.budget import DEFAULT_EXACT_MEMORY, chain_bytes, chain_limits
from verify.model import check_automaton, check_model, checked_actions, sink_states
from verify.reach import compiled
from verify.rollout import Labels

__all__ = ["DEFAULT_MAX_STATES", "DEFAULT_MAX_TRANSITIONS", "ProductChain", "induced_chain"]

#: Default limits on the states and transitions of an induced chain: the most that fit
#: :data:`verify.budget.DEFAULT_EXACT_MEMORY` (one agent; each state with at least one transition).
#: A chain is checked against the budget in bytes (:func:`verify.budget.chain_bytes`) unless counts are given.
DEFAULT_MAX_STATES, DEFAULT_MAX_TRANSITIONS = chain_limits(DEFAULT_EXACT_MEMORY)
#: Successor entries (padded) expanded at once: a layer is expanded in chunks of this many.
_CHUNK_ENTRIES = 1 << 22

#: Largest key space indexed by a dense table (int32 entries: 128 MB at the limit).
_DENSE_KEYS = 1 << 25
#: Largest joint-cell space whose valuations are computed once up front.
_DENSE_JOINT = 1 << 22

_ACCEPT = -1
_TRAP = -2
_SINKS = (_ACCEPT, _TRAP)


@dataclass(frozen=True, slots=True)
class ProductChain:
    """A discrete-time Markov chain on product states.

    Attributes:
        matrix: ``(S, S)`` CSR float64, row-stochastic, column indices sorted within each
            row; sinks carry a self-loop.
        cells: ``(S, n_agents)`` int64 joint state of each state, ``-1`` for the collapsed sinks.
        automaton: ``(S,)`` int64 automaton state (for ``accept``/``trap``, the sink's state).
        accepting: ``(S,)`` bool, the states labelled ``accept``.
        absorbing: ``(S,)`` bool, the collapsed sinks.
        initial: index of the initial state (0).
    """

    matrix: sp.csr_matrix
    cells: np.ndarray
    automaton: np.ndarray
    accepting: np.ndarray
    absorbing: np.ndarray
    initial: int = 0

    @property
    def n_states(self) -> int:
        return int(self.matrix.shape[0])

    @property
    def n_transitions(self) -> int:
        return int(self.matrix.nnz)


@dataclass(frozen=True, slots=True)
class _Layout:
    """How product states are encoded as int64 keys: ``joint * n_q + q``, the joint index agent 0 first."""

    shape: tuple[int, ...]
    n_q: int

    @property
    def n_agents(self) -> int:
        return len(self.shape)

    @property
    def n_joint(self) -> int:
        return math.prod(self.shape)

    @property
    def weights(self) -> np.ndarray:
        return joint_weights(self.shape)

    def joint(self, cells: np.ndarray) -> np.ndarray:
        return joint_index(cells, self.shape)

    def cells_of(self, joint: np.ndarray) -> np.ndarray:
        return joint_states(joint, self.shape)


class _DenseIndex:
    """Key -> state index in a flat table; ``-1`` for keys not seen yet."""

    def __init__(self, n_keys: int) -> None:
        self.table = np.full(n_keys, -1, dtype=np.int32)
        self.size = 0

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        return self.table[keys]

    def add_new(self, keys: np.ndarray) -> np.ndarray:
        """Number the distinct unseen ``keys`` (in increasing key order); return them sorted."""
        unseen = keys[self.table[keys] < 0]
        stamp = -2 - np.arange(unseen.size, dtype=np.int32)
        self.table[unseen] = stamp  # one write per distinct key survives: its representative
        fresh = np.sort(unseen[self.table[unseen] == stamp])
        self.table[fresh] = np.arange(self.size, self.size + fresh.size, dtype=np.int32)
        self.size += fresh.size
        return fresh


def _probe_python(table, ids, keys, out):  # pragma: no cover - compiled by numba
    """``out[k]``: the index stored for ``keys[k]`` in the open-addressing table, ``-1`` if absent."""
    mask = np.uint64(table.size - 1)
    for k in range(keys.size):
        key = keys[k]
        slot = ((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(17)) & mask
        while table[slot] != key and table[slot] != -1:
            slot = (slot + np.uint64(1)) & mask
        out[k] = ids[slot] if table[slot] == key else -1
    return out


def _insert_python(table, ids, keys, values):  # pragma: no cover - compiled by numba
    """Store ``keys[k] -> values[k]`` (keys distinct and absent) in the open-addressing table."""
    mask = np.uint64(table.size - 1)
    for k in range(keys.size):
        slot = ((np.uint64(keys[k]) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(17)) & mask
        while table[slot] != -1:
            slot = (slot + np.uint64(1)) & mask
        table[slot] = keys[k]
        ids[slot] = values[k]


class _HashIndex:
    """The same mapping for key spaces too large for a table: an open-addressing hash table of the keys seen.

    Its size follows the states found (at most half full, doubled when it would pass that), so
    a lookup costs the same whether the chain has 10^3 states or 10^7, and memory is at most
    64 bytes per state. New states are numbered as :class:`_DenseIndex` numbers them.
    """

    def __init__(self) -> None:
        self.table = np.full(1 << 10, -1, dtype=np.int64)
        self.ids = np.zeros(1 << 10, dtype=np.int64)
        self.size = 0

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        flat = np.ascontiguousarray(keys, dtype=np.int64).ravel()
        out = compiled(_probe_python)(self.table, self.ids, flat, np.empty(flat.size, dtype=np.int64))
        return out.reshape(np.shape(keys))

    def add_new(self, keys: np.ndarray) -> np.ndarray:
        fresh = np.unique(keys[self.lookup(keys) < 0])
        if 2 * (self.size + fresh.size) > self.table.size:
            used = self.table >= 0
            old_keys, old_ids = self.table[used], self.ids[used]
            capacity = self.table.size
            while 2 * (self.size + fresh.size) > capacity:
                capacity *= 2
            self.table = np.full(capacity, -1, dtype=np.int64)
            self.ids = np.zeros(capacity, dtype=np.int64)
            compiled(_insert_python)(self.table, self.ids, old_keys, old_ids)
        compiled(_insert_python)(self.table, self.ids, fresh, np.arange(self.size, self.size + fresh.size))
        self.size += fresh.size
        return fresh


def _sink_codes(fsa, table: np.ndarray) -> np.ndarray:
    """``(n_q,)``: ``_ACCEPT``/``_TRAP`` for sink states, 0 for the others."""
    sinks = sink_states(table)
    accepting = np.zeros(table.shape[0], dtype=bool)
    accepting[list(fsa.accepting)] = True
    return np.where(sinks & accepting, _ACCEPT, np.where(sinks, _TRAP, 0))


@dataclass(frozen=True, slots=True)
class _Branching:
    """Per agent its padded successors and probabilities ``(S_i, A_i, K_i)`` (``AgentMDP.padded()``)."""

    successors: tuple[np.ndarray, ...]
    probabilities: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, team) -> _Branching:
        padded = [agent.padded() for agent in team.agents]
        return cls(tuple(p[0] for p in padded), tuple(p[1] for p in padded))


def _successors(branching: _Branching, weights: np.ndarray, cells: np.ndarray, actions: np.ndarray):
    """Joint successor indices and probabilities ``(F, K_0 * ... * K_{n-1})`` of ``F`` joint states.

    Agent 0 varies slowest, so a row's joint indices increase (padding aside).
    """
    count = cells.shape[0]
    joint = np.zeros((count, 1), dtype=np.int64)
    prob = np.ones((count, 1))
    for agent in range(cells.shape[1]):  # a Kronecker product over agents, batched over states
        c, a = cells[:, agent], actions[:, agent]
        succ, p = branching.successors[agent][c, a], branching.probabilities[agent][c, a]
        joint = (joint[:, :, None] + succ[:, None, :] * weights[agent]).reshape(count, -1)
        prob = (prob[:, :, None] * p[:, None, :]).reshape(count, -1)
    return joint, prob


class _Encoder:
    """Product keys (or sink codes) of joint states entered from automaton states.

    With few joint states, the automaton state (or sink code) reached by entering each
    joint state from each automaton state is tabulated once: one gather per successor.
    """

    def __init__(self, labels: Labels, layout: _Layout, table: np.ndarray, codes: np.ndarray) -> None:
        self.labels, self.layout, self.table, self.codes = labels, layout, table, codes
        self.entered = None
        if layout.n_joint <= _DENSE_JOINT and layout.n_joint * layout.n_q <= _DENSE_KEYS:
            q = table[:, self._valuation(np.arange(layout.n_joint, dtype=np.int64))]
            self.entered = np.where(codes[q] < 0, codes[q], q).astype(np.int32)

    def _valuation(self, joint: np.ndarray) -> np.ndarray:
        parts = [self.labels.valuation(self.layout.cells_of(chunk))
                 for chunk in np.array_split(joint, max(1, joint.size // (1 << 20)))]
        return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)

    def keys(self, joint: np.ndarray, q_before: np.ndarray) -> np.ndarray:
        if self.entered is not None:
            q = self.entered[q_before, joint]
            return np.where(q < 0, q, joint * self.layout.n_q + q)
        q = self.table[q_before, self._valuation(joint.ravel()).reshape(joint.shape)]
        code = self.codes[q]
        return np.where(code < 0, code, joint * self.layout.n_q + q)


def _product(model, table: np.ndarray):
    """How product states of ``model`` are keyed and found: ``(layout, sink codes, encoder, empty index)``.

    Shared by the induced chain and the optimum's exploration (:mod:`verify.optimal`).
    """
    layout = _Layout(tuple(int(n) for n in model.team.state_shape), table.shape[0])
    if layout.n_joint * layout.n_q >= 2**62:
        raise AutomatonTooLargeError("the product state space does not fit 64-bit keys")
    codes = _sink_codes(model.fsa, table)
    encoder = _Encoder(Labels(model.team), layout, table, codes)
    n_keys = layout.n_joint * layout.n_q
    index = _DenseIndex(n_keys) if n_keys <= _DENSE_KEYS else _HashIndex()
    return layout, codes, encoder, index


def induced_chain(model, policy, *, max_states: int | None = None, max_transitions: int | None = None,
                  memory_budget: int | None = None) -> ProductChain:
    """The chain ``policy`` induces in ``model``, restricted to states reachable from the start.

    Args:
        model: a :class:`verify.model.Model`.
        policy: a deterministic :class:`verify.model.Policy`.
        max_states: refuse chains with more states (None: the memory budget decides).
        max_transitions: refuse chains with more transitions (checked before each expansion; None: the budget).
        memory_budget: bytes the chain may hold (:func:`verify.budget.chain_bytes`; None:
            :data:`verify.budget.DEFAULT_EXACT_MEMORY`), when neither count is given.

    Raises:
        AutomatonTooLargeError: over the budget, or more than ``max_states`` reachable states or
            ``max_transitions`` transitions (the message names the limit and the options ``--max-states`` /
            ``--max-transitions``).
        PolicyError: the policy returns actions of the wrong shape or range.
    """
    check_model(model)
    table = check_automaton(model.fsa)
    team = model.team
    layout, codes, encoder, index = _product(model, table)
    branching = _Branching.of(team)
    budget = _Budget(branching, max_states, max_transitions, memory_budget)
    action_shape = tuple(int(n) for n in team.action_shape)
    start = np.asarray(team.start, dtype=np.int64)[None, :]
    first = int(encoder.keys(layout.joint(start), np.array([int(model.fsa.initial)]))[0])
    frontier = index.add_new(np.array([first])) if first >= 0 else np.empty(0, dtype=np.int64)
    layers, rows = [frontier], _Rows()
    while frontier.size:
        cells, q = layout.cells_of(frontier // layout.n_q), frontier % layout.n_q
        actions = checked_actions(policy, cells, q, action_shape)
        budget.expand(cells, actions, len(layers))
        fresh = []
        for part in range(0, frontier.size, budget.chunk):
            where = slice(part, part + budget.chunk)
            joint, prob = _successors(branching, layout.weights, cells[where], actions[where])
            keys = encoder.keys(joint, q[where, None])
            fresh.append(index.add_new(keys[keys >= 0]))
            budget.states(index.size)
            rows.add(keys, prob, index)
        frontier = np.concatenate(fresh)
        layers.append(frontier)
    final = np.zeros(table.shape[0], dtype=bool)
    final[list(model.fsa.accepting)] = True
    return _assemble(layout, codes, final, first, np.concatenate(layers), rows)


class _Budget:
    """The chain's limits, checked before each allocation: successor entries per layer, states per chunk.

    Without explicit counts the limit is the memory budget in bytes (:func:`verify.budget.chain_bytes`);
    a count given replaces the budget for that count, and the other keeps the budget's own limit.
    """

    def __init__(self, branching: _Branching, max_states: int | None, max_transitions: int | None,
                 memory: int | None) -> None:
        self.branching = branching
        self.agents = len(branching.successors)
        self.memory = int(DEFAULT_EXACT_MEMORY if memory is None else memory)
        self.by_bytes = max_states is None and max_transitions is None
        states, transitions = chain_limits(self.memory, self.agents)
        self.max_states = states if max_states is None else int(max_states)
        self.max_transitions = transitions if max_transitions is None else int(max_transitions)
        self.transitions = self.size = 0
        padded = math.prod(int(s.shape[-1]) for s in branching.successors)  # one state's expansion, padding included
        if padded > self.max_transitions:
            raise AutomatonTooLargeError(
                f"one joint state of the induced chain may have {padded:,} successors (the product of the agents' "
                f"branching), over the limit of {self.max_transitions:,} transitions; raise it with "
                "--max-transitions N (Settings.max_transitions)")
        self.chunk = max(1, _CHUNK_ENTRIES // padded)

    def expand(self, cells: np.ndarray, actions: np.ndarray, layer: int) -> None:
        """Count the layer's successor entries (per state, the product of each agent's) before expanding it."""
        count = np.ones(cells.shape[0])
        for agent in range(cells.shape[1]):
            p = self.branching.probabilities[agent][cells[:, agent], actions[:, agent]]
            count *= (p > 0).sum(axis=1)
        self.transitions += int(count.sum())
        self._check_bytes(f"by breadth-first layer {layer}")
        if self.transitions > self.max_transitions:
            raise AutomatonTooLargeError(
                f"the induced chain has more than {self.max_transitions:,} transitions (the limit; "
                f"{self.transitions:,} successors by breadth-first layer {layer}); raise it with "
                "--max-transitions N (Settings.max_transitions)")

    def states(self, size: int) -> None:
        self.size = size
        self._check_bytes("so far")
        if size > self.max_states:
            raise AutomatonTooLargeError(f"the induced chain has more than {self.max_states:,} states (the limit); "
                                         "raise it with --max-states N (Settings.max_states)")

    def _check_bytes(self, when: str) -> None:
        need = chain_bytes(self.size, self.transitions, self.agents)
        if self.by_bytes and need > self.memory:
            raise AutomatonTooLargeError(
                f"the induced chain would hold about {format_bytes(need)} ({self.size:,} states and "
                f"{self.transitions:,} transitions {when}), over the memory budget of {format_bytes(self.memory)} "
                "for exact analysis (verify.budget); set explicit limits with --max-states N and --max-transitions N "
                "(Settings.max_states, Settings.max_transitions, Settings.memory_budget)")


class _Rows:
    """CSR rows of the layers so far: sink entries summed per row and placed last."""

    def __init__(self) -> None:
        self.indices: list[np.ndarray] = []
        self.data: list[np.ndarray] = []
        self.counts: list[np.ndarray] = []
        self.sinks_hit: set[int] = set()

    def add(self, keys: np.ndarray, prob: np.ndarray, index) -> None:
        normal = keys >= 0
        columns = np.where(normal, index.lookup(np.where(normal, keys, 0)), 0)
        mass = [np.where(keys == code, prob, 0.0).sum(axis=1) for code in _SINKS]
        self.sinks_hit.update(code for code, m in zip(_SINKS, mass, strict=True) if (m > 0).any())
        columns = np.column_stack([columns] + [np.full(keys.shape[0], code) for code in _SINKS])
        values = np.column_stack([np.where(normal, prob, 0.0)] + mass)
        keep = values > 0
        self.indices.append(columns[keep].astype(np.int32 if index.size < 2**31 else np.int64))
        self.data.append(values[keep])
        self.counts.append(keep.sum(axis=1))


def _assemble(layout, codes, final, first, ordered, rows: _Rows) -> ProductChain:
    """Place the sinks, number them and build the CSR matrix."""
    sink_list = [code for code in _SINKS if code in rows.sinks_hit or first == code]
    n_normal = ordered.size
    size = n_normal + len(sink_list)
    kind = np.int32 if size < 2**31 else np.int64
    indices = np.concatenate([part.astype(kind, copy=False) for part in rows.indices]
                             + [np.arange(n_normal, size, dtype=kind)])  # the sinks' self-loops last
    sink = np.flatnonzero(indices < 0)  # entries into a sink still hold its code: -1 - position in _SINKS
    where = np.array([n_normal + sink_list.index(code) if code in sink_list else -1 for code in _SINKS], dtype=kind)
    indices[sink] = where[-1 - indices[sink]]
    data = np.concatenate(rows.data + [np.ones(len(sink_list))])
    counts = np.concatenate(rows.counts + [np.ones(len(sink_list), dtype=np.int64)])
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(indices.dtype)
    matrix = sp.csr_matrix((data, indices, indptr), shape=(size, size))
    matrix.sort_indices()  # within a row: earlier layers, then later ones, then the sinks
    cells = np.full((size, layout.n_agents), -1, dtype=np.int64)
    cells[:n_normal] = layout.cells_of(ordered // layout.n_q)
    automaton = np.empty(size, dtype=np.int64)
    automaton[:n_normal] = ordered % layout.n_q
    for offset, code in enumerate(sink_list):
        automaton[n_normal + offset] = int(np.flatnonzero(codes == code)[0])
    absorbing = np.zeros(size, dtype=bool)
    absorbing[n_normal:] = True
    accepting = np.zeros(size, dtype=bool)
    accepting[:n_normal] = final[automaton[:n_normal]]
    if _ACCEPT in sink_list:
        accepting[n_normal + sink_list.index(_ACCEPT)] = True
    initial = 0 if first >= 0 else n_normal + sink_list.index(first)
    for array in (cells, automaton, absorbing, accepting):
        array.setflags(write=False)
    return ProductChain(matrix, cells, automaton, accepting, absorbing, initial)
