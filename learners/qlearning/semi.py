"""Semi-decentralized Q-learning on the FSA-augmented product (paper Algorithm 1).

Each agent ``i`` keeps its own table over (own cell, shared automaton state) x own action and
updates it with its own reward ``r_i = w_i r_g + (1 - w_i) r_{i,l}`` (eqs. 4.14, 4.17). All
agents choose epsilon-greedy actions at the same time and share the automaton state, which the
coordinator advances on the joint new state. Actions maximize Q (Algorithm 1 writes ``argmin``
in lines 7 and 16; the text around it, eq. 4.15 aside, maximizes the return, so this is read as a typo).

Table axis order, per run: ``(agent, state, automaton state, action)``: ``table[i, s_i, q, a_i]``;
one table per agent stacked on the first axis. Agents may differ in their numbers of states
``S_i`` and actions ``A_i`` (:class:`learners.model.team.Team`): the stack is padded to ``max S_i``
states and ``max A_i`` actions, and the padding (``table[i, s, :, a]`` with ``s >= S_i`` or
``a >= A_i``) keeps its initial value and is never chosen, read or updated. For the paper's
scenario that is 2 x 25 x 8 x 4 = 1,600 entries, as §V states.

Example:
    >>> from learners import GridGame, load_scenario
    >>> learner = SemiDecentralizedQ(GridGame(load_scenario("paper")))
    >>> learner.table_shape, learner.table_entries
    ((2, 25, 8, 4), 1600)
"""

from __future__ import annotations

from learners.qlearning import kernels
from learners.qlearning.training import TabularQ

__all__ = ["SemiDecentralizedQ"]


class SemiDecentralizedQ(TabularQ):
    """Algorithm 1, many independent runs at once (see :meth:`TabularQ.train`).

    Args:
        game_or_product: a game (:class:`~learners.GridGame`, :func:`learners.model.game.make_game`) or its
            :class:`~learners.Product`.
        hyperparameters: learning settings (default: the scenario's ``[learning]``).
        memory_budget: largest total table size in bytes (default: the hyper-parameters').
    """

    algo = "semi"
    _kernel = staticmethod(kernels.semi_chunk)

    @property
    def table_shape(self) -> tuple[int, ...]:
        """``(n_agents, max S_i, n_automaton_states, max A_i)``."""
        team = self.product.team
        return (team.n_agents, max(team.state_shape), self.product.n_states, max(team.action_shape))
