"""Reward alignment: does maximizing the reward design's return solve the spec as fast as possible?

For a model small enough, exact value iteration on the centralized product (joint cells x
automaton states x joint actions, with the reward design, the slip and the discount gamma of the
run) gives the optimal action values ``Q*``. The check then compares

* the makespan (steps to acceptance, no slip) of the reward-optimal policies -- the fewest steps
  any policy that takes only ``Q*``-maximizing actions needs -- with the optimal makespan (the
  fewest steps of any policy, breadth-first over the same product);
* with slip, the probability of acceptance within the step cap of the reward-optimal policy
  (lowest-index maximizing joint action) with the largest probability any policy reaches. Both
  come from verify's exact engine (the chain the policy induces and its bounded reachability,
  :func:`verify.verifier.exact_fields`; :func:`verify.optimal.optimal_probability`), so that the
  check and ``tlkit verify --exact`` report the same numbers.

Without slip, a design is *misaligned* when no reward-optimal policy reaches the optimal makespan:
then even a learner that finds the exact return-maximizing policy is not optimal for the spec.
With slip, the spec's optimum is the largest satisfaction probability, and the makespan without
slip can mislead (on slippery FrozenLake an agent that moves only as intended is not what the
reward optimizes for): the design is misaligned when the reward-optimal policy's probability falls
short of the largest by more than ``tolerance`` (default 0.01, absolute; discounting may trade a
little probability for speed). Both makespans are reported either way. The check is
about the global reward (eq. 3.10) that the centralized learner maximizes; the semi-decentralized
agents' own rewards (4.14) mix in their local terms and are not covered. Episodes are treated as
unbounded in the discounted return (the step cap only enters the satisfaction probability).

The product is read through :class:`CentralizedModel`, a small adapter: per agent, its successor
cells and their probabilities for each action, and a joint index with agent 0 most significant.

Example:
    >>> from learners import GridGame, Product, load_scenario
    >>> from learners.model.settings import RewardSettings
    >>> scenario = load_scenario("paper").with_changes(reward=RewardSettings("dense"))
    >>> model = CentralizedModel.from_product(Product(GridGame(scenario)))
    >>> check_alignment(model, gamma=0.95).text()
    'misaligned: reward-optimal makespan 10, optimal 9 (dense reward, gamma 0.95)'
    >>> check_alignment(model, gamma=0.8).aligned
    True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from learners.analysis.optimum import fewest_steps
from learners.analysis.rollout import greedy_rollout
from learners.spec.rewards import RewardDesign
from verify.sources import scenario_model

__all__ = ["CentralizedModel", "Alignment", "check_alignment", "alignment_for", "greedy_satisfaction",
           "DEFAULT_MAX_ENTRIES", "DEFAULT_TOLERANCE"]

#: Largest joint cells x automaton states x joint actions x joint outcomes the check builds.
DEFAULT_MAX_ENTRIES = 20_000_000
#: With slip: the shortfall in satisfaction probability still counted as aligned.
DEFAULT_TOLERANCE = 0.01


@dataclass(frozen=True)
class CentralizedModel:
    """The centralized product as arrays (joint index: agent 0 most significant).

    Attributes:
        successors: per agent ``i``, ``(C_i, A_i, K_i)`` int: the cells an action may lead to.
        probabilities: per agent, ``(C_i, A_i, K_i)``: their probabilities (rows sum to 1).
        intended: per agent, ``(C_i, A_i)``: the cell the action leads to without slip.
        next_q: ``(n_q, J)`` automaton state after entering joint cell ``j`` from state ``q``.
        reward_cells: ``(n_q, J)`` the part of the global reward of entering joint cell ``j`` from ``q``
            that depends on the cells (dense: the guard's robustness; else 0).
        design: the reward design (:class:`~learners.spec.rewards.RewardDesign`); the part of the
            reward that depends on ``(q, q')`` only is its table at the check's discount.
        terminal, accepting: ``(n_q,)`` bool.
        start: joint index of the start cells; ``q_start``: the automaton state there.
        horizon: the step cap; ``mode``: the reward design's name (for messages).
        product: the :class:`~learners.Product` it was read from (its makespans are searched there).
    """

    successors: tuple[np.ndarray, ...]
    probabilities: tuple[np.ndarray, ...]
    intended: tuple[np.ndarray, ...]
    next_q: np.ndarray
    reward_cells: np.ndarray
    design: RewardDesign
    terminal: np.ndarray
    accepting: np.ndarray
    start: int
    q_start: int
    horizon: int
    mode: str
    product: Any = field(default=None, repr=False, compare=False)

    def reward(self, gamma: float) -> np.ndarray:
        """``(n_q, J)`` global reward of entering joint cell ``j`` from ``q`` at discount ``gamma``."""
        table = self.design.with_gamma(gamma).table
        return self.reward_cells + np.take_along_axis(table, self.next_q, axis=1)

    @property
    def cells(self) -> tuple[int, ...]:
        return tuple(s.shape[0] for s in self.successors)

    @property
    def actions(self) -> tuple[int, ...]:
        return tuple(s.shape[1] for s in self.successors)

    @property
    def n_joint(self) -> int:
        return math.prod(self.cells)

    @property
    def n_states(self) -> int:
        return int(self.next_q.shape[0])

    def entries(self) -> int:
        """Joint cells x automaton states x joint actions x joint outcomes (the check's size)."""
        outcomes = math.prod(s.shape[2] for s in self.successors)
        return self.n_joint * self.n_states * math.prod(self.actions) * outcomes

    @classmethod
    def from_product(cls, product: Any, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> CentralizedModel | None:
        """The adapter for a :class:`~learners.Product` on its team (None when larger than ``max_entries``)."""
        if _entries(product) > max_entries:
            return None
        team, game = product.team, product.game
        per_agent = [_padded(agent) for agent in team.agents]
        joint = team.n_joint_states
        cells = team.joint_states(np.arange(joint))
        q = np.repeat(np.arange(product.n_states), joint)
        tiled = np.tile(cells, (product.n_states, 1))
        shape = (product.n_states, joint)
        design = product.design
        dense = product.guard_robustness(q, tiled).reshape(shape) if design.dense else np.zeros(shape)
        return cls(
            successors=tuple(s for s, _ in per_agent), probabilities=tuple(p for _, p in per_agent),
            intended=tuple(np.asarray(agent.nominal) for agent in team.agents),
            next_q=product.advance(q, tiled).reshape(shape), reward_cells=dense, design=design,
            terminal=np.asarray(product.terminal_states), accepting=np.asarray(product.accepting),
            start=int(team.joint_index(team.start[None, :])[0]), q_start=int(product.q_start),
            horizon=int(game.scenario.horizon), mode=design.name, product=product,
        )

    def joint_transitions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(J, A, K)`` next joint cell and probability, and ``(J, A)`` the intended next joint cell."""
        nxt = np.zeros((1, 1, 1), dtype=np.int64)
        prob = np.ones((1, 1, 1))
        intended = np.zeros((1, 1), dtype=np.int64)
        for succ, p, moves in zip(self.successors, self.probabilities, self.intended, strict=True):
            c, a, k = succ.shape  # outer product with this agent (less significant than those before)
            nxt = (nxt[:, None, :, None, :, None] * c + succ[None, :, None, :, None, :]).reshape(-1, nxt.shape[1] * a,
                                                                                               nxt.shape[2] * k)
            prob = (prob[:, None, :, None, :, None] * p[None, :, None, :, None, :]).reshape(nxt.shape)
            intended = (intended[:, None, :, None] * c + moves[None, :, None, :]).reshape(nxt.shape[:2])
        return nxt, prob, intended


def _outcomes(team: Any) -> int:
    """The most joint outcomes of one joint action (1: no slip)."""
    return math.prod(int(np.diff(agent.indptr).max()) for agent in team.agents)


def _entries(product: Any) -> int:
    """Joint cells x automaton states x joint actions x joint outcomes of a product (:meth:`CentralizedModel.entries`)."""
    team = product.team
    return team.n_joint_states * product.n_states * team.n_joint_actions * _outcomes(team)


def _padded(agent: Any) -> tuple[np.ndarray, np.ndarray]:
    """An agent's sparse rows as ``(S, A, K)`` successors and probabilities, padded with probability 0."""
    lengths = np.diff(agent.indptr)
    k = int(lengths.max())
    rows = np.repeat(np.arange(lengths.size), lengths)
    slot = np.arange(rows.size) - np.repeat(agent.indptr[:-1], lengths)
    succ = np.zeros((lengths.size, k), dtype=np.int64)
    prob = np.zeros((lengths.size, k))
    succ[rows, slot] = agent.successors
    prob[rows, slot] = agent.probabilities
    shape = (agent.n_states, agent.n_actions, k)
    return succ.reshape(shape), prob.reshape(shape)


@dataclass(frozen=True, slots=True)
class Alignment:
    """The outcome of :func:`check_alignment` (``checked`` False: the model was too large).

    Attributes:
        aligned: some reward-optimal policy reaches the optimal makespan (no slip), or the reward-optimal
            policy's satisfaction probability is within ``tolerance`` of the largest (slip); None when
            not checked.
        criterion: ``"makespan"`` (no slip) or ``"probability"`` (slip): what ``aligned`` judged.
        reward_optimal_makespan: fewest steps of a reward-optimal policy, no slip (None: it never accepts).
        greedy_makespan: steps of the lowest-index reward-optimal policy, no slip.
        optimal_makespan: fewest steps of any policy.
        satisfaction_probability: acceptance within the step cap, with slip, of the lowest-index
            reward-optimal policy; ``max_satisfaction_probability``: the largest any policy reaches.
        gamma, mode: the discount and reward design checked; ``reason``: why not checked.
        tolerance: the largest shortfall in probability still counted as aligned (slip only).
    """

    checked: bool
    aligned: bool | None = None
    criterion: str | None = None
    reward_optimal_makespan: int | None = None
    greedy_makespan: int | None = None
    optimal_makespan: int | None = None
    satisfaction_probability: float | None = None
    max_satisfaction_probability: float | None = None
    gamma: float | None = None
    mode: str | None = None
    reason: str = ""
    tolerance: float | None = None

    def text(self) -> str:
        if not self.checked:
            return f"not checked ({self.reason})"
        what = f"({self.mode} reward, gamma {self.gamma:g})"
        if self.criterion == "probability":
            verdict = "aligned" if self.aligned else "misaligned"
            return (f"{verdict}: the reward-optimal policy satisfies the spec with probability "
                    f"{self.satisfaction_probability:.4f}, the best any policy reaches is "
                    f"{self.max_satisfaction_probability:.4f} (tolerance {self.tolerance:g}; {what[1:-1]})")
        if self.aligned:
            return f"aligned: a reward-optimal policy reaches the optimal makespan {self.optimal_makespan} {what}"
        got = "never accepts" if self.reward_optimal_makespan is None else str(self.reward_optimal_makespan)
        return f"misaligned: reward-optimal makespan {got}, optimal {self.optimal_makespan} {what}"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _operators(model: CentralizedModel, nxt: np.ndarray, prob: np.ndarray, gamma: float):
    """The expected next value of each ``(q, J, A)`` row, as a function of the ``(J n_q,)`` value vector (the
    probability of each outcome's next (cell, q), 0 where that q is terminal), and the ``(n_q J A,)``
    expected immediate reward.

    Without slip each row has one outcome, and the function is a gather (``weight * v[column]``, the very
    products a sparse matrix would add to 0), which spares importing SciPy's sparse module: that takes longer
    than the whole iteration on the models this check runs on. With slip it is a sparse matrix product (the
    check then uses verify's exact engine, which imports SciPy's sparse module anyway)."""
    n_q, n_j = model.n_states, model.n_joint
    n_a = nxt.shape[1]
    nq = model.next_q[:, nxt]  # (n_q, J, A, K)
    cols = (nxt[None] * n_q + nq).ravel()
    weight = np.broadcast_to(prob[None], nq.shape)
    reward = (weight * model.reward(gamma)[:, nxt]).sum(axis=3)
    data = (weight * ~model.terminal[nq]).ravel()
    if nq.shape[3] == 1:
        return (lambda v: data * v.take(cols)), reward.ravel()
    from scipy import sparse

    rows = np.broadcast_to(np.arange(n_q * n_j * n_a).reshape(n_q, n_j, n_a, 1), nq.shape).ravel()
    matrix = sparse.csr_matrix((data, (rows, cols)), shape=(n_q * n_j * n_a, n_j * n_q))
    return matrix.__matmul__, reward.ravel()


def _q_values(model: CentralizedModel, nxt: np.ndarray, prob: np.ndarray, gamma: float,
              tol: float = 1e-12, max_iterations: int = 100_000) -> np.ndarray:
    """``(n_q, J, A)`` optimal action values of the discounted return (value iteration)."""
    expected, reward = _operators(model, nxt, prob, gamma)
    shape = (model.n_states, model.n_joint, nxt.shape[1])
    v = np.zeros(model.n_joint * model.n_states)
    for _ in range(max_iterations):  # contraction: stops once a sweep changes no value by more than tol
        qv = reward + gamma * expected(v)
        new = qv.reshape(shape).max(axis=2).T.ravel()
        if np.abs(new - v).max() <= tol:
            break
        v = new
    return qv.reshape(shape)


@dataclass(frozen=True, slots=True, eq=False)
class _TablePolicy:
    """``act(cells, q)`` of a joint-action table ``(n_q, J)`` on a team."""

    team: Any
    table: np.ndarray

    def act(self, cells: np.ndarray, q: np.ndarray) -> np.ndarray:
        return self.team.joint_actions(self.table[q, self.team.joint_index(cells)])


class _Exact:
    """Verify's exact engine on a product: the satisfaction probability of a policy and the largest.

    The probabilities are :func:`verify.verifier.exact_fields`'s (the chain the policy induces,
    :func:`verify.chain.induced_chain`, and its bounded reachability) and
    :func:`verify.optimal.optimal_probability`'s, on the model verify builds for the product's
    scenario: the check reports the numbers ``tlkit verify --exact`` does.
    """

    def __init__(self, product: Any, horizon: int) -> None:
        from verify.chain import DEFAULT_MAX_STATES, DEFAULT_MAX_TRANSITIONS
        from verify.verifier import Settings

        self.model = scenario_model(product.game.scenario, int(horizon))
        # the caller checked the size: let the chain hold every product state and all their successors
        states = product.team.n_joint_states * product.n_states + 2
        self.settings = Settings(exact=True, max_states=max(DEFAULT_MAX_STATES, states),
                                 max_transitions=max(DEFAULT_MAX_TRANSITIONS, states * _outcomes(product.team)))

    def probability(self, policy: Any) -> float:
        """Exact probability that ``policy`` (a verify policy) satisfies the spec within the step cap."""
        from verify.verifier import exact_fields

        return float(exact_fields(self.model, policy, self.settings, optimal=False)["exact_probability"])

    def best(self) -> float:
        """The largest probability any joint policy reaches."""
        from verify.optimal import optimal_probability, product_entries

        entries = product_entries(self.model.team, int(self.model.fsa.n_states))  # the caller checked the size
        return optimal_probability(self.model, max_entries=entries)


def check_alignment(model: CentralizedModel, gamma: float, *, rtol: float = 1e-9,
                    tolerance: float = DEFAULT_TOLERANCE) -> Alignment:
    """Exact check of the model's reward design at discount ``gamma`` (see the module docstring).

    ``tolerance`` is the shortfall in satisfaction probability still counted as aligned when the
    model has slip.
    """
    nxt, prob, _ = model.joint_transitions()
    qv = _q_values(model, nxt, prob, float(gamma))
    best = qv.max(axis=2, keepdims=True)
    allowed = qv >= best - rtol * max(1.0, float(np.abs(qv).max()))
    policy = allowed.argmax(axis=2)  # the lowest-index maximizing joint action
    product = model.product
    optimum = fewest_steps(product)
    reward_best = fewest_steps(product, allowed)
    slip = any(p.shape[2] > 1 for p in model.probabilities)
    by_makespan = Alignment(checked=True, aligned=reward_best is not None and reward_best == optimum,
                            criterion="makespan", reward_optimal_makespan=reward_best,
                            greedy_makespan=greedy_rollout(_TablePolicy(product.team, policy), product).makespan,
                            optimal_makespan=optimum,
                            gamma=float(gamma), mode=model.mode)
    if not slip:
        return by_makespan
    exact = _Exact(product, model.horizon)
    achieved, best_probability = exact.probability(_TablePolicy(product.team, policy)), exact.best()
    return replace(by_makespan, aligned=achieved >= best_probability - tolerance, criterion="probability",
                   satisfaction_probability=achieved, max_satisfaction_probability=best_probability,
                   tolerance=float(tolerance))


def alignment_for(product: Any, gamma: float, *, max_entries: int = DEFAULT_MAX_ENTRIES) -> Alignment:
    """:func:`check_alignment` of a product, or an unchecked :class:`Alignment` when it is too large."""
    model = CentralizedModel.from_product(product, max_entries=max_entries)
    if model is None:
        return Alignment(checked=False, gamma=float(gamma), mode=product.design.name,
                         reason=f"centralized product larger than {max_entries:,} entries")
    return check_alignment(model, gamma)


def greedy_satisfaction(product: Any, policies: Sequence[Any], *,
                        max_entries: int = DEFAULT_MAX_ENTRIES) -> tuple[list[float], float] | None:
    """Exact probability of acceptance within the step cap of each greedy policy, and the largest.

    ``policies`` are :class:`~learners.model.policy.Policy` objects acting in ``product``'s team. This is
    what a learned policy achieves with slip, where its makespan without slip says little. None
    when the model has no slip (the makespan then says everything) or is larger than ``max_entries``.
    The probabilities are verify's exact ones (:class:`_Exact`).
    """
    if _outcomes(product.team) == 1 or _entries(product) > max_entries:
        return None
    exact = _Exact(product, product.game.scenario.horizon)
    return [exact.probability(policy) for policy in policies], exact.best()
