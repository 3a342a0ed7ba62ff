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

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tlkit.formula import Prop, atoms

__all__ = ["Rollout", "optimal_makespan", "assignment_makespan", "greedy_rollout", "automaton_trajectory", "stable_from",
           "first_run_of", "run_metrics", "curve_bands", "median_ratio_interval", "RatioEstimate",
           "censored", "censored_median", "censored_quantiles", "censored_summary", "DEFAULT_MAX_BFS_STATES", "DEFAULT_CONVERGENCE_K", "RULES"]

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

    Nominal moves (no slip; :attr:`learners.model.team.AgentMDP.nominal`), every joint action at each
    step. Returns None when no accepting state is reachable, or when the search space exceeds
    ``max_states`` (then it is not attempted). Joint states are indexed as
    :meth:`learners.model.team.Team.joint_index` (agent 0 most significant).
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


def assignment_makespan(product) -> int | None:
    """The optimal makespan of a conjunction of ``F p`` tasks, by exact search over assignments.

    Per agent, breadth-first search over (own cell, set of its tasks done) gives the fewest steps
    to complete each subset of the tasks it can serve (en-route visits and multi-cell sites
    included, the start cells read too); the makespan is the smallest, over every assignment of
    tasks to capable agents, of the largest of those per-agent times. Agents move independently
    and may share cells, so this is exact (deterministic moves). Returns None when the spec is not
    a conjunction of ``F`` of propositions, or a task cannot be done.

    Example:
        >>> from learners import GridGame, Product, load_scenario
        >>> assignment_makespan(Product(GridGame(load_scenario("paper"))))
        9
    """
    from tlkit.formula import Eventually, Prop, conjuncts
    from tlkit.parser import parse

    parts = conjuncts(parse(product.game.scenario.spec))
    props = [p.arg for p in parts if isinstance(p, Eventually) and isinstance(p.arg, Prop)]
    if len(props) != len(parts):
        return None
    tasks = sorted({product.proposition_names.index(p.name) for p in props})
    times = [_subset_times(product, i, tasks) for i in range(product.team.n_agents)]
    best = None
    for owners in itertools.product(*[np.flatnonzero(product.capable[:, t]) for t in tasks]):
        masks = [0] * len(times)
        for k, agent in enumerate(owners):  # bit k: task k is this agent's
            masks[agent] |= 1 << k
        span = max(times[i][m] for i, m in enumerate(masks))
        best = span if best is None else min(best, span)
    return None if best is None or best == np.iinfo(np.int64).max else int(best)


def _subset_times(product, agent: int, tasks: list[int]) -> np.ndarray:
    """``(2**len(tasks),)`` fewest steps for ``agent`` to have done each subset (int64 max: never)."""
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
    return np.array([reached[(subsets & s) == s].min() for s in subsets])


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
        mentioned = {a.name for a in atoms(guard) if isinstance(a, Prop)} if guard is not None else set()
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


def first_run_of(flags: np.ndarray, k: int) -> list[int | None]:
    """Per row of ``flags (S, E)``: the first index starting ``k`` consecutive True entries (None if none).

    A run must fit: a row whose last ``k`` entries are not all True and that has no earlier such
    run gives None, however short the training.

    Example:
        >>> first_run_of(np.array([[True, False, True, True], [True, True, False, False]]), 2)
        [2, 0]
    """
    flags = np.asarray(flags, dtype=bool)
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be >= 1, found {k}")
    if flags.shape[1] < k:
        return [None] * flags.shape[0]
    counts = np.zeros((flags.shape[0], flags.shape[1] + 1), dtype=np.int64)
    np.cumsum(flags, axis=1, out=counts[:, 1:])
    full = (counts[:, k:] - counts[:, :-k]) == k  # full[s, e]: entries e .. e+k-1 all True
    hit = full.any(axis=1)
    first = full.argmax(axis=1)
    return [int(f) if h else None for f, h in zip(first, hit, strict=True)]


#: Consecutive successful greedy checks of the K-rule (:func:`run_metrics`).
DEFAULT_CONVERGENCE_K = 20
#: The two convergence rules: the key suffix in a run's metrics and what it means.
RULES = {"": "stable to the end (every later greedy check succeeds)",
         "_k": "first of K consecutive successful greedy checks"}


def run_metrics(result, optimal: int | None, k: int = DEFAULT_CONVERGENCE_K) -> dict[str, Any]:
    """Per seed: final greedy makespan, and episodes / env steps to satisfaction and optimality under both rules.

    The greedy policy is checked after every episode (:class:`~learners.TrainingResult` ``greedy_makespan``).
    Keys ``episodes_to_X`` / ``steps_to_X`` (X = ``satisfy``, ``optimal``) use the stable rule: the
    first episode from which every later check succeeds. Keys ``episodes_to_X_k`` / ``steps_to_X_k``
    use the K-rule: the first episode of K (``convergence_k``) consecutive successful checks.
    Episodes are counted 1-based (the number of training episodes after which the check ran);
    steps are that seed's environment steps up to and including that episode. None: never (within
    the episodes trained); with ``optimal`` None every optimality entry is None.
    """
    greedy = result.greedy_makespan
    cumulative = np.cumsum(result.episode_steps, axis=1)
    n = len(result.seeds)

    def at(starts: list[int | None]) -> tuple[list, list]:
        episodes = [None if e is None else e + 1 for e in starts]
        steps = [None if e is None else int(cumulative[s, e]) for s, e in enumerate(starts)]
        return episodes, steps

    out: dict[str, Any] = {"greedy_makespan": [None if greedy.shape[1] == 0 or greedy[s, -1] < 0
                                               else int(greedy[s, -1]) for s in range(n)],
                           "convergence_k": int(k)}
    checks = {"satisfy": greedy >= 0, "optimal": None if optimal is None else greedy == optimal}
    for what, flags in checks.items():
        for suffix, rule in (("", stable_from), ("_k", lambda f: first_run_of(f, k))):
            episodes, steps = at(rule(flags)) if flags is not None else ([None] * n, [None] * n)
            out[f"episodes_to_{what}{suffix}"], out[f"steps_to_{what}{suffix}"] = episodes, steps
    return out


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


@dataclass(frozen=True, slots=True)
class RatioEstimate:
    """``median(numerator) / median(denominator)`` over seeds, never-converged seeds censored.

    A seed that never converged counts as beyond the budget (+inf): it stays in its group and
    moves the median up. A median is "not reached" (inf) when half or more of its group never
    converged (with exactly half, the middle pair holds an infinite value).

    Attributes:
        ratio: the ratio of medians; inf when only the numerator's is not reached, 0 when only the
            denominator's is, None when neither is reached.
        low, high: percentile bootstrap interval (seeds resampled with replacement within each group,
            independently); a resample whose two medians are both not reached counts as 0 for ``low``
            and inf for ``high`` (unknown, so the interval widens).
        converged: ``(numerator, denominator)`` seeds that converged; ``seeds``: the group sizes.
    """

    ratio: float | None
    low: float
    high: float
    converged: tuple[int, int]
    seeds: tuple[int, int]

    def text(self, digits: int = 2) -> str:
        """``2.10 [1.80, 2.50] (20/20 vs 19/20 converged)``, or ``not reached (...)``."""
        counts = (f"{self.converged[0]}/{self.seeds[0]} vs {self.converged[1]}/{self.seeds[1]} converged")
        if self.ratio is None or math.isinf(self.ratio) or self.ratio == 0:
            side = "either" if self.ratio is None else ("the numerator" if self.ratio else "the denominator")
            return f"not reached by {side} ({counts})"
        return f"{self.ratio:.{digits}f} [{_bound(self.low, digits)}, {_bound(self.high, digits)}] ({counts})"


def _bound(x: float, digits: int) -> str:
    return "inf" if math.isinf(x) else f"{x:.{digits}f}"


def censored(values) -> np.ndarray:
    """Floats with None (never converged) as +inf."""
    return np.asarray([math.inf if v is None else float(v) for v in values], dtype=float)


def censored_quantiles(values, qs=(0.25, 0.5, 0.75)) -> tuple[float, ...]:
    """Quantiles (numpy's linear rule) with never-converged seeds as +inf; inf where the rule touches one."""
    a = np.sort(censored(values))
    if a.size == 0:
        raise ValueError("the quantiles of no seeds")
    out = []
    for q in qs:
        pos = q * (a.size - 1)
        lo, hi = int(math.floor(pos)), int(math.ceil(pos))
        if pos == lo:
            out.append(float(a[lo]))
        elif math.isinf(a[hi]):
            out.append(math.inf)
        else:
            out.append(float(a[lo] + (a[hi] - a[lo]) * (pos - lo)))
    return tuple(out)


def censored_median(values) -> float:
    """The median with never-converged seeds as +inf (inf: not reached)."""
    return censored_quantiles(values, (0.5,))[0]


def censored_summary(values, *, counts: bool = True) -> str:
    """``1,234 [IQR 1,000–1,500] (19/20 converged)``; ``not reached`` for a median that is not.

    Example:
        >>> censored_summary([100, 200, None, 300])
        '250 [IQR 175–inf] (3/4 converged)'
        >>> censored_summary([100, None, None])
        'not reached (1/3 converged)'
    """
    q25, q50, q75 = censored_quantiles(values)
    kept = sum(v is not None for v in values)
    suffix = f" ({kept}/{len(values)} converged)" if counts else ""
    if math.isinf(q50):
        return f"not reached{suffix}"
    return f"{q50:,.0f} [IQR {q25:,.0f}–{'inf' if math.isinf(q75) else f'{q75:,.0f}'}]{suffix}"


def median_ratio_interval(
    numerator, denominator, *, confidence: float = 0.95, resamples: int = 10_000, seed: int = 0,
) -> RatioEstimate:
    """The experience ratio of two learners (one value per seed, None = never converged), censored.

    See :class:`RatioEstimate`. Raises ValueError when a group is empty.

    Example:
        >>> median_ratio_interval([30, 40, None], [10, 10, 10], resamples=200).text()
        '4.00 [3.00, inf] (2/3 vs 3/3 converged)'
    """
    a, b = censored(numerator), censored(denominator)
    if a.size == 0 or b.size == 0:
        raise ValueError("both groups need at least one seed")
    rng = np.random.default_rng(seed)
    boot_a = _medians(a[rng.integers(0, a.size, (resamples, a.size))])
    boot_b = _medians(b[rng.integers(0, b.size, (resamples, b.size))])
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = boot_a / boot_b
    both = np.isnan(ratios)
    tail = (1 - confidence) / 2
    low = float(np.quantile(np.where(both, 0.0, ratios), tail, method="lower"))
    high = float(np.quantile(np.where(both, math.inf, ratios), 1 - tail, method="higher"))
    ma, mb = censored_median(numerator), censored_median(denominator)
    ratio = None if math.isinf(ma) and math.isinf(mb) else (math.inf if math.isinf(ma) else ma / mb)
    return RatioEstimate(ratio, low, high, (int(np.isfinite(a).sum()), int(np.isfinite(b).sum())),
                         (int(a.size), int(b.size)))


def _medians(samples: np.ndarray) -> np.ndarray:
    """Row medians with +inf entries (no NaN from inf - inf)."""
    ordered = np.sort(samples, axis=1)
    n = ordered.shape[1]
    if n % 2:
        return ordered[:, n // 2]
    lo, hi = ordered[:, n // 2 - 1], ordered[:, n // 2]
    return np.where(np.isinf(hi), math.inf, (lo + np.where(np.isinf(hi), 0.0, hi)) / 2)
