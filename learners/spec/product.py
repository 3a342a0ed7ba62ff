"""The FSA-augmented Markov game (paper Definition 6) and its rewards (eqs. 3.10, 3.11, 4.14).

The product state is the agents' states (grid cells, or a model's states) and one automaton
state shared by all agents. The automaton reads the valuation of each joint state, the start
included: the episode begins in ``delta(q0, L(start))``, and a step from ``(states, q)`` to
``states'`` moves it to ``delta(q, L(states'))``.

Labels (paper Problem 5) come from the team (:class:`learners.model.team.Team`): a proposition's
robustness at a joint state is the max over the agents of their own robustness tables
(``-inf`` for an agent that cannot serve it), and it holds iff that is > 0. On a grid
(:mod:`learners.model.grid`) that is ``c - distance`` to the site, with the threshold ``c`` in (0, 1]
(``[grid] threshold``: a setting of the model, not of the reward).

Rewards, for a step from ``(states, q)`` to ``states'``:

* global (3.10): ``r_g = rho(states', D_phi^q)``, the robustness of the progress guard of ``q``
  (disjunction of the guards of the edges to the non-trap states other than ``q``) at the new
  joint state (``dense``); or, read as an indicator, the levels passed (``sparse``) or 1 (``indicator``)
  when the automaton advances to such a state, else 0; minus a step cost, plus optional shaping
  (:mod:`learners.spec.rewards`);
* local (3.11) of agent j: the same at the joint state where only agent j has moved;
* per agent (4.14): ``r_i = w_i r_g + (1 - w_i) r_{i,l}``.

The design (mode, step cost, shaping, the weights ``w_i``, the discount of the shaping term) is one
value, :attr:`Product.design` (:class:`learners.spec.rewards.RewardDesign`), built once from the
scenario's ``[reward]`` and ``[learning] gamma``; every reward here is computed by it.

An episode terminates when the automaton reaches the trap, or an accepting state of a terminal
automaton (accepting states absorbing, as for co-safe specs); other automata run to the step cap.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learners.model.team import FlatTeam, Team
from learners.spec.guard_robustness import GuardProgram, compile_guards, evaluate
from learners.spec.rewards import RewardDesign, one_moved
from tlkit.errors import BudgetExceededError, ScenarioError, ShapeError
from tlkit.units import format_bytes

__all__ = ["Product", "ProductStep"]


@dataclass(frozen=True, slots=True)
class ProductStep:
    """One step of a batch of product states.

    Attributes:
        cells: ``(B, n)`` new cells.
        q: ``(B,)`` new automaton states.
        rewards: ``(B, n)`` per-agent rewards (4.14).
        global_reward: ``(B,)`` global reward (3.10).
        terminated: ``(B,)`` episode over (acceptance or trap).
    """

    cells: np.ndarray
    q: np.ndarray
    rewards: np.ndarray
    global_reward: np.ndarray
    terminated: np.ndarray


@dataclass(frozen=True, slots=True)
class Product:
    """The FSA-augmented product of a game (:class:`~learners.GridGame` or :class:`~learners.model.game.TeamGame`).

    Attributes:
        game: the game; ``fsa`` its automaton.
        team: the game's team with its robustness rows in the automaton's proposition order.
        flat: the team's arrays concatenated for the compiled kernels (:class:`~learners.model.team.FlatTeam`).
        proposition_names: the automaton's propositions (bit i of a valuation index = name i holds).
        capable: ``(n_agents, n_props)`` bool, agent i can make proposition p true.
        agent_robustness: ``(n_agents, n_props, max_states)`` per-agent robustness, ``-inf`` where
            not capable and past an agent's states.
        delta: ``(n_states, 2**n_props)`` automaton transition table.
        guards: compiled progress guards, one per automaton state.
        accepting, trap: ``(n_states,)`` bool masks; ``terminal_states``: where an episode ends.
        design: the reward design (:class:`~learners.spec.rewards.RewardDesign`) at the scenario's
            ``[learning] gamma``; :meth:`design_at` gives it at a learner's own.
        q_start: the automaton state after reading the start states.
    """

    game: Any
    fsa: Any = field(init=False, repr=False)
    team: Team = field(init=False, repr=False)
    flat: FlatTeam = field(init=False, repr=False)
    proposition_names: tuple[str, ...] = field(init=False)
    capable: np.ndarray = field(init=False, repr=False)
    agent_robustness: np.ndarray = field(init=False, repr=False)
    delta: np.ndarray = field(init=False, repr=False)
    guards: GuardProgram = field(init=False, repr=False)
    accepting: np.ndarray = field(init=False, repr=False)
    trap: np.ndarray = field(init=False, repr=False)
    terminal_states: np.ndarray = field(init=False, repr=False)
    design: RewardDesign = field(init=False, repr=False)
    q_start: int = field(init=False)

    def __post_init__(self) -> None:
        game, fsa = self.game, self.game.fsa
        scenario = game.scenario
        put = object.__setattr__
        names = tuple(fsa.proposition_names)
        try:
            team = game.team.with_propositions(names)
        except ShapeError as error:
            raise ScenarioError(f"spec: {error}") from error
        _check_budget(team, fsa, int(getattr(game, "memory_budget", None) or scenario.learning.memory_budget))
        flat = team.flat()
        n_states = fsa.n_states
        accepting, trap, terminal = fsa.state_masks()
        for name, value in (("fsa", fsa), ("team", team), ("flat", flat), ("proposition_names", names),
                            ("capable", team.capable), ("agent_robustness", flat.robustness),
                            ("delta", np.asarray(fsa.transition_table(), dtype=np.int64)),
                            ("guards", compile_guards([fsa.progress_guard(q) for q in range(n_states)], names)),
                            ("accepting", accepting), ("trap", trap), ("terminal_states", terminal)):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            put(self, name, value)
        put(self, "design", RewardDesign.build(self, scenario.reward, gamma=scenario.learning.gamma,
                                               rho_max=scenario.rho_max, weights=[a.weight for a in scenario.agents]))
        q_start = int(self.delta[fsa.initial, self.valuation(team.start[None, :])[0]])
        if terminal[q_start]:
            what = "the trap" if trap[q_start] else "an accepting state"
            raise ScenarioError(f"spec: the automaton is in {what} already at the start states; nothing to learn")
        put(self, "q_start", q_start)

    @property
    def model_bytes(self) -> int:
        """Bytes of the model the learners read: the team, its flat copy, the automaton tables."""
        return 2 * self.team.nbytes + self.delta.nbytes

    @property
    def weights(self) -> np.ndarray:
        """``(n_agents,)`` ``w_i`` of eq. 4.14 (the design's)."""
        return self.design.weights

    @property
    def rho_max(self) -> float:
        """Robustness of ``true`` in a progress guard (the design's)."""
        return self.design.rho_max

    @property
    def dense(self) -> bool:
        return self.design.dense

    def design_at(self, gamma: float | None) -> RewardDesign:
        """The reward design at a learner's discount ``gamma`` (None: the scenario's ``[learning] gamma``)."""
        return self.design if gamma is None else self.design.with_gamma(gamma)

    @property
    def n_props(self) -> int:
        return len(self.proposition_names)

    @property
    def n_states(self) -> int:
        return int(self.delta.shape[0])

    def valuation(self, cells: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 valuation index of joint states ``cells (B, n)`` (bit i: proposition i holds)."""
        return self.team.valuation(self.game.check_cells(cells))

    def proposition_robustness(self, cells: np.ndarray) -> np.ndarray:
        """``(B, n_props)`` robustness, maxed over the capable agents (Problem 5; on a grid ``c - distance``)."""
        return self.team.proposition_robustness(self.game.check_cells(cells))

    def nominal_step(self, cells: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """``(B, n)`` next states by every agent's nominal (noise-free) move (:attr:`AgentMDP.nominal`)."""
        cells = self.game.check_cells(cells)
        actions = self.team.check_actions(actions, cells.shape[0])
        moves = []
        for i, a in enumerate(self.team.agents):
            assert a.nominal is not None  # filled in on construction
            moves.append(a.nominal[cells[:, i], actions[:, i]])
        return np.stack(moves, axis=1)

    def advance(self, q: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``(B,)`` next automaton state after reading the valuation of ``cells``."""
        return self.delta[self._check_q(q, cells), self.valuation(cells)]

    def guard_robustness(self, q: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``(B,)`` robustness of the progress guard ``D_phi^q`` at ``cells``."""
        q = self._check_q(q, cells)
        return evaluate(self.guards, q, self.proposition_robustness(cells), rho_max=self.rho_max)

    def global_reward(self, q: np.ndarray, new_cells: np.ndarray, gamma: float | None = None) -> np.ndarray:
        """``(B,)`` eq. 3.10 in the reward design (:meth:`RewardDesign.global_reward`); ``gamma`` (default
        the design's) enters only a shaping term."""
        return self.design_at(gamma).global_reward_of_cells(self, self._check_q(q, new_cells), new_cells)

    def local_rewards(self, q: np.ndarray, cells: np.ndarray, new_cells: np.ndarray) -> np.ndarray:
        """``(B, n)`` eq. 3.11: the global reward at the joint state where only agent j has moved."""
        cells, new_cells = self.game.check_cells(cells), self.game.check_cells(new_cells)
        batch, n = cells.shape
        mixed = one_moved(cells, new_cells, axis=1).reshape(batch * n, n)
        q_rep = np.repeat(self._check_q(q, cells), n)
        return self.global_reward(q_rep, mixed).reshape(batch, n)

    def rewards(self, q: np.ndarray, cells: np.ndarray, new_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-agent rewards ``(B, n)`` (4.14, :meth:`RewardDesign.agent_rewards`) and the global reward ``(B,)``."""
        r_global = self.global_reward(q, new_cells)
        return self.design.agent_rewards(r_global, self.local_rewards(q, cells, new_cells)), r_global

    def step(self, cells: np.ndarray, q: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> ProductStep:
        """Move a batch of product states one step (Definition 6, eq. 3.9)."""
        cells = self.game.check_cells(cells)
        q = self._check_q(q, cells)
        new_cells = self.game.step(cells, actions, rng)
        rewards, r_global = self.rewards(q, cells, new_cells)
        q_next = self.advance(q, new_cells)
        return ProductStep(new_cells, q_next, rewards, r_global, self.terminal_states[q_next])

    def initial(self, batch: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Start states ``(batch, n)`` and automaton states ``(batch,)``."""
        cells = np.repeat(self.team.start[None, :], batch, axis=0)
        return cells, np.full(batch, self.q_start, dtype=np.int64)

    def _check_q(self, q: np.ndarray, cells: np.ndarray) -> np.ndarray:
        q = np.asarray(q)
        if q.shape != (np.shape(cells)[0],):
            raise ShapeError(f"q must have shape ({np.shape(cells)[0]},) to match cells {np.shape(cells)}, "
                             f"found {q.shape}")
        if q.size and (q.min() < 0 or q.max() >= self.n_states):
            raise ValueError(f"automaton states must be in [0, {self.n_states}), found {q.min()}..{q.max()}")
        return q.astype(np.int64, copy=False)


def _check_budget(team: Team, fsa: Any, budget: int) -> None:
    """The product's tables (the team's flat copy, the automaton's table) within ``budget``, before building them."""
    need = 2 * team.nbytes + 8 * int(fsa.n_states) * 2 ** len(fsa.proposition_names)
    if need > budget:
        raise BudgetExceededError(
            f"the product needs about {need:,} bytes ({format_bytes(need)}: the model and the automaton's "
            f"{fsa.n_states} x 2^{len(fsa.proposition_names)} table), over the memory budget of {budget:,} bytes "
            f"({format_bytes(budget)}); raise the budget (--memory-budget, learning.memory_budget)")
