"""Reward designs: the global reward of a step from ``(s, q)`` to ``s'`` (automaton ``q -> q'``).

Every design is ``r = base + shaping - c``, with ``c`` the per-step cost (``[reward] step_cost``,
paid on every step, 0 by default):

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

Local rewards (3.11) and per-agent rewards (4.14) use the same function at the joint state where
only agent j has moved, as before.

Example:
    >>> from learners import GridGame, Product, load_scenario
    >>> automaton_levels(Product(GridGame(load_scenario("paper")))).tolist()
    [3.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 0.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["automaton_levels", "potential", "transition_table", "global_reward"]


def automaton_levels(product) -> np.ndarray:
    """``(n_q,)`` distance to acceptance ``V(q)`` (inf where acceptance is unreachable, e.g. the trap)."""
    delta = np.asarray(product.delta)
    n_q, n_v = delta.shape
    cost = np.maximum(1, np.array([bin(v).count("1") for v in range(n_v)], dtype=np.float64))
    leaves = delta != np.arange(n_q)[:, None]
    v = np.where(product.accepting, 0.0, np.inf)
    for _ in range(n_q):  # Bellman-Ford: shortest paths have at most n_q - 1 edges
        through = np.where(leaves, cost[None, :] + v[delta], np.inf).min(axis=1)
        new = np.where(product.accepting, 0.0, np.minimum(v, through))
        if np.array_equal(new, v):
            break
        v = new
    if product.trap.any():
        v[np.asarray(product.trap)] = np.inf
    return v


def potential(product) -> np.ndarray:
    """``(n_q,)`` ``Phi(q) = -V(q)``; 0 on accepting states; ``-(max finite V + 1)`` where V is infinite."""
    v = automaton_levels(product)
    finite = v[np.isfinite(v)]
    return np.where(np.isfinite(v), -v, -(finite.max(initial=0.0) + 1.0))


def transition_table(product, settings, gamma: float) -> np.ndarray:
    """``(n_q, n_q)`` the part of the reward that depends on ``(q, q')`` only: sparse base, shaping, step cost."""
    n_q = product.n_states
    table = np.full((n_q, n_q), -float(settings.step_cost))
    if settings.mode == "indicator":
        moved = np.arange(n_q)[:, None] != np.arange(n_q)[None, :]
        table += (moved & ~np.asarray(product.trap)[None, :]).astype(np.float64)
    if settings.mode == "sparse":
        v = automaton_levels(product)
        with np.errstate(invalid="ignore"):
            drop = v[:, None] - v[None, :]
        table += np.where(np.asarray(product.trap)[None, :] | ~np.isfinite(drop), 0.0, drop)
    if settings.shaping == "automaton":
        phi = potential(product)
        table += gamma * phi[None, :] - phi[:, None]
    return table


def global_reward(product, settings, gamma: float, q: np.ndarray, new_cells: np.ndarray) -> np.ndarray:
    """``(B,)`` the global reward of entering joint cells ``new_cells (B, n)`` from automaton states ``q (B,)``."""
    q = np.asarray(q, dtype=np.int64)
    q_next = product.advance(q, new_cells)
    out = transition_table(product, settings, gamma)[q, q_next]
    if settings.mode == "dense":
        out = out + product.guard_robustness(q, new_cells)
    return out
