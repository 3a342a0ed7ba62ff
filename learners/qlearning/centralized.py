"""Centralized Q-learning on the FSA-augmented product (paper §IV-A, eq. 4.13).

One pseudo agent whose state is the joint cell tuple and the automaton state and whose action
is the joint action, learning from the global reward (3.10). Its table grows as
``prod_i (S_i * A_i)``, so it is checked against a memory budget before it is allocated and
refused with a :class:`~tlkit.errors.BudgetExceededError` giving the bytes.

Table axis order, per run: ``(joint state, automaton state, joint action)``. The joint state
of ``(s_0, ..., s_{n-1})`` is ``numpy.ravel_multi_index(states, (S_0, ..., S_{n-1}))`` (agent 0
most significant, mixed radix when agents differ: :meth:`learners.model.team.Team.joint_index`), the
joint action likewise over ``(A_0, ..., A_{n-1})``. For the paper's scenario: 625 x 8 x 16 =
80,000 entries, as §V states.

Example:
    >>> from learners import GridGame, load_scenario
    >>> learner = CentralizedQ(GridGame(load_scenario("paper")))
    >>> learner.table_shape, learner.table_entries
    ((625, 8, 16), 80000)
"""

from __future__ import annotations

from learners.qlearning import kernels
from learners.qlearning.training import TabularQ

__all__ = ["CentralizedQ"]


class CentralizedQ(TabularQ):
    """Eq. 4.13 over joint states and actions, many independent runs at once (see :meth:`TabularQ.train`).

    Args:
        game_or_product: a game (:class:`~learners.GridGame`, :func:`learners.model.game.make_game`) or its
            :class:`~learners.Product`.
        hyperparameters: learning settings (default: the scenario's ``[learning]``).
        memory_budget: largest total table size in bytes (default: the hyper-parameters').
    """

    algo = "centralized"
    _kernel = staticmethod(kernels.centralized_chunk)

    @property
    def table_shape(self) -> tuple[int, ...]:
        """``(prod S_i, n_automaton_states, prod A_i)``."""
        team = self.product.team
        return (team.n_joint_states, self.product.n_states, team.n_joint_actions)
