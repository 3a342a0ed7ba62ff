"""Compiled training kernels: many independent Q-learning runs, one thread per run (numba).

Each run (seed) has its own random stream: SplitMix64 over a 64-bit state seeded from
``numpy.random.SeedSequence(seed)``, so a run's tables depend on its seed only, not on the
other seeds trained beside it, the number of threads, or how training is split into chunks.

The kernels read the team model (:class:`learners.model.team.FlatTeam`): per agent, sparse
transitions sampled by the team's rule (one uniform ``w`` per agent and step; the first
successor whose cumulative probability exceeds ``w``), its own numbers of states and actions
(agents may differ), and its robustness table. Joint indices put agent 0 first (most
significant), mixed radix over the agents' own sizes, as :meth:`Team.joint_index`.

``_move``, ``_joint_index``/``_decode``, ``_prop_rho``/``_valuation`` and ``_guard`` are the compiled
twins of the reference rules (:meth:`Team.move`, :func:`learners.model.team.joint_index`,
:meth:`Team.proposition_robustness`/:meth:`Team.valuation`, :func:`learners.spec.guard_robustness.evaluate`);
``tests/test_kernel_replay.py`` replays each against its reference on the same inputs.

Random draws, in order, per step of an episode (the test suite replays them in plain Python):

* semi-decentralized: for each agent ``i``: ``u_i`` then ``v_i`` (explore iff ``u_i < epsilon_i``;
  the action is ``floor(A_i v_i)`` when exploring, else the ``floor(m v_i)``-th of the ``m``
  maximizing actions among the agent's ``A_i``); then for each agent one transition draw ``w_i``.
* centralized: one ``u``, one ``v`` for the joint action (over ``A_0 ... A_{n-1}``), then one
  ``w_i`` per agent.

With ``trace_decay`` > 0 an episode's own steps are updated at its end (:func:`_semi_returns`), so the
lenient rule's draws for them come after the episode's other draws, last step first, agent by agent.

The greedy policy (lowest-index argmax, nominal moves: no slip) is rolled out after every
episode; its makespan is the first step at which the automaton is accepting (``-1``: not within
the step cap). Those rollouts are not counted as environment steps.

The kernels allocate nothing: each thread works in its own rows of the scratch arrays the caller
passes (:func:`workspace`). An array made inside a compiled kernel (``np.empty``, ``copy``, ``reshape``)
makes numba's cache load of it import its whole array implementation, about 50 ms of every command.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import get_thread_id, njit, prange

__all__ = ["KernelModel", "kernel_model", "seed_states", "workspace", "semi_chunk", "centralized_chunk",
           "greedy_semi", "greedy_centralized"]

#: Arrays and scalars the kernels read (built from a :class:`~learners.Product` by :func:`kernel_model`).
#: ``agents`` is ``(4, n)`` int64: per agent its number of states, of actions, its first global
#: transition row and its start state; ``flags`` is ``(3, |Q|)`` bool: terminal, accepting, trap.
#: (Few arrays: the tuple is passed to every helper, and each array field costs a copy per call.)
KernelModel = namedtuple("KernelModel", [
    "agents", "indptr", "successors", "cumulative", "nominal", "agent_rho", "delta", "ops", "args", "offsets",
    "depth", "flags", "weights", "q_start", "rho_max", "dense", "horizon", "deterministic", "table", "crm", "live",
    "update", "alpha_negative", "leniency", "leniency_decay", "temperature", "stop_window", "stop_target",
    "stop_state", "abort", "trace_decay", "keep", "best", "best_state", "learning_until",
])
_N_STATES, _N_ACTIONS, _ROW_OFFSET, _START = 0, 1, 2, 3
_TERMINAL, _ACCEPTING, _TRAP = 0, 1, 2

_INC = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53
#: The update rules, numbered in the order of :data:`learners.model.settings.UPDATES`.
_PLAIN, _HYSTERETIC, _LENIENT, _OPTIMISTIC = 0, 1, 2, 3


def kernel_model(product, horizon: int, *, gamma: float | None = None, crm: bool = False, update: str = "plain",
                 alpha_negative: float = 0.0, leniency: float = 0.0, leniency_decay: float = 1.0,
                 temperature: np.ndarray | None = None, stop_window: int = 0, stop_target: int = -1,
                 stop_state: np.ndarray | None = None, abort: np.ndarray | None = None,
                 trace_decay: float = 0.0, best: np.ndarray | None = None,
                 best_state: np.ndarray | None = None, learning_until: int = -1) -> KernelModel:
    """Bundle a product's arrays (its team's flat arrays, the automaton's tables) for the kernels.

    The reward arrays (``table``, ``weights``, ``rho_max``, ``dense``) are those of the product's
    reward design at the learner's discount ``gamma`` (:meth:`~learners.spec.product.Product.design_at`;
    None: the design's own); ``crm`` turns on counterfactual updates across automaton states.
    ``update`` is the update rule (one of :data:`learners.model.settings.UPDATES`, :func:`_learn`) with
    its parameters; ``temperature`` is the lenient rule's ``(runs, table entries)`` per-entry temperatures
    (updated in place; unused by the other rules). With ``stop_window`` > 0 a run stops once its greedy
    makespan has been ``stop_target`` (the optimum; -1: any satisfying makespan, the same one) after
    ``stop_window`` consecutive episodes, or (``learning_until`` >= 0) once no later episode learns: from episode
    ``learning_until`` on the learning rate is 0 and the tables cannot change; ``stop_state`` is ``(runs, 3)``
    int64 per run: the current streak, the last greedy makespan and the episode it stopped after (-1: running),
    updated in place (:func:`_track`).
    ``abort`` is a ``(1,)`` int64 array the kernels read at every step: once another thread sets it
    non-zero they return at their next step, leaving the episode under way unrecorded (its ``steps``
    stay -1; the tables keep its updates so far). ``trace_decay`` is the lambda of the lambda-returns
    (:func:`_semi_returns`; 0: one-step updates, as Algorithm 1). With ``best`` (``(runs, table entries)``,
    updated in place) each run copies its table there whenever its greedy makespan is shorter than any
    before (:func:`_keep_best`); ``best_state`` is ``(runs, 2)`` int64: that makespan (-1: none yet) and
    the episode after which it was found.
    """
    g, f = product.guards, product.flat
    design = product.design_at(gamma)
    live = np.flatnonzero(~np.asarray(product.terminal_states)).astype(np.int64)
    flags = np.stack([product.terminal_states, product.accepting, product.trap])
    return KernelModel(
        np.stack([f.n_states, f.n_actions, f.row_offset, f.start]).astype(np.int64), f.indptr, f.successors,
        f.cumulative, f.nominal, np.ascontiguousarray(product.agent_robustness), np.ascontiguousarray(product.delta),
        g.ops, g.args, g.offsets, int(g.depth), np.ascontiguousarray(flags),
        design.weights, int(product.q_start), design.rho_max, design.dense, int(horizon),
        bool(f.indptr.size == f.successors.size + 1), design.table, bool(crm), live,
        UPDATE_CODES[update], float(alpha_negative), float(leniency), float(leniency_decay),
        np.ones((1, 1)) if temperature is None else temperature, int(stop_window), int(stop_target),
        np.zeros((1, 3), np.int64) if stop_state is None else stop_state,
        np.zeros(1, np.int64) if abort is None else abort, float(trace_decay), best is not None,
        np.zeros((1, 1)) if best is None else best,
        np.full((1, 2), -1, np.int64) if best_state is None else best_state, int(learning_until),
    )


#: Update rule name -> the kernels' number.
UPDATE_CODES = {"plain": _PLAIN, "hysteretic": _HYSTERETIC, "lenient": _LENIENT, "optimistic": _OPTIMISTIC}


def seed_states(seeds) -> np.ndarray:
    """``(S,)`` uint64 initial SplitMix64 states, one per seed."""
    return np.array([np.random.SeedSequence(int(s)).generate_state(1, np.uint64)[0] for s in seeds], dtype=np.uint64)


@njit(cache=True, inline="always")
def _uniform(rng, s):
    z = rng[s] + _INC
    rng[s] = z
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * _TO_UNIT


@njit(cache=True, inline="always")
def _choose(row, n, eps, rng, s):
    """epsilon-greedy over ``row[:n]`` with uniform tie-breaking; always two draws."""
    u = _uniform(rng, s)
    v = _uniform(rng, s)
    if u < eps:
        return min(int(v * n), n - 1)
    best = row[0]
    for k in range(1, n):
        if row[k] > best:
            best = row[k]
    count = 0
    for k in range(n):
        if row[k] == best:
            count += 1
    pick = min(int(v * count), count - 1)
    for k in range(n):
        if row[k] == best:
            if pick == 0:
                return k
            pick -= 1
    return n - 1


@njit(cache=True, inline="always")
def _argmax(row, n):
    best = 0
    for k in range(1, n):
        if row[k] > row[best]:
            best = k
    return best


@njit(cache=True, inline="always")
def _rowmax(row, n):
    best = row[0]
    for k in range(1, n):
        if row[k] > best:
            best = row[k]
    return best


@njit(cache=True, inline="always")
def _learn(old, target, alpha, m, entry, rng, s):
    """The new value of a table entry holding ``old`` after a step whose TD target is ``target``.

    ``plain`` (Algorithm 1, eq. 4.17): ``old + alpha (target - old)``. ``hysteretic`` (Matignon et al.
    2007): the same with ``alpha_negative`` when the TD error is negative (at most ``alpha``, which a
    schedule may take below it). ``lenient`` (Wei & Luke 2016):
    a negative TD error is ignored with probability ``1 - exp(-leniency T)``, one uniform drawn for it
    (only then), where the entry's temperature ``T`` starts at 1 and is multiplied by ``leniency_decay``
    after each of its updates; ``entry`` is its flat index in the run's table. ``optimistic``
    (distributed Q-learning, Lauer & Riedmiller 2000): ``max(old, target)``, values only increase.
    """
    rule = m.update
    if rule == _PLAIN:
        return old + alpha * (target - old)
    delta = target - old
    if rule == _HYSTERETIC:
        return old + (alpha if delta >= 0.0 else min(m.alpha_negative, alpha)) * delta
    if rule == _OPTIMISTIC:
        return target if target > old else old
    return _lenient(old, delta, alpha, m, entry, rng, s)


@njit(cache=True)
def _lenient(old, delta, alpha, m, entry, rng, s):
    """The lenient rule of :func:`_learn` (not inlined: inlined into the parallel loop it misread the
    temperatures)."""
    t = m.temperature[s, entry]
    m.temperature[s, entry] = t * m.leniency_decay
    if delta >= 0.0:
        return old + alpha * delta
    forgive = 1.0 - np.exp(-m.leniency * t)
    if _uniform(rng, s) >= forgive:
        return old + alpha * delta
    return old


@njit(cache=True, inline="always")
def _semi_entry(Q, i, state, q, action):
    """Flat index of ``Q[s, i, state, q, action]`` in run ``s``'s table."""
    return ((i * Q.shape[2] + state) * Q.shape[3] + q) * Q.shape[4] + action


@njit(cache=True, inline="always")
def _centralized_entry(Q, joint_state, q, joint_action):
    """Flat index of ``Q[s, joint_state, q, joint_action]`` in run ``s``'s table."""
    return (joint_state * Q.shape[2] + q) * Q.shape[3] + joint_action


@njit(cache=True, inline="always")
def _row(m, i, state, action):
    return m.agents[_ROW_OFFSET, i] + state * m.agents[_N_ACTIONS, i] + action


@njit(cache=True, inline="always")
def _move(m, cells, actions, out, rng, s):
    """The team's sampling rule (twin of :meth:`Team.move`): the first successor whose cumulative
    probability exceeds ``w``, one ``w`` per agent in agent order."""
    for i in range(cells.shape[0]):
        w = _uniform(rng, s)
        row = _row(m, i, cells[i], actions[i])
        if m.deterministic:  # one successor per row: row r holds entry r
            out[i] = m.successors[row]
            continue
        k = m.indptr[row]
        last = m.indptr[row + 1] - 1
        while k < last and m.cumulative[k] <= w:
            k += 1
        out[i] = m.successors[k]


@njit(cache=True, inline="always")
def _prop_rho(m, cells, out):
    """Twin of :meth:`Team.proposition_robustness`: per proposition the max over the agents."""
    for p in range(out.shape[0]):
        best = -np.inf
        for i in range(cells.shape[0]):
            v = m.agent_rho[i, p, cells[i]]
            if v > best:
                best = v
        out[p] = best


@njit(cache=True, inline="always")
def _valuation(rho):
    """Twin of :meth:`Team.valuation` (:func:`automata.valuation.valuation_index` of ``rho > 0``)."""
    v = 0
    for p in range(rho.shape[0]):
        if rho[p] > 0.0:
            v |= 1 << p
    return v


@njit(cache=True, inline="always")
def _guard(m, q, rho, stack):
    """Twin of :func:`learners.spec.guard_robustness.evaluate`: guard ``q``'s postfix program on ``rho``."""
    top = 0
    for k in range(m.offsets[q], m.offsets[q + 1]):
        op = m.ops[k]
        if op == 0:
            stack[top] = rho[m.args[k]]
            top += 1
        elif op == 1:
            stack[top] = m.args[k] * m.rho_max
            top += 1
        elif op == 2:
            stack[top - 1] = -stack[top - 1]
        elif op == 3:
            top -= 1
            stack[top - 1] = min(stack[top - 1], stack[top])
        else:
            top -= 1
            stack[top - 1] = max(stack[top - 1], stack[top])
    return stack[0]


@njit(cache=True, inline="always")
def _reward_at(m, q, rho, valuation, stack):
    """The global reward from automaton state ``q`` of a joint state with proposition robustness ``rho`` and
    valuation ``valuation``; returns (reward, next q). The compiled twin of
    :meth:`learners.spec.rewards.RewardDesign.global_reward` on the design's arrays (``m.table``, ``m.dense``),
    replayed against it by the test suite (tests/test_reward_design.py)."""
    nxt = m.delta[q, valuation]
    r = m.table[q, nxt]
    if m.dense:
        r += _guard(m, q, rho, stack)
    return r, nxt


@njit(cache=True, inline="always")
def _reward(m, q, cells, rho, stack):
    """The global reward of entering joint state ``cells`` from automaton state ``q``; returns (reward, next q)."""
    _prop_rho(m, cells, rho)
    return _reward_at(m, q, rho, _valuation(rho), stack)


@njit(cache=True, inline="always")
def _semi_episode(Q, s, rng, eps, m, alpha, gamma, ws, totals):
    cells, new, mixed, act, loc, rho, stack, rho_mixed, val_mixed, path, path_q, path_r = ws
    n = cells.shape[0]
    deferred = m.trace_decay > 0.0
    cells[:] = m.agents[_START]
    q = m.q_start
    totals[:] = 0.0
    steps = 0
    for _ in range(m.horizon):
        if m.abort[0] != 0:
            break
        for i in range(n):  # padded actions (past A_i) are never chosen
            act[i] = _choose(Q[s, i, cells[i], q], m.agents[_N_ACTIONS, i], eps[i], rng, s)
        _move(m, cells, act, new, rng, s)
        for j in range(n):  # local rewards (3.11): only agent j moved
            mixed[:] = cells
            mixed[j] = new[j]
            loc[j] = _reward(m, q, mixed, rho, stack)[0]
        r_global, q2 = _reward(m, q, new, rho, stack)
        done = m.flags[_TERMINAL, q2]
        for i in range(n):  # eq. 4.17 with the reward of eq. 4.14
            r = m.weights[i] * r_global + (1.0 - m.weights[i]) * loc[i]
            if deferred:  # kept for the lambda-returns at the episode's end
                path[steps, 0, i], path[steps, 1, i], path[steps, 2, i] = cells[i], act[i], new[i]
                path_r[steps, i] = r
            else:
                target = r if done else r + gamma * _rowmax(Q[s, i, new[i], q2], m.agents[_N_ACTIONS, i])
                Q[s, i, cells[i], q, act[i]] = _learn(Q[s, i, cells[i], q, act[i]], target, alpha, m,
                                                      _semi_entry(Q, i, cells[i], q, act[i]), rng, s)
            totals[i] += r
        if deferred:
            path_q[steps, 0], path_q[steps, 1] = q, q2
        if m.crm:
            _semi_counterfactual(Q, s, rng, m, alpha, gamma, ws, q)
        cells[:] = new
        q = q2
        steps += 1
        if done:
            break
    if deferred and m.abort[0] == 0:
        _semi_returns(Q, s, rng, m, alpha, gamma, ws, steps)
    return steps


@njit(cache=True, inline="always")
def _lambda_target(m, r, gamma, boot, later, t, steps, done):
    """The lambda-return of step ``t`` of ``steps`` from its reward ``r``, the best value of its successor
    ``boot`` and the lambda-return of step ``t + 1`` ``later`` (Sutton & Barto, eq. 12.3, recursively; a
    max over the successor's row as Q-learning's target): ``r`` at a terminal step, ``r + gamma boot`` at the
    episode's last (truncated) step, else ``r + gamma ((1 - lambda) boot + lambda later)``."""
    if done:
        return r
    if t == steps - 1:
        return r + gamma * boot
    lam = m.trace_decay
    return r + gamma * ((1.0 - lam) * boot + lam * later)


@njit(cache=True, inline="always")
def _semi_returns(Q, s, rng, m, alpha, gamma, ws, steps):
    """With ``trace_decay`` > 0: the episode's own steps, kept in ``path`` (own state, action, next own state
    per agent), ``path_q`` (automaton state before and after) and ``path_r`` (each agent's reward), update
    each agent's table toward its lambda-return, last step first, so each step's return reads its successors'
    values as updated (the offline lambda-return algorithm; Sutton & Barto, section 12.1). CRM's
    counterfactual updates stay one-step and are made during the episode."""
    path, path_q, path_r = ws[9], ws[10], ws[11]
    n = path.shape[2]
    later = ws[4]  # each agent's lambda-return of the step after (the local rewards' array, free once the episode ends)
    for t in range(steps - 1, -1, -1):
        q, q2 = path_q[t, 0], path_q[t, 1]
        done = m.flags[_TERMINAL, q2]
        for i in range(n):
            here, a, there = path[t, 0, i], path[t, 1, i], path[t, 2, i]
            boot = 0.0 if done else _rowmax(Q[s, i, there, q2], m.agents[_N_ACTIONS, i])
            later[i] = _lambda_target(m, path_r[t, i], gamma, boot, later[i], t, steps, done)
            Q[s, i, here, q, a] = _learn(Q[s, i, here, q, a], later[i], alpha, m, _semi_entry(Q, i, here, q, a),
                                         rng, s)


@njit(cache=True, inline="always")
def _semi_counterfactual(Q, s, rng, m, alpha, gamma, ws, q_real):
    """CRM: the step's experience replayed from every other non-terminal automaton state."""
    cells, new, mixed, act, loc, rho, stack, rho_mixed, val_mixed = ws[:9]
    n = cells.shape[0]
    for j in range(n + 1):  # robustness of each one-agent-moved state (rows 0..n-1) and of the new state (n)
        mixed[:] = cells
        if j == n:
            mixed[:] = new
        else:
            mixed[j] = new[j]
        _prop_rho(m, mixed, rho_mixed[j])
        val_mixed[j] = _valuation(rho_mixed[j])
    for k in range(m.live.shape[0]):
        q = m.live[k]
        if q == q_real:
            continue
        r_global, q2 = _reward_at(m, q, rho_mixed[n], val_mixed[n], stack)
        done = m.flags[_TERMINAL, q2]
        for i in range(n):
            r_local = _reward_at(m, q, rho_mixed[i], val_mixed[i], stack)[0]
            r = m.weights[i] * r_global + (1.0 - m.weights[i]) * r_local
            target = r if done else r + gamma * _rowmax(Q[s, i, new[i], q2], m.agents[_N_ACTIONS, i])
            Q[s, i, cells[i], q, act[i]] = _learn(Q[s, i, cells[i], q, act[i]], target, alpha, m,
                                                  _semi_entry(Q, i, cells[i], q, act[i]), rng, s)


@njit(cache=True, inline="always")
def _joint_index(cells, m):
    """Twin of :func:`learners.model.team.joint_index`: agent 0 most significant, mixed radix over the state counts."""
    k = 0
    for i in range(cells.shape[0]):
        k = k * m.agents[_N_STATES, i] + cells[i]
    return k


@njit(cache=True, inline="always")
def _decode(joint, m, out):
    """Twin of :meth:`Team.joint_actions`: joint action -> per-agent actions (agent 0 most significant)."""
    for i in range(out.shape[0] - 1, -1, -1):
        size = m.agents[_N_ACTIONS, i]
        out[i] = joint % size
        joint //= size


@njit(cache=True, inline="always")
def _centralized_episode(Q, s, rng, eps, m, alpha, gamma, ws, totals):
    cells, new, mixed, act, loc, rho, stack, rho_mixed, val_mixed, path, path_q, path_r = ws
    deferred = m.trace_decay > 0.0
    cells[:] = m.agents[_START]
    q = m.q_start
    totals[:] = 0.0
    steps = 0
    here = _joint_index(cells, m)
    for _ in range(m.horizon):
        if m.abort[0] != 0:
            break
        joint = _choose(Q[s, here, q], Q.shape[3], eps, rng, s)
        _decode(joint, m, act)
        _move(m, cells, act, new, rng, s)
        r, q2 = _reward(m, q, new, rho, stack)
        there = _joint_index(new, m)
        done = m.flags[_TERMINAL, q2]
        if deferred:  # kept for the lambda-returns at the episode's end
            path[steps, 0, 0], path[steps, 1, 0], path[steps, 2, 0] = here, joint, there
            path_q[steps, 0], path_q[steps, 1] = q, q2
            path_r[steps, 0] = r
        else:
            target = r if done else r + gamma * _rowmax(Q[s, there, q2], Q.shape[3])
            Q[s, here, q, joint] = _learn(Q[s, here, q, joint], target, alpha, m,
                                          _centralized_entry(Q, here, q, joint), rng, s)
        totals[0] += r
        if m.crm:  # CRM: the same step from every other non-terminal automaton state (rho is the new state's)
            valuation = _valuation(rho)
            for k in range(m.live.shape[0]):
                qc = m.live[k]
                if qc == q:
                    continue
                rc, qc2 = _reward_at(m, qc, rho, valuation, stack)
                tc = rc if m.flags[_TERMINAL, qc2] else rc + gamma * _rowmax(Q[s, there, qc2], Q.shape[3])
                Q[s, here, qc, joint] = _learn(Q[s, here, qc, joint], tc, alpha, m,
                                               _centralized_entry(Q, here, qc, joint), rng, s)
        cells[:] = new
        here = there
        q = q2
        steps += 1
        if done:
            break
    if deferred and m.abort[0] == 0:
        _centralized_returns(Q, s, rng, m, alpha, gamma, ws, steps)
    return steps


@njit(cache=True, inline="always")
def _centralized_returns(Q, s, rng, m, alpha, gamma, ws, steps):
    """As :func:`_semi_returns` for the joint table (``path``'s first column: joint state, joint action, next
    joint state)."""
    path, path_q, path_r = ws[9], ws[10], ws[11]
    later = 0.0
    for t in range(steps - 1, -1, -1):
        here, joint, there = path[t, 0, 0], path[t, 1, 0], path[t, 2, 0]
        q, q2 = path_q[t, 0], path_q[t, 1]
        done = m.flags[_TERMINAL, q2]
        boot = 0.0 if done else _rowmax(Q[s, there, q2], Q.shape[3])
        later = _lambda_target(m, path_r[t, 0], gamma, boot, later, t, steps, done)
        Q[s, here, q, joint] = _learn(Q[s, here, q, joint], later, alpha, m,
                                      _centralized_entry(Q, here, q, joint), rng, s)


def workspace(m: KernelModel, threads: int | None = None) -> tuple[np.ndarray, ...]:
    """The scratch arrays of :func:`semi_chunk` and :func:`centralized_chunk` for model ``m``, one row per
    thread (``threads``: numba's most, ``NUMBA_NUM_THREADS``, by default): an episode's cells, next cells,
    mixed cells, actions, local rewards, proposition robustness, the guard evaluation's stack, the
    robustness and valuations of the one-agent-moved states, the episode's steps for the lambda-returns
    (one row unless ``trace_decay`` > 0) and the episode's reward totals. Nothing in them is read before
    the kernel writes it."""
    if threads is None:
        from numba import config

        threads = int(config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]  # set when numba reads its config
    n, props = m.agents.shape[1], m.agent_rho.shape[1]
    rows = _steps_kept(m)
    t, pad = max(1, threads), _PAD
    return (np.empty((t, n + pad), np.int64), np.empty((t, n + pad), np.int64), np.empty((t, n + pad), np.int64),
            np.empty((t, n + pad), np.int64), np.empty((t, n + pad), np.float64), np.empty((t, props + pad), np.float64),
            np.empty((t, m.depth + 1 + pad), np.float64), np.empty((t, n + 1 + pad, props), np.float64),
            np.empty((t, n + 1 + pad), np.int64), np.empty((t, rows + pad, 3, n), np.int64),
            np.empty((t, rows + pad, 2), np.int64), np.empty((t, rows + pad, n), np.float64),
            np.empty((t, n + pad), np.float64))


#: Elements of slack after each thread's rows in :func:`workspace` (64 bytes of int64 or float64 at least): two
#: threads writing their own small rows must not share a cache line, which costs a third of the throughput.
_PAD = 8


def _steps_kept(m):
    """Rows of an episode's steps kept for the lambda-returns (one unless ``trace_decay`` > 0)."""
    return m.horizon if m.trace_decay > 0.0 else 1


_rows = njit(cache=True, inline="always")(_steps_kept)  # the same rule, for the kernels


@njit(cache=True, inline="always")
def _rows_of(scratch, t, m):
    """Thread ``t``'s rows of :func:`workspace`'s arrays, without their slack: the episode's workspace (the
    first twelve)."""
    n, props, rows = m.agents.shape[1], m.agent_rho.shape[1], _rows(m)
    return (scratch[0][t, :n], scratch[1][t, :n], scratch[2][t, :n], scratch[3][t, :n], scratch[4][t, :n],
            scratch[5][t, :props], scratch[6][t, :m.depth + 1], scratch[7][t, :n + 1], scratch[8][t, :n + 1],
            scratch[9][t, :rows], scratch[10][t, :rows], scratch[11][t, :rows])


@njit(cache=True, inline="always")
def greedy_semi(Q, s, m, ws):
    """Makespan of run ``s``'s greedy joint policy on nominal moves (-1: no acceptance within the cap), in the
    episode workspace ``ws`` (its cells and robustness, free between episodes)."""
    n = m.agents.shape[1]
    cells, rho = ws[0], ws[5]
    cells[:] = m.agents[_START]
    q = m.q_start
    for t in range(1, m.horizon + 1):
        if m.abort[0] != 0:
            return -1
        for i in range(n):
            cells[i] = m.nominal[_row(m, i, cells[i], _argmax(Q[s, i, cells[i], q], m.agents[_N_ACTIONS, i]))]
        _prop_rho(m, cells, rho)
        q = m.delta[q, _valuation(rho)]
        if m.flags[_ACCEPTING, q]:
            return t
        if m.flags[_TRAP, q]:
            return -1
    return -1


@njit(cache=True, inline="always")
def greedy_centralized(Q, s, m, ws):
    """As :func:`greedy_semi` for a centralized table."""
    n = m.agents.shape[1]
    cells, act, rho = ws[0], ws[3], ws[5]
    cells[:] = m.agents[_START]
    q = m.q_start
    for t in range(1, m.horizon + 1):
        if m.abort[0] != 0:
            return -1
        _decode(_argmax(Q[s, _joint_index(cells, m), q], Q.shape[3]), m, act)
        for i in range(n):
            cells[i] = m.nominal[_row(m, i, cells[i], act[i])]
        _prop_rho(m, cells, rho)
        q = m.delta[q, _valuation(rho)]
        if m.flags[_ACCEPTING, q]:
            return t
        if m.flags[_TRAP, q]:
            return -1
    return -1


@njit(cache=True)
def _track(m, s, makespan, e):
    """Run ``s``'s stopping rule after episode ``e`` whose greedy makespan is ``makespan``."""
    st = m.stop_state
    if m.stop_target >= 0:
        ok = makespan == m.stop_target
        st[s, 0] = st[s, 0] + 1 if ok else 0
    elif makespan >= 0:
        st[s, 0] = st[s, 0] + 1 if makespan == st[s, 1] else 1
    else:
        st[s, 0] = 0
    st[s, 1] = makespan
    if st[s, 0] >= m.stop_window or 0 <= m.learning_until <= e + 1:  # settled, or its tables can no longer change
        st[s, 2] = e


@njit(cache=True)
def _stopped(m, s, e, rewards, steps, greedy):
    """Whether run ``s`` has stopped; if so, episode ``e`` of its history is filled: no steps, no reward
    (NaN), the greedy makespan of its frozen tables. (Called, not inlined, as :func:`_lenient`: they write
    arrays of the model.)"""
    if m.stop_state[s, 2] < 0:
        return False
    steps[s, e] = 0
    rewards[s, e, :] = np.nan
    greedy[s, e] = m.stop_state[s, 1]
    return True


@njit(cache=True)
def _keep_best(Q, s, m, makespan, e):
    """Copy run ``s``'s table into ``m.best`` if ``makespan`` (after episode ``e``) is the shortest satisfying
    one so far. (Called, not inlined, as :func:`_stopped`.)"""
    if makespan < 0 or (0 <= m.best_state[s, 0] <= makespan):
        return
    k = 0
    for value in Q[s].flat:  # the table in C order, as a reshape would give it (which would allocate)
        m.best[s, k] = value
        k += 1
    m.best_state[s, 0] = makespan
    m.best_state[s, 1] = e


@njit(cache=True, parallel=True, nogil=True)
def semi_chunk(Q, rng, eps, e0, e1, m, alpha, gamma, rewards, steps, greedy, scratch):
    """Episodes ``[e0, e1)`` of Algorithm 1 for every run; ``Q`` is ``(runs, n, max S_i, |Q|, max A_i)``,
    ``eps`` ``(episodes, n)``: each agent's epsilon per episode; ``alpha`` ``(episodes,)``: the learning rate
    per episode; ``scratch`` from :func:`workspace`. Without
    the GIL: another thread may stop it through ``m.abort``."""
    n = m.agents.shape[1]
    for s in prange(Q.shape[0]):
        t = get_thread_id()
        ws = _rows_of(scratch, t, m)
        totals = scratch[12][t, :n]
        for e in range(e0, e1):
            if m.abort[0] != 0:
                break
            if m.stop_window > 0 and _stopped(m, s, e, rewards, steps, greedy):
                continue
            taken = _semi_episode(Q, s, rng, eps[e], m, alpha[e], gamma, ws, totals)
            makespan = greedy_semi(Q, s, m, ws)
            if m.abort[0] != 0:  # stopped inside the episode or its greedy rollout: not recorded
                break
            steps[s, e] = taken
            rewards[s, e, :] = totals
            greedy[s, e] = makespan
            if m.keep:
                _keep_best(Q, s, m, makespan, e)
            if m.stop_window > 0:
                _track(m, s, greedy[s, e], e)


@njit(cache=True, parallel=True, nogil=True)
def centralized_chunk(Q, rng, eps, e0, e1, m, alpha, gamma, rewards, steps, greedy, scratch):
    """Episodes ``[e0, e1)`` of centralized Q-learning (4.13); ``Q`` is ``(runs, prod S_i, |Q|, prod A_i)``,
    ``eps`` and ``alpha`` ``(episodes,)``.
    Without the GIL, stopped through ``m.abort`` as :func:`semi_chunk`."""
    for s in prange(Q.shape[0]):
        t = get_thread_id()
        ws = _rows_of(scratch, t, m)
        totals = scratch[12][t, :1]
        for e in range(e0, e1):
            if m.abort[0] != 0:
                break
            if m.stop_window > 0 and _stopped(m, s, e, rewards, steps, greedy):
                continue
            taken = _centralized_episode(Q, s, rng, eps[e], m, alpha[e], gamma, ws, totals)
            makespan = greedy_centralized(Q, s, m, ws)
            if m.abort[0] != 0:  # stopped inside the episode or its greedy rollout: not recorded
                break
            steps[s, e] = taken
            rewards[s, e, :] = totals
            greedy[s, e] = makespan
            if m.keep:
                _keep_best(Q, s, m, makespan, e)
            if m.stop_window > 0:
                _track(m, s, greedy[s, e], e)
