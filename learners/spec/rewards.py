"""Reward designs: the global reward of a step from ``(s, q)`` to ``s'`` (automaton ``q -> q'``).

Every design is ``r = base + shaping - c``, with ``c`` the per-step cost (``[reward] step_cost``,
paid on every step, 0 by default). The trap ends an episode but does not end the cost: a step into
it also pays ``c gamma / (1 - gamma)``, the discounted cost of staying there for ever
(:func:`cost_for_ever`), so that no policy escapes the step cost by failing; the wrappers charge it
too on a step whose environment ends the episode before acceptance (at ``gamma = 1``, which only
the wrappers' monitors allow, that cost is unbounded and none is added). The bases:

* ``dense`` base (the paper's eq. 3.10 read as a value): ``rho(s', D_phi^q)``, the robustness of
  the progress guard of ``q`` at the new joint state.
* ``sparse`` base (eq. 3.10 read as an indicator, counting levels): ``V(q) - V(q')`` when ``q'``
  is not the trap, else 0. ``V(q)`` is the *level* of ``q``: its distance to acceptance in the
  automaton graph, by value iteration ``V(q) = min_v [w(v) + V(delta(q, v))]`` over the
  valuations ``v`` that leave ``q``, with ``V = 0`` on accepting states and edge cost
  ``w(v) = max(1, number of propositions true in v)``. So a step that completes one task pays 1,
  and one in which two sites complete at once (the automaton passing two levels on one edge)
  pays 2, where an advance indicator would pay 1.
* ``indicator`` base (the advance indicator, one level per step however many are passed):
  1 when ``q'`` is neither ``q`` nor the trap, else 0.
* ``shaping = "automaton"`` adds the potential-based term of Ng, Harada & Russell (1999),
  ``gamma Phi(q') - Phi(q)`` with ``Phi(q) = -V(q)`` (the potential rises towards acceptance),
  ``Phi = 0`` on accepting states and ``Phi(trap) = -(max finite V + 1)``. On a terminating
  episode it changes every policy's return by ``-Phi(q_start)`` plus the trap's offset, so the
  order of the policies that avoid the trap is unchanged (up to the step cap, where episodes are
  truncated rather than terminated). The potential is over the automaton state shared by all
  agents: for the centralized learner it is a potential over its own state; for a
  semi-decentralized agent, whose table is over (own cell, q) while q also moves with the
  others' cells, it is *not* a potential over that agent's own state, and Ng et al.'s
  invariance does not carry over.

Local rewards (3.11): the same function at the joint state where only agent j has moved
(:func:`one_moved`). Per-agent rewards (4.14): ``r_i = w_i r_g + (1 - w_i) r_{i,l}``
(:func:`mixed_reward`).

One value carries a design on one automaton: :class:`RewardDesign`, built once from the
:class:`~learners.model.settings.RewardSettings`, the automaton (its levels and potential), the
learner's discount ``gamma`` (the shaping term's) and the weights ``w_i``. The product
(:class:`~learners.spec.product.Product`), the monitor of the wrappers
(:class:`~learners.spec.monitor.SpecMonitor`), the compiled kernels (their arrays are the design's:
:func:`learners.qlearning.kernels.kernel_model`) and the alignment check all read it.

Example:
    >>> from learners import GridGame, Product, load_scenario
    >>> product = Product(GridGame(load_scenario("paper")))
    >>> automaton_levels(product).tolist()
    [3.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 0.0]
    >>> design = product.design
    >>> design.name, design.gamma, design.weights.tolist()
    ('sparse + step 0.05', 0.95, [0.9, 0.9])
    >>> round(float(design.global_reward(0, 3)), 2)  # q0 -> q3: one level, minus the step cost
    0.95
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from learners.model.settings import REWARD_MODES, SHAPINGS, RewardSettings

__all__ = ["RewardDesign", "REWARD_MODES", "SHAPINGS", "automaton_levels", "potential", "transition_table",
           "cost_for_ever", "global_reward", "one_moved", "mixed_reward"]


def automaton_levels(automaton: Any) -> np.ndarray:
    """``(n_q,)`` distance to acceptance ``V(q)`` (inf where acceptance is unreachable, e.g. the trap).

    ``automaton``: anything with ``delta (n_q, 2**n_props)``, ``accepting`` and ``trap`` (a product, a monitor).
    """
    delta = np.asarray(automaton.delta)
    n_q, n_v = delta.shape
    cost = np.maximum(1, np.array([bin(v).count("1") for v in range(n_v)], dtype=np.float64))
    leaves = delta != np.arange(n_q)[:, None]
    v = np.where(automaton.accepting, 0.0, np.inf)
    for _ in range(n_q):  # Bellman-Ford: shortest paths have at most n_q - 1 edges
        through = np.where(leaves, cost[None, :] + v[delta], np.inf).min(axis=1)
        new = np.where(automaton.accepting, 0.0, np.minimum(v, through))
        if np.array_equal(new, v):
            break
        v = new
    if automaton.trap.any():
        v[np.asarray(automaton.trap)] = np.inf
    return v


def potential(automaton: Any) -> np.ndarray:
    """``(n_q,)`` ``Phi(q) = -V(q)``; 0 on accepting states; ``-(max finite V + 1)`` where V is infinite."""
    v = automaton_levels(automaton)
    finite = v[np.isfinite(v)]
    return np.where(np.isfinite(v), -v, -(finite.max(initial=0.0) + 1.0))


def transition_table(automaton: Any, settings: RewardSettings, gamma: float) -> np.ndarray:
    """``(n_q, n_q)`` the part of the reward that depends on ``(q, q')`` only: sparse or indicator base,
    shaping (at discount ``gamma``), step cost (and, into the trap, its cost for ever at ``gamma``)."""
    return _table(automaton_levels(automaton), potential(automaton), np.asarray(automaton.trap), settings, gamma)


def _table(v: np.ndarray, phi: np.ndarray, trap: np.ndarray, settings: RewardSettings, gamma: float) -> np.ndarray:
    """:func:`transition_table` from the levels ``v``, the potential ``phi`` and the trap mask."""
    n_q = v.shape[0]
    table = np.full((n_q, n_q), -float(settings.step_cost))
    table[~trap[:, None] & trap[None, :]] -= cost_for_ever(settings.step_cost, gamma)  # the trap is absorbing
    if settings.mode == "indicator":
        moved = np.arange(n_q)[:, None] != np.arange(n_q)[None, :]
        table += (moved & ~trap[None, :]).astype(np.float64)
    if settings.mode == "sparse":
        with np.errstate(invalid="ignore"):
            drop = v[:, None] - v[None, :]
        table += np.where(trap[None, :] | ~np.isfinite(drop), 0.0, drop)
    if settings.shaping == "automaton":
        table += gamma * phi[None, :] - phi[:, None]
    return np.ascontiguousarray(table, dtype=np.float64)


def cost_for_ever(step_cost: float, gamma: float) -> float:
    """``c gamma / (1 - gamma)``: the step cost ``c`` of every step after this one, discounted, which an
    episode that ends without acceptance (in the trap, or by its environment) still owes; 0 when
    ``c = 0`` or ``gamma = 1`` (unbounded there: none is charged)."""
    return float(step_cost) * gamma / (1.0 - gamma) if step_cost and gamma < 1 else 0.0


def one_moved(before: np.ndarray, after: np.ndarray, axis: int = 0) -> np.ndarray:
    """The joint states where only agent ``j`` has moved (eq. 3.11), for every ``j``.

    ``before`` and ``after`` hold one row per agent along ``axis``; the result has a new axis ``j``
    just before it: entry ``j`` is ``before`` with agent ``j``'s row taken from ``after``. Cells
    ``(B, n)`` with ``axis=1`` give ``(B, n_j, n)``; signal rows ``(n, P)`` with ``axis=0`` give ``(n_j, n, P)``.

    Example:
        >>> one_moved(np.array([[1, 2]]), np.array([[5, 6]]), axis=1).tolist()
        [[[5, 2], [1, 6]]]
    """
    b, a = np.moveaxis(np.asarray(before), axis, 0), np.moveaxis(np.asarray(after), axis, 0)
    n = b.shape[0]
    only = np.eye(n, dtype=bool).reshape((n, n) + (1,) * (b.ndim - 1))
    return np.moveaxis(np.where(only, a[None], b[None]), (0, 1), (axis, axis + 1))


def mixed_reward(weight: Any, r_global: Any, r_local: Any) -> Any:
    """Eq. 4.14: ``w_i r_g + (1 - w_i) r_{i,l}`` (numbers or arrays that broadcast)."""
    return weight * r_global + (1.0 - weight) * r_local


@dataclass(frozen=True, slots=True, eq=False)
class RewardDesign:
    """A reward design on one automaton: the one value every reader of the rewards takes.

    Build one with :meth:`build`. Attributes:
        settings: the :class:`~learners.model.settings.RewardSettings` (mode, step cost, shaping).
        gamma: the discount in the shaping term ``gamma Phi(q') - Phi(q)``: the learner's.
        rho_max: robustness of ``true`` in a progress guard (resolved: never None).
        dense: the base is the progress guard's robustness (evaluated on every step); else it
            depends on ``(q, q')`` only.
        weights: ``(n_agents,)`` ``w_i`` of eq. 4.14 (one 1.0 for a single agent).
        levels: ``(n_q,)`` ``V(q)``; ``potential``: ``(n_q,)`` ``Phi(q)`` (:func:`automaton_levels`, :func:`potential`);
            ``trap``: ``(n_q,)`` bool.
        table: ``(n_q, n_q)`` the part of the global reward that depends on ``(q, q')`` only
            (:func:`transition_table`); the compiled kernels read this very array.
    """

    settings: RewardSettings
    gamma: float
    rho_max: float
    dense: bool
    weights: np.ndarray = field(repr=False)
    levels: np.ndarray = field(repr=False)
    potential: np.ndarray = field(repr=False)
    trap: np.ndarray = field(repr=False)
    table: np.ndarray = field(repr=False)
    _rows: list = field(repr=False)  # the table as Python lists: one step of one environment at a time

    @classmethod
    def build(cls, automaton: Any, settings: RewardSettings, *, gamma: float, rho_max: float,
              weights: Sequence[float] | np.ndarray = (1.0,)) -> RewardDesign:
        """The design ``settings`` on ``automaton`` (``delta``, ``accepting``, ``trap``) at discount ``gamma``."""
        levels, phi, trap = automaton_levels(automaton), potential(automaton), np.array(automaton.trap, dtype=bool)
        table = _table(levels, phi, trap, settings, float(gamma))
        arrays = (np.array(weights, dtype=np.float64), levels, phi, trap, table)  # copies: frozen here
        for array in arrays:
            array.setflags(write=False)
        return cls(settings, float(gamma), float(rho_max), settings.mode == "dense", *arrays, table.tolist())

    @property
    def mode(self) -> str:
        return self.settings.mode

    @property
    def name(self) -> str:
        return self.settings.name()

    @property
    def cost_for_ever(self) -> float:
        """What an episode ending without acceptance owes besides its last step (:func:`cost_for_ever`): the
        table charges it on the step into the trap; a wrapper, on a step its environment ends."""
        return cost_for_ever(self.settings.step_cost, self.gamma)

    def with_gamma(self, gamma: float) -> RewardDesign:
        """The same design at another discount (itself when equal)."""
        if float(gamma) == self.gamma:
            return self
        table = _table(self.levels, self.potential, self.trap, self.settings, float(gamma))
        table.setflags(write=False)
        return replace(self, gamma=float(gamma), table=table, _rows=table.tolist())

    def global_reward(self, q: Any, q_next: Any, guard: Any = None) -> Any:
        """Eq. 3.10 of a step from automaton state ``q`` to ``q_next`` (ints or arrays); ``guard``: the
        robustness of ``D_phi^q`` at the new state, read only by the dense design."""
        r = self.table[q, q_next]
        return r + guard if self.dense else r

    def global_reward_of_cells(self, product: Any, q: np.ndarray, new_cells: np.ndarray) -> np.ndarray:
        """``(B,)`` :meth:`global_reward` of entering joint cells ``new_cells (B, n)`` of ``product`` from
        automaton states ``q (B,)`` (the product's next state and, dense, its guard's robustness)."""
        q = np.asarray(q, dtype=np.int64)
        guard = product.guard_robustness(q, new_cells) if self.dense else None
        return self.global_reward(q, product.advance(q, new_cells), guard)

    def global_reward_one(self, q: int, q_next: int, guard: float | None = None) -> float:
        """:meth:`global_reward` for one step of one environment (Python numbers, cheaper there)."""
        r = self._rows[q][q_next]
        return r + guard if self.dense else r

    def agent_rewards(self, r_global: np.ndarray, r_local: np.ndarray) -> np.ndarray:
        """``(B, n)`` eq. 4.14 from the global reward ``(B,)`` and the local ones ``(B, n)``."""
        return mixed_reward(self.weights, r_global[:, None], r_local)

    def agent_reward(self, i: int, r_global: float, r_local: float) -> float:
        """Eq. 4.14 for agent ``i`` (its global reward alone when ``w_i = 1``)."""
        w = float(self.weights[i])
        return float(mixed_reward(w, r_global, r_local)) if w < 1 else r_global

    def with_weights(self, weights: Sequence[float] | np.ndarray) -> RewardDesign:
        """The same design with other weights ``w_i``."""
        array = np.array(weights, dtype=np.float64)
        array.setflags(write=False)
        return replace(self, weights=array)


def global_reward(product: Any, settings: RewardSettings, gamma: float, q: np.ndarray,
                  new_cells: np.ndarray) -> np.ndarray:
    """``(B,)`` the global reward of entering joint cells ``new_cells (B, n)`` from automaton states ``q (B,)``
    under ``settings`` at discount ``gamma`` (:meth:`RewardDesign.global_reward` on a product)."""
    design = RewardDesign.build(product, settings, gamma=gamma, rho_max=product.rho_max)
    return design.global_reward_of_cells(product, q, new_cells)
