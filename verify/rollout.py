"""Seeded, vectorized rollouts of a deterministic policy in a team's stochastic model.

All episodes of a batch advance together: the only Python loop runs over time steps (up
to the horizon), each step a handful of array operations over the whole batch (and one
gather per agent). Agents move by the team's sampling rule (:meth:`learners.model.team.Team.sample`):
one uniform ``u`` per agent and step, drawn as ``rng.random((B, n_agents))``, and the first
successor whose cumulative probability exceeds ``u``. The automaton advances through its
dense transition table on the valuation of each new joint state (:mod:`verify.model`
states the conventions). An episode ends when its automaton state is a sink (the
accepting sink or the trap: nothing can change its verdict any more) or after ``horizon``
moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learners.model.team import joint_index, joint_states
from verify.model import check_automaton, check_model, checked_actions, sink_states

__all__ = ["Labels", "Rollouts", "simulate"]


@dataclass(frozen=True, slots=True)
class Rollouts:
    """A batch of episodes, padded to ``horizon + 1`` positions.

    Attributes:
        cells: ``(N, H+1, n_agents)`` int64 positions; after an episode ends its last
            position repeats. None for runs read from traces, which have no positions.
        automaton: ``(N, H+1)`` int64, the automaton state after reading position ``t``.
        valuations: ``(N, H+1)`` int64 valuation index of position ``t``.
        robustness: ``(N, H+1, n_props)`` float64 robustness of each proposition at ``t``.
        lengths: ``(N,)`` int64 number of positions of each episode, in ``[1, H+1]``.
        seeds: ``(N,)`` int64, the seed each episode's environment was reset with
            (``env.reset(seed=...)``), for episodes stepped in a user's environment
            (:mod:`verify.env.blackbox`); None for the model's own rollouts, which draw from one
            generator.
        actions: ``(N, H, n_agents)``, the joint action made at move ``t`` (from position ``t``
            to ``t + 1``), agents in the environment's order: int64 with ``-1`` where no move
            was made (the episode was over, or the agent had left it) when every action space
            is ``Discrete``, else an object array holding each action as the policy gave it
            (None where no move was made). None when not recorded.

    With ``seeds`` and ``actions`` an episode can be re-run step by step: reset its
    environment with its seed and make its actions (the policy's, being deterministic); the
    automaton states of ``automaton`` and the robustness of ``robustness`` come out again.
    """

    cells: np.ndarray | None
    automaton: np.ndarray
    valuations: np.ndarray
    robustness: np.ndarray
    lengths: np.ndarray
    seeds: np.ndarray | None = None
    actions: np.ndarray | None = None

    @property
    def episodes(self) -> int:
        return int(self.lengths.size)


#: Largest joint-state space whose labels are tabulated up front (the paper's is 625).
_TABLE_JOINT = 1 << 16


class Labels:
    """A team's valuation and proposition robustness of joint states (``team.valuation``,
    ``team.proposition_robustness``), for batches of any shape ``(..., n_agents)``.

    When the joint states are few, both are tabulated once over all of them (by joint index)
    and read with one gather; otherwise each batch asks the team.
    """

    def __init__(self, team) -> None:
        self.team = team
        self.n_props = len(team.propositions)
        self.shape = tuple(int(n) for n in team.state_shape)
        self.joint_valuation = self.joint_robustness = None
        if float(np.prod(self.shape, dtype=np.float64)) <= _TABLE_JOINT:
            states = joint_states(np.arange(int(np.prod(self.shape)), dtype=np.int64), self.shape)
            self.joint_valuation, self.joint_robustness = self._valuation(states), self._robustness(states)

    def valuation(self, states: np.ndarray) -> np.ndarray:
        """``(...)`` int64 for states ``(..., n_agents)``."""
        if self.joint_valuation is not None:
            return self.joint_valuation[joint_index(states, self.shape)]
        return self._valuation(states)

    def robustness(self, states: np.ndarray) -> np.ndarray:
        """``(..., n_props)`` for states ``(..., n_agents)``."""
        if self.joint_robustness is not None:
            return self.joint_robustness[joint_index(states, self.shape)]
        return self._robustness(states)

    def _valuation(self, states: np.ndarray) -> np.ndarray:
        flat = states.reshape(-1, len(self.shape))
        return np.asarray(self.team.valuation(flat), dtype=np.int64).reshape(states.shape[:-1])

    def _robustness(self, states: np.ndarray) -> np.ndarray:
        flat = states.reshape(-1, len(self.shape))
        out = np.asarray(self.team.proposition_robustness(flat), dtype=np.float64)
        return out.reshape(states.shape[:-1] + (self.n_props,))


def simulate(model, policy, episodes: int, rng: np.random.Generator, *, labels: Labels | None = None) -> Rollouts:
    """Roll out ``policy`` in ``model`` for ``episodes`` episodes.

    Args:
        model: a :class:`verify.model.Model`.
        policy: a :class:`verify.model.Policy`.
        episodes: batch size ``N >= 1``.
        rng: the source of randomness (``numpy.random.default_rng(seed)``).
        labels: precomputed :class:`Labels` of ``model.team`` (built if None).

    Raises:
        PolicyError: the policy returns actions of the wrong shape or range.
        ShapeError: the model's arrays have the wrong shapes.
    """
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, found {episodes!r}")
    check_model(model)
    table = check_automaton(model.fsa)
    team = model.team
    labels = labels if labels is not None else Labels(team)
    start = np.asarray(team.start, dtype=np.int64)
    sink = sink_states(table)
    horizon = int(model.horizon)
    # time-major while stepping (each step writes one contiguous slab), batch-major when returned
    cells = np.empty((horizon + 1, episodes, start.size), dtype=np.int64)
    automaton = np.empty((horizon + 1, episodes), dtype=np.int64)
    valuations = np.empty((horizon + 1, episodes), dtype=np.int64)
    cells[0] = start
    valuations[0] = labels.valuation(cells[0])
    automaton[0] = table[int(model.fsa.initial), valuations[0]]
    lengths = np.full(episodes, horizon + 1, dtype=np.int64)
    lengths[sink[automaton[0]]] = 1
    live = np.flatnonzero(~sink[automaton[0]])
    t = 0
    while t < horizon and live.size:  # episodes in a sink are over; the others move
        now, q = cells[t, live], automaton[t, live]
        actions = checked_actions(policy, now, q, tuple(team.action_shape))
        nxt = team.sample(now, actions, rng)
        cells[t + 1], automaton[t + 1], valuations[t + 1] = cells[t], automaton[t], valuations[t]
        cells[t + 1, live] = nxt
        valuations[t + 1, live] = labels.valuation(nxt)
        automaton[t + 1, live] = table[q, valuations[t + 1, live]]
        t += 1
        ended = sink[automaton[t, live]]
        lengths[live[ended]] = t + 1
        live = live[~ended]
    # after the last move anyone made, every episode stands still: repeat its last position
    cells[t + 1:], automaton[t + 1:], valuations[t + 1:] = cells[t], automaton[t], valuations[t]
    robustness = np.empty((episodes, horizon + 1, len(model.fsa.proposition_names)))
    moved = np.ascontiguousarray(cells[: t + 1].transpose(1, 0, 2))
    robustness[:, : t + 1] = labels.robustness(moved)
    robustness[:, t + 1:] = robustness[:, t:t + 1]
    return Rollouts(np.ascontiguousarray(cells.transpose(1, 0, 2)), np.ascontiguousarray(automaton.T),
                    np.ascontiguousarray(valuations.T), robustness, lengths)
