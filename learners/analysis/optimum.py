"""The exact optimal makespan: the fewest steps from the start to acceptance, on nominal moves.

The makespan of a joint trajectory is the number of steps until the automaton first reaches an
accepting state; it is judged with the team's nominal moves (deterministic: no slip).

Example:
    >>> from learners import GridGame, Product, load_scenario
    >>> optimal_makespan(Product(GridGame(load_scenario("paper"))))
    9
"""

from __future__ import annotations

import itertools

import numpy as np

from tlkit.formula import Eventually, Prop, conjuncts
from tlkit.parser import parse

__all__ = ["optimal_makespan", "fewest_steps", "assignment_makespan", "assignment_plan", "known_optimum",
           "DEFAULT_MAX_BFS_STATES", "OPTIMUM_METHODS"]

#: How :func:`known_optimum` found the optimum: its key -> what the output says.
OPTIMUM_METHODS = {"exact": "exact search over joint states",
                   "assignment": "exact assignment search over the agents' task sets; joint space too large to search",
                   None: "not known (joint space too large, and the spec is not a conjunction of F tasks)"}


#: Largest joint-position x automaton-state space searched by :func:`optimal_makespan`.
DEFAULT_MAX_BFS_STATES = 50_000_000


def optimal_makespan(product, *, max_states: int = DEFAULT_MAX_BFS_STATES) -> int | None:
    """Fewest steps from the start to an accepting state, breadth-first over joint states x automaton states.

    Nominal moves (no slip; :attr:`learners.model.team.AgentMDP.nominal`), every joint action at each
    step. Returns None when no accepting state is reachable, or when the search space exceeds
    ``max_states`` (then it is not attempted). Joint states are indexed as
    :meth:`learners.model.team.Team.joint_index` (agent 0 most significant).
    """
    return fewest_steps(product, max_states=max_states)


def known_optimum(product, *, max_states: int = DEFAULT_MAX_BFS_STATES) -> tuple[int | None, str | None]:
    """The optimal makespan and how it was found: ``"exact"`` (breadth-first over joint states x automaton
    states, when that space fits ``max_states``), else ``"assignment"`` (:func:`assignment_makespan`, exact for
    a conjunction of ``F`` tasks), else ``(None, None)``.

    Example:
        >>> from learners import GridGame, Product, load_scenario
        >>> known_optimum(Product(GridGame(load_scenario("paper"))))
        (9, 'exact')
    """
    if product.team.n_joint_states * product.n_states <= max_states:
        return fewest_steps(product, max_states=max_states), "exact"
    found = assignment_makespan(product)
    return (found, "assignment") if found is not None else (None, None)


def fewest_steps(product, allowed: np.ndarray | None = None, *, max_depth: int | None = None,
                 max_states: int = DEFAULT_MAX_BFS_STATES) -> int | None:
    """Fewest steps to acceptance on nominal moves taking only the ``allowed`` joint actions (None: all).

    ``allowed`` is ``(n_q, J, A)`` bool: joint action ``a`` may be taken in joint state ``j`` with
    the automaton in ``q`` (joint indices agent 0 most significant). With one action allowed per
    state this is the makespan of that deterministic policy. None when no accepting state is
    reached within ``max_depth`` steps (None: unbounded), or the search space exceeds ``max_states``.
    """
    team = product.team
    n_states = product.n_states
    size = team.n_joint_states * n_states
    if size > max_states:
        return None
    bits = team.agent_bits()
    seen = np.zeros(size, dtype=bool)
    start = int(team.joint_index(team.start[None, :])[0]) * n_states + product.q_start
    seen[start] = True
    frontier = np.array([start], dtype=np.int64)
    for depth in range(1, (size if max_depth is None else min(size, int(max_depth))) + 1):
        nxt = _successors(frontier, team, product, bits, allowed)
        nxt = np.unique(nxt[~seen[nxt]])
        if nxt.size == 0:
            return None
        if product.accepting[nxt % n_states].any():
            return depth
        seen[nxt] = True
        frontier = nxt[~product.trap[nxt % n_states]]
    return None  # every state seen (unbounded), or max_depth steps taken


def assignment_makespan(product) -> int | None:
    """The optimal makespan of a conjunction of ``F p`` tasks, by exact search over assignments.

    Per agent, breadth-first search over (own cell, set of its tasks done) gives the fewest steps
    to complete each subset of the tasks it can serve (en-route visits and multi-cell sites
    included, the start cells read too); the makespan is the smallest, over every assignment of
    tasks to capable agents, of the largest of those per-agent times. It is a lower bound (in any
    plan, give each task to the agent that first does it: each agent then does its tasks within
    the plan's length) and it is reached (each agent takes its own fastest route: agents move
    independently and may share cells, on deterministic moves), so it is exact;
    :func:`assignment_plan` gives such a plan. Returns None when the spec is not a conjunction of
    ``F`` of propositions, or a task cannot be done.

    Example:
        >>> from learners import GridGame, Product, load_scenario
        >>> assignment_makespan(Product(GridGame(load_scenario("paper"))))
        9
    """
    found = _best_assignment(product)
    return None if found is None else found[0]


def assignment_plan(product) -> tuple[int, np.ndarray] | None:
    """A plan that reaches :func:`assignment_makespan`: ``(makespan, actions)``, ``actions`` ``(makespan, n)``
    the joint actions of each step, on nominal moves from the start.

    Each agent follows a fastest route through the tasks of the best assignment (the first found), then
    repeats action 0 (as an agent without tasks does from the start). None where
    :func:`assignment_makespan` is None.

    Example:
        >>> from learners import GridGame, Product, load_scenario
        >>> span, actions = assignment_plan(Product(GridGame(load_scenario("paper"))))
        >>> span, actions.shape
        (9, (9, 2))
    """
    found = _best_assignment(product)
    if found is None:
        return None
    span, masks, searches = found
    actions = np.zeros((span, product.team.n_agents), dtype=np.int64)
    for i, (mask, search) in enumerate(zip(masks, searches, strict=True)):
        route = _route(product.team.agents[i], search, mask)
        actions[:len(route), i] = route
    return span, actions


def _best_assignment(product) -> tuple[int, list[int], list[tuple]] | None:
    """The assignment search: (makespan, each agent's task mask, each agent's :func:`_subset_search`)."""
    parts = conjuncts(parse(product.game.scenario.spec))
    props = [p.arg for p in parts if isinstance(p, Eventually) and isinstance(p.arg, Prop)]
    if len(props) != len(parts):
        return None
    tasks = sorted({product.proposition_names.index(p.name) for p in props})
    searches = [_subset_search(product, i, tasks) for i in range(product.team.n_agents)]
    times = [search[2] for search in searches]
    best: tuple[int, list[int]] | None = None
    for owners in itertools.product(*[np.flatnonzero(product.capable[:, t]) for t in tasks]):
        masks = [0] * len(times)
        for k, agent in enumerate(owners):  # bit k: task k is this agent's
            masks[agent] |= 1 << k
        span = max(times[i][m] for i, m in enumerate(masks))
        if best is None or span < best[0]:
            best = (int(span), masks)
    if best is None or best[0] == np.iinfo(np.int64).max:
        return None
    return best[0], best[1], searches


def _subset_times(product, agent: int, tasks: list[int]) -> np.ndarray:
    """``(2**len(tasks),)`` fewest steps for ``agent`` to have done each subset (int64 max: never)."""
    return _subset_search(product, agent, tasks)[2]


def _subset_search(product, agent: int, tasks: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Breadth-first over (own cell, mask of tasks done): ``depth`` ``(n_states, 2**len(tasks))`` (-1: never),
    ``hits`` (per state, the tasks it completes for this agent) and the subset times of :func:`_subset_times`."""
    mdp = product.team.agents[agent]
    bits = product.team.agent_bits()[agent]
    hits = np.zeros(mdp.n_states, dtype=np.int64)  # bit k: the state completes task k for this agent
    for k, p in enumerate(tasks):
        hits |= ((bits >> p) & 1) << k
    never = np.iinfo(np.int64).max
    depth = np.full((mdp.n_states, 1 << len(tasks)), -1, dtype=np.int64)
    start = int(mdp.start)
    cells, masks = np.array([start]), np.array([hits[start]])
    depth[cells, masks] = 0
    for d in range(1, depth.size + 1):  # breadth-first over nominal moves, one layer per step
        nc = mdp.nominal[cells].ravel()
        nm = np.repeat(masks, mdp.n_actions) | hits[nc]
        fresh = depth[nc, nm] < 0
        key = np.unique(nc[fresh] * depth.shape[1] + nm[fresh])
        if key.size == 0:
            break
        cells, masks = np.divmod(key, depth.shape[1])
        depth[cells, masks] = d
    reached = np.where(depth >= 0, depth, never).min(axis=0)  # per exact mask
    subsets = np.arange(depth.shape[1])
    # A subset is done once any superset mask is reached.
    return depth, hits, np.array([reached[(subsets & s) == s].min() for s in subsets])


def _route(mdp, search: tuple[np.ndarray, np.ndarray, np.ndarray], mask: int) -> list[int]:
    """The actions of one fastest route from the start that does the tasks of ``mask`` (back from its end)."""
    depth, hits, times = search
    steps = int(times[mask])
    if steps == 0:
        return []
    ends = np.argwhere((depth == steps) & ((np.arange(depth.shape[1]) & mask) == mask)[None, :])
    cell, done = (int(v) for v in ends[0])
    route = []
    for d in range(steps, 0, -1):  # a predecessor one layer earlier that moves here
        before = np.argwhere(depth == d - 1)
        for c, m in before:
            moves = np.flatnonzero((mdp.nominal[c] == cell) & ((m | hits[cell]) == done))
            if moves.size:
                route.append(int(moves[0]))
                cell, done = int(c), int(m)
                break
    return route[::-1]


def _successors(frontier: np.ndarray, team, product, bits: tuple[np.ndarray, ...], allowed: np.ndarray | None,
                block: int = 1 << 15) -> np.ndarray:
    n, n_states = team.n_agents, product.n_states
    out = []
    block = max(1, block * 4 ** n // max(1, team.n_joint_actions))  # bound memory at ~block * 4**n entries
    for lo in range(0, frontier.size, block):
        part = frontier[lo:lo + block]
        joint, q = np.divmod(part, n_states)
        cells = team.joint_states(joint)
        index = np.zeros((part.size,) + (1,) * n, dtype=np.int64)
        valuation = np.zeros_like(index)
        for i, agent in enumerate(team.agents):  # per agent: its moves along its own axis
            shape = [part.size] + [1] * n
            shape[1 + i] = agent.n_actions
            moved = agent.nominal[cells[:, i]].reshape(shape)
            index = index * agent.n_states + moved
            valuation = valuation | bits[i][moved]
        q_next = product.delta[q.reshape([-1] + [1] * n), valuation]
        keys = (index * n_states + q_next).reshape(part.size, -1)  # joint actions agent 0 most significant
        out.append(keys.ravel() if allowed is None else keys[allowed[q, joint]])
    return np.concatenate(out) if out else np.empty(0, dtype=np.int64)
