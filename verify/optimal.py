"""The best achievable probability of acceptance within the horizon (the optimality gap).

Value iteration on the product MDP (paper Definition 6) over joint actions:
``V_0(s, q) = [q accepting]`` and

``V_{k+1}(s, q) = max_a sum_{s'} P(s' | s, a) V_k(s', δ(q, L(s')))``,

the optimum over all (history-dependent, centralized) joint policies of the probability
that the trace is accepted after ``k`` more moves. Joint states are numbered agent 0 first
(:mod:`verify.model`); agents may differ in their numbers of states and actions.

Only the reachable part is built and iterated, so the time follows it, not the product of
the agents' state spaces:

* The product states are explored forward from the start, one breadth-first layer at a time
  with array operations (every joint action of the whole layer at once, the successors from
  each agent's padded sparse transitions, the automaton state and the state index as in
  :mod:`verify.chain`); states ``H`` moves away are reached but not expanded, and product
  states in a sink of the automaton are two fixed values (1 accepting, 0 the trap).
* ``V_k`` is needed only at the states at most ``H - k`` moves from the start: in
  breadth-first order a prefix of the states, so late iterations shrink; a state ``b`` moves
  from the accepting states has ``V_k = 0`` exactly for ``k < b`` and joins at ``k = b`` (one
  backward breadth-first search, :mod:`verify.reach`'s); the iteration stops once an iterate
  equals the previous one bit for bit on the states still needed.
* The backup runs in a compiled kernel (rows shared out among the cores on large models).

Agents move independently, ``P(s' | s, a) = prod_i P_i(s'_i | s_i, a_i)``, and the kernel sums
agent by agent in the order of the former dense backup (one contraction per agent, agent 0
innermost, each agent's successors in its transition order), so the numbers are the same
to the last bit.

The limit is on the entries of the explored MDP (states × joint actions × padded joint
successors), counted before each layer is expanded: :data:`DEFAULT_MAX_ENTRIES`. A model whose
joint cells within the horizon (the product of the cells each agent reaches alone, one per
automaton state at least) already pass it is refused at once, before the exploration.
"""

from __future__ import annotations

import math

import numpy as np

from tlkit.errors import AutomatonTooLargeError
from verify.chain import _ACCEPT, _SINKS, _Branching, _product
from verify.model import check_automaton, check_model
from verify.reach import _NEVER, _prange, _table, compiled, joins, needed_prefix

__all__ = ["DEFAULT_MAX_ENTRIES", "optimal_probability", "optimal_probabilities", "product_entries"]

#: Limit on the entries of the explored product MDP (states × joint actions × joint successors,
#: padded): 4 bytes each, and about a nanosecond each per iteration.
DEFAULT_MAX_ENTRIES = 30_000_000

#: From this many entries on, the rows of each backup are shared out among the cores. Each
#: backup ends at a barrier, so a thread that a busy machine holds back stalls the others: on
#: 150x150 with one agent (2.4M entries, about 5 ms per backup) two threads of a loaded two-core
#: machine took 17.8 s against 4.8 s on one. The numbers do not depend on it.
PARALLEL_ENTRIES = 1 << 24


def _width(branching: _Branching, team) -> tuple[int, int]:
    """Joint actions and padded joint successors of one joint state."""
    return (math.prod(int(a) for a in team.action_shape),
            math.prod(int(s.shape[-1]) for s in branching.successors))


def product_entries(team, n_q: int) -> int:
    """The most entries the optimum may explore: every product state × joint actions × padded joint successors."""
    branching = _Branching.of(team)
    actions, successors = _width(branching, team)
    return int(n_q) * math.prod(int(s) for s in team.state_shape) * actions * successors


def optimal_probability(model, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> float:
    """Maximal ``P(accepted within model.horizon)`` over joint policies, from the start.

    Raises:
        AutomatonTooLargeError: the reachable product MDP has more than ``max_entries`` entries
            (checked before each layer is expanded).
    """
    start = np.asarray(model.team.start, dtype=np.int64)[None, :]
    return float(optimal_probabilities(model, start, max_entries=max_entries)[0])


def _refuse(count: int, limit: int, what: str) -> AutomatonTooLargeError:
    return AutomatonTooLargeError(
        f"the product MDP needs {what}{count:,} entries per iteration, over the limit of {limit:,} (states reachable "
        "within the horizon x joint actions x joint successors)")


def _reachable_cells(branching: _Branching, starts: np.ndarray, horizon: int) -> int:
    """The product over agents of the cells each reaches within ``horizon`` moves on its own (any actions).

    The joint cells reachable within the horizon are about as many (agents move independently);
    each agent's breadth-first search takes one array step per move.
    """
    total = 1
    for agent, successors in enumerate(branching.successors):
        seen = np.zeros(successors.shape[0], dtype=bool)
        frontier = np.unique(starts[:, agent])
        seen[frontier] = True
        for _ in range(horizon):
            nxt = np.unique(successors[frontier].ravel())
            frontier = nxt[~seen[nxt]]
            if not frontier.size:
                break
            seen[frontier] = True
        total *= int(seen.sum())
    return total


class _Explored:
    """The reachable product MDP in breadth-first order: per expanded state its joint cells and the
    row of every successor entry (``(R, actions * successors)``; the two sinks are rows ``R`` and ``R + 1``)."""

    def __init__(self, model, table: np.ndarray, starts: np.ndarray, max_entries: int) -> None:
        team = model.team
        layout, _, encoder, index = _product(model, table)
        self.layout = layout
        self.branching = branching = _Branching.of(team)
        n_actions, n_successors = _width(branching, team)
        width = n_actions * n_successors
        if width > max_entries:
            raise _refuse(width, max_entries, "")
        cells = _reachable_cells(branching, starts, int(model.horizon))
        if cells * width > max_entries:  # refused at once: the joint cells alone pass the limit
            raise _refuse(cells * width, max_entries, "about ")
        self.actions = np.stack(np.unravel_index(np.arange(n_actions), tuple(int(a) for a in team.action_shape)),
                                axis=-1).astype(np.int64)
        start_keys = encoder.keys(layout.joint(starts), np.full(starts.shape[0], int(model.fsa.initial)))
        frontier = index.add_new(start_keys[start_keys >= 0])
        layers, parts, entries, horizon = [frontier], [], 0, int(model.horizon)
        while frontier.size and len(layers) <= horizon:  # states H moves away need no successors
            entries += frontier.size * width
            if entries > max_entries:
                raise _refuse(entries, max_entries, "more than ")
            cells, q = layout.cells_of(frontier // layout.n_q), frontier % layout.n_q
            keys = encoder.keys(self._successors(cells), q[:, None, None]).reshape(frontier.size, width)
            fresh = index.add_new(keys[keys >= 0])
            parts.append((keys, cells))
            frontier = fresh
            layers.append(frontier)
        self.ordered = np.concatenate(layers)
        self.depth = np.repeat(np.arange(len(layers)), [layer.size for layer in layers])
        size = self.ordered.size
        sink_row = {code: size + offset for offset, code in enumerate(_SINKS)}
        self.succ = np.empty((sum(p[0].shape[0] for p in parts), width), dtype=np.int32 if size + 2 < 2**31 else np.int64)
        self.cells = np.empty((self.succ.shape[0], layout.n_agents), dtype=np.int64)
        row = 0
        for keys, cells in parts:
            ids = np.where(keys >= 0, index.lookup(np.where(keys >= 0, keys, 0)),
                           np.where(keys == _ACCEPT, sink_row[_ACCEPT], sink_row[_SINKS[1]]))
            self.succ[row:row + keys.shape[0]] = ids
            self.cells[row:row + keys.shape[0]] = cells
            row += keys.shape[0]
        self.start_rows = np.where(start_keys >= 0, index.lookup(np.where(start_keys >= 0, start_keys, 0)),
                                   np.where(start_keys == _ACCEPT, sink_row[_ACCEPT], sink_row[_SINKS[1]]))

    def _successors(self, cells: np.ndarray) -> np.ndarray:
        """Joint successor indices ``(F, joint actions, padded joint successors)``, agent 0 varying fastest."""
        count, weights = cells.shape[0], self.layout.weights
        joint = np.zeros((count, self.actions.shape[0], 1), dtype=np.int64)
        for agent in reversed(range(cells.shape[1])):  # the last agent slowest: the order of the sums
            succ = self.branching.successors[agent][cells[:, agent][:, None], self.actions[None, :, agent]]
            joint = (joint[:, :, :, None] + succ[:, :, None, :] * weights[agent]).reshape(count, self.actions.shape[0], -1)
        return joint


def _backup_python(succ, cells, actions, codes, values, offsets, n_actions, widths, rows, join, x, y, scratch, counters,
                   bases):  # pragma: no cover - compiled by numba
    """Value iteration in place over the rows ``[0, rows[j])`` at step ``j``; returns (steps, buffer of the last).

    Row ``i``'s entry for joint action ``a`` and successor combination ``c`` (agent 0 fastest)
    is ``succ[i, a * K + c]``; agent ``t``'s probability of its part is read from its padded
    table ``values[codes[offsets[t] + (cell * n_actions[t] + action) * widths[t] + k]]`` (the distinct
    probabilities and per entry its index, as in :mod:`verify.reach`: a table that stays in cache). The sum over
    the combination is nested, agent 0 innermost, each level starting from 0.0: the order of
    one sparse product per agent. Row ``i`` is computed from step ``join[i]`` on: before, its
    value is exactly 0 (no accepting state is that few moves away).
    """
    agents = widths.size
    n_joint_actions = actions.shape[0]
    combos = 1
    for t in range(agents):
        combos *= widths[t]
    for j in range(rows.size):
        r = rows[j]
        if r == 0:
            return j, j % 2
        changed = 0
        for i in _prange(r):
            if join[i] > j + 1:  # V is 0 until the accepting states are within reach
                continue
            best = -1.0
            if agents == 1:  # the same sums without the nesting
                width = np.uint64(widths[0])
                e = np.uint64(i) * np.uint64(n_joint_actions) * width
                b = np.uint64(offsets[0] + cells[i, 0] * n_actions[0] * widths[0])
                for _a in range(n_joint_actions):
                    total = 0.0
                    for _ in range(width):
                        total += values[codes[b]] * x[succ[e]]
                        e += np.uint64(1)
                        b += np.uint64(1)
                    if total > best:
                        best = total
                y[i] = best
                if best != x[i]:
                    changed += 1
                continue
            acc, k, base = scratch[i], counters[i], bases[i]
            e = np.uint64(i) * np.uint64(n_joint_actions * combos)
            for a in range(n_joint_actions):
                for t in range(agents):
                    acc[t] = 0.0
                    k[t] = 0
                    base[t] = offsets[t] + (cells[i, t] * n_actions[t] + actions[a, t]) * widths[t]
                for _ in range(combos):
                    acc[0] += values[codes[base[0] + k[0]]] * x[succ[e]]
                    e += np.uint64(1)
                    k[0] += 1
                    t = 0
                    while t < agents - 1 and k[t] == widths[t]:
                        k[t] = 0
                        acc[t + 1] += values[codes[base[t + 1] + k[t + 1]]] * acc[t]
                        acc[t] = 0.0
                        t += 1
                        k[t] += 1
                if acc[agents - 1] > best:
                    best = acc[agents - 1]
            y[i] = best
            if best != x[i]:
                changed += 1
        if changed == 0:
            return j + 1, (j + 1) % 2
        x, y = y, x
    return rows.size, rows.size % 2



def optimal_probabilities(model, starts: np.ndarray, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> np.ndarray:
    """:func:`optimal_probability` from each of ``starts`` ``(k, n_agents)``: one value iteration for all of them.

    The states reachable from any of the starts are explored together, so a model verified from
    several start states (a random initial state) costs one iteration, not one per start.

    Raises:
        AutomatonTooLargeError: as :func:`optimal_probability`.
    """
    check_model(model)
    table = check_automaton(model.fsa)
    starts = np.asarray(starts, dtype=np.int64).reshape(-1, len(model.team.state_shape))
    explored = _Explored(model, table, starts, int(max_entries))
    final = np.zeros(table.shape[0], dtype=bool)
    final[list(model.fsa.accepting)] = True
    x0 = np.concatenate([final[explored.ordered % explored.layout.n_q], [True, False]]).astype(np.float64)
    horizon = int(model.horizon)
    # iteration k (1..H) computes the expanded states at most H - k moves away: a prefix in breadth-first order
    rows = np.minimum(needed_prefix(explored.depth, horizon), explored.succ.shape[0]).astype(np.int64)
    branching = explored.branching
    probs = np.concatenate([p.ravel() for p in branching.probabilities]).astype(np.float64)
    offsets = np.concatenate([[0], np.cumsum([p.size for p in branching.probabilities])[:-1]]).astype(np.int64)
    n_actions = np.array([p.shape[1] for p in branching.probabilities], dtype=np.int64)
    widths = np.array([p.shape[2] for p in branching.probabilities], dtype=np.int64)
    agents = widths.size
    count = explored.succ.shape[0]
    buffers = (x0.copy(), x0.copy())
    kernel = compiled(_backup_python, parallel=explored.succ.size >= PARALLEL_ENTRIES, iterates=True)
    flat = explored.succ.reshape(-1).view(np.uint32 if explored.succ.dtype == np.int32 else np.uint64)
    total = x0.size  # the states, then the two sinks; only the expanded ones have entries
    width = explored.succ.shape[1]
    indptr = np.minimum(np.arange(total + 1, dtype=np.uint64), np.uint64(count)) * np.uint64(width)
    expanded = np.where(np.arange(total) < count, 1, _NEVER).astype(np.int32)
    join = joins(indptr, flat, expanded, x0 > 0)  # the sinks' rows (never computed) get _NEVER
    codes, values = _table(probs)
    _, which = kernel(flat, explored.cells, explored.actions, codes, values, offsets, n_actions, widths, rows, join,
                      *buffers, np.zeros((count, agents)), np.zeros((count, agents), dtype=np.int64),
                      np.zeros((count, agents), dtype=np.int64))
    return np.minimum(1.0, buffers[which][explored.start_rows])
