"""What a run shows: the exact optimal makespan, greedy rollouts, the automaton trajectory, and
when each seed's greedy policy started to satisfy the spec (or be optimal) for good.

The makespan of a joint trajectory is the number of steps until the automaton first reaches an
accepting state; all of it is judged with the team's nominal moves (deterministic: no slip).

Example:
    >>> from learners import GridGame, Product, load_scenario
    >>> optimal_makespan(Product(GridGame(load_scenario("paper"))))
    9
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tlkit.formula import atoms

__all__ = ["Rollout", "optimal_makespan", "greedy_rollout", "automaton_trajectory", "stable_from",
           "run_metrics", "curve_bands", "median_ratio_interval", "DEFAULT_MAX_BFS_STATES"]

#: Largest joint-position x automaton-state space searched by :func:`optimal_makespan`.
DEFAULT_MAX_BFS_STATES = 50_000_000


@dataclass(frozen=True, slots=True)
class Rollout:
    """A greedy rollout without slip.

    Attributes:
        cells: ``(T + 1, n)`` joint cells, the start first.
        q: ``(T + 1,)`` automaton states (``q[0]`` after reading the start).
        makespan: steps to the first accepting state, or None if not reached within the cap.
    """

    cells: np.ndarray
    q: np.ndarray
    makespan: int | None


def optimal_makespan(product, *, max_states: int = DEFAULT_MAX_BFS_STATES) -> int | None:
    """Fewest steps from the start to an accepting state, breadth-first over joint states x automaton states.

    Nominal moves (no slip; :attr:`learners.team.AgentMDP.nominal`), every joint action at each
    step. Returns None when no accepting state is reachable, or when the search space exceeds
    ``max_states`` (then it is not attempted). Joint states are indexed as
    :meth:`learners.team.Team.joint_index` (agent 0 most significant).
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
    for depth in range(1, size + 1):
        nxt = _successors(frontier, team, product, bits)
        nxt = np.unique(nxt[~seen[nxt]])
        if nxt.size == 0:
            return None
        if product.accepting[nxt % n_states].any():
            return depth
        seen[nxt] = True
        frontier = nxt[~product.trap[nxt % n_states]]
    return None  # pragma: no cover - the loop returns once every state is seen


def _successors(frontier: np.ndarray, team, product, bits: tuple[np.ndarray, ...], block: int = 1 << 15) -> np.ndarray:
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
        out.append((index * n_states + q_next).ravel())
    return np.concatenate(out) if out else np.empty(0, dtype=np.int64)


def greedy_rollout(policy, product, horizon: int | None = None) -> Rollout:
    """Roll ``policy`` (anything with ``act(states, q)``) out from the start on nominal moves (no slip)."""
    horizon = product.game.scenario.horizon if horizon is None else int(horizon)
    cells, q = product.initial(1)
    path, states = [cells[0]], [int(q[0])]
    for t in range(1, horizon + 1):  # one joint step per iteration (a single trajectory)
        actions = policy.act(cells, q)
        cells = product.nominal_step(cells, actions)
        q = product.advance(q, cells)
        path.append(cells[0])
        states.append(int(q[0]))
        if product.accepting[q[0]]:
            return Rollout(np.array(path), np.array(states), t)
        if product.trap[q[0]]:
            break
    return Rollout(np.array(path), np.array(states), None)


def automaton_trajectory(product, rollout: Rollout) -> str:
    """``q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf``: each automaton move with who did what.

    A label lists the propositions of the taken edge's guard that hold at that step, each with
    the agents whose own robustness makes it hold (``-`` when the guard mentions none that hold).
    """
    fsa, names, team = product.fsa, product.proposition_names, product.team
    agents = team.agent_names
    parts = [fsa.states[int(rollout.q[0])].name]
    for t in range(1, len(rollout.q)):
        source, target = int(rollout.q[t - 1]), int(rollout.q[t])
        if source == target:
            continue
        guard = next((e.guard for e in fsa.edges if e.source == source and e.target == target), None)
        mentioned = {a.name for a in atoms(guard)} if guard is not None else set()
        cells = rollout.cells[t]
        labels = []
        for p, name in enumerate(names):
            doers = [agents[i] for i in range(len(agents)) if team.robustness[i][p, cells[i]] > 0]
            if doers and name in mentioned:
                labels.append(f"{name}/{'+'.join(doers)}")
        parts.append(f"-{','.join(labels) or '-'}-> {fsa.states[target].name}")
    return " ".join(parts)


def stable_from(flags: np.ndarray) -> list[int | None]:
    """Per row of ``flags (S, E)``: the first index from which every later entry is True (None if never).

    Example:
        >>> stable_from(np.array([[False, True, True], [True, False, True], [True, True, False]]))
        [1, 2, None]
    """
    flags = np.asarray(flags, dtype=bool)
    if flags.shape[1] == 0:
        return [None] * flags.shape[0]
    last_bad = np.where(~flags, np.arange(flags.shape[1]), -1).max(axis=1)
    return [None if b == flags.shape[1] - 1 else int(b + 1) for b in last_bad]


def run_metrics(result, optimal: int | None) -> dict[str, list]:
    """Per seed: final greedy makespan, and episodes / env steps until stable satisfaction and optimality.

    Episodes are counted 1-based (the number of training episodes after which the greedy policy
    satisfies the spec and keeps satisfying it at every later episode); steps are the environment
    steps of that seed up to and including that episode.
    """
    greedy = result.greedy_makespan
    cumulative = np.cumsum(result.episode_steps, axis=1)

    def at(starts: list[int | None]) -> tuple[list, list]:
        episodes = [None if e is None else e + 1 for e in starts]
        steps = [None if e is None else int(cumulative[s, e]) for s, e in enumerate(starts)]
        return episodes, steps

    satisfy_ep, satisfy_steps = at(stable_from(greedy >= 0))
    if optimal is None:
        optimal_ep, optimal_steps = [None] * len(result.seeds), [None] * len(result.seeds)
    else:
        optimal_ep, optimal_steps = at(stable_from(greedy == optimal))
    final = [None if greedy.shape[1] == 0 or greedy[s, -1] < 0 else int(greedy[s, -1]) for s in range(len(result.seeds))]
    return {"greedy_makespan": final, "episodes_to_satisfy": satisfy_ep, "steps_to_satisfy": satisfy_steps,
            "episodes_to_optimal": optimal_ep, "steps_to_optimal": optimal_steps}


def curve_bands(rewards: np.ndarray, window: int = 1) -> np.ndarray:
    """``(3, E, k)`` median, 25th and 75th percentile over seeds of ``rewards (S, E, k)``.

    With ``window > 1`` each seed's curve is first smoothed by a trailing moving average.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    if window > 1 and rewards.shape[1] > 0:
        cumulative = np.cumsum(rewards, axis=1)
        lagged = np.zeros_like(cumulative)
        lagged[:, window:] = cumulative[:, :-window]
        counts = np.minimum(np.arange(1, rewards.shape[1] + 1), window)
        rewards = (cumulative - lagged) / counts[None, :, None]
    return np.percentile(rewards, [50, 25, 75], axis=0) if rewards.size else np.zeros((3, *rewards.shape[1:]))


def median_ratio_interval(
    numerator, denominator, *, confidence: float = 0.95, resamples: int = 10_000, seed: int = 0,
) -> tuple[float, float, float]:
    """``median(numerator) / median(denominator)`` with a percentile bootstrap interval.

    Used for the experience ratio of two learners (env steps to a stable policy, one value
    per seed). ``None`` values (seeds that never got there) are dropped; seeds are
    resampled with replacement within each group, independently.

    Returns:
        ``(ratio, low, high)``.

    Raises:
        ValueError: a group has no value left.
    """
    a = np.asarray([v for v in numerator if v is not None], dtype=float)
    b = np.asarray([v for v in denominator if v is not None], dtype=float)
    if a.size == 0 or b.size == 0:
        raise ValueError("both groups need at least one value")
    rng = np.random.default_rng(seed)
    boot_a = np.median(a[rng.integers(0, a.size, (resamples, a.size))], axis=1)
    boot_b = np.median(b[rng.integers(0, b.size, (resamples, b.size))], axis=1)
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(boot_a / boot_b, [tail, 100 - tail])
    return float(np.median(a) / np.median(b)), float(low), float(high)
