"""What verify needs from a policy, an automaton and a multi-agent model.

verify depends on these small structural protocols, not on learner internals, so that
anything shaped like them can be checked: a :class:`learners.model.team.Team` from the grid maker
or from a Gymnasium environment's explicit model, a hand-written team in a test, or a user's
own.

Conventions (the product of paper Definition 6; the team's own conventions are those of
:mod:`learners.model.team`):

* A model is a team, a horizon, an automaton and the spec: :class:`TeamModel`.
* A *joint state* is ``states (n_agents,)``, one state index per agent; batches are
  ``(B, n_agents)`` int64. Agents move independently, each by its own sparse transitions;
  agents may differ in their numbers of states and actions.
* The *joint index* of ``(s_0, ..., s_{n-1})`` is ``numpy.ravel_multi_index(states,
  team.state_shape)``: agent 0 most significant, mixed radix
  (:func:`learners.model.team.joint_index`).
  Rollouts, the induced chain and the optimum all number joint states this way.
* A *valuation* is an int: bit ``i`` is proposition ``fsa.proposition_names[i]``
  (:class:`TeamModel` puts the team's propositions in that order).
* The automaton reads the valuation of every position of the trace, the start included:
  after position ``t`` it is in ``q_t = δ(q_{t-1}, L(s_t))`` with ``q_{-1} = fsa.initial``.
  The policy acts on ``(s_t, q_t)``. A horizon ``H`` means ``H`` moves, so ``H + 1``
  positions ``s_0 .. s_H``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tlkit.errors import InvalidAutomatonError, PolicyError, ShapeError
from tlkit.formula import Formula

__all__ = [
    "Automaton",
    "Policy",
    "Model",
    "TeamModel",
    "check_automaton",
    "check_model",
    "checked_actions",
    "sink_states",
    "state_names",
]


@runtime_checkable
class Policy(Protocol):
    """A deterministic joint policy.

    ``act(states (B, n_agents) int64, q (B,) int64) -> actions (B, n_agents) int64``, agent
    ``i``'s action in ``[0, team.action_shape[i])``.
    """

    def act(self, cells: np.ndarray, q: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Automaton(Protocol):
    """A complete deterministic finite automaton over valuations of propositions.

    Attributes:
        proposition_names: bit ``i`` of a valuation index is ``proposition_names[i]``.
        n_states: number of states.
        initial: the initial state.
        accepting: the accepting (final) states.
        trap: the rejecting sink, or None.

    ``transition_table()`` returns int64 ``(n_states, 2 ** len(proposition_names))``.
    """

    proposition_names: tuple[str, ...]
    n_states: int
    initial: int
    accepting: frozenset[int]
    trap: int | None

    def transition_table(self) -> np.ndarray: ...


@runtime_checkable
class Model(Protocol):
    """A multi-agent model with its specification, as rollouts and exact analysis need it.

    Attributes:
        team: a :class:`learners.model.team.Team` (or anything with its ``agents`` — each with
            ``n_states``, ``n_actions``, ``start`` and ``padded()`` — ``state_shape``,
            ``action_shape``, ``start``, ``propositions``, ``robustness``, ``sample()``,
            ``valuation()`` and ``proposition_robustness()``), its propositions in
            ``fsa.proposition_names`` order.
        horizon: the number of moves ``H`` of an episode (the step cap).
        fsa: the automaton of the specification.
        spec: the specification as a formula over ``fsa.proposition_names``; its robustness
            is evaluated on the proposition-robustness signals.
    """

    team: Any
    horizon: int
    fsa: Automaton
    spec: Formula


@dataclass(frozen=True, slots=True, eq=False)
class TeamModel:
    """A :class:`Model`: a team, a horizon, an automaton and the spec (validated on construction).

    The team's propositions are put in the automaton's order (``team.with_propositions``),
    so that valuation bit ``i`` is ``fsa.proposition_names[i]``.

    Attributes:
        team: the team (start, per-agent sparse transitions, robustness of each proposition).
        horizon: moves per episode.
        fsa: the automaton.
        spec: the formula over ``fsa.proposition_names``.
        layout: facts for figures and reports (a grid's ``width``, ``height``, ``sites``,
            ``obstacles``); the team's own ``layout`` when not given.

    Raises:
        ShapeError: a horizon that is not a non-negative integer; a proposition of the
            automaton the team does not label.
        InvalidAutomatonError: see :func:`check_automaton`.
    """

    team: Any
    horizon: int
    fsa: Any
    spec: Formula
    layout: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        check_automaton(self.fsa)
        names = tuple(self.fsa.proposition_names)
        if tuple(self.team.propositions) != names:
            object.__setattr__(self, "team", self.team.with_propositions(names))
        if self.layout is None:
            object.__setattr__(self, "layout", getattr(self.team, "layout", None))
        check_model(self)
        object.__setattr__(self, "horizon", int(self.horizon))

    @property
    def start(self) -> np.ndarray:
        """``(n_agents,)`` int64 start states."""
        return np.asarray(self.team.start, dtype=np.int64)

    def valuation(self, states: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 valuations of joint states ``(B, n)``."""
        return np.asarray(self.team.valuation(states), dtype=np.int64)

    def proposition_robustness(self, states: np.ndarray) -> np.ndarray:
        """``(B, n_props)`` robustness of each proposition, in ``fsa.proposition_names`` order."""
        return np.asarray(self.team.proposition_robustness(states), dtype=np.float64)


def state_names(fsa: Any) -> tuple[str, ...]:
    """Display names of the automaton's states (``fsa.states[i].name``, else ``q{i}``)."""
    states = getattr(fsa, "states", None)
    if states is not None:
        try:
            return tuple(str(s.name) for s in states)
        except AttributeError:
            pass
    return tuple(f"q{i}" for i in range(int(fsa.n_states)))


def sink_states(table: np.ndarray) -> np.ndarray:
    """Boolean ``(n_states,)``: states that every valuation maps to themselves."""
    return (table == np.arange(table.shape[0])[:, None]).all(axis=1)


def check_automaton(fsa: Any) -> np.ndarray:
    """Validate ``fsa`` against :class:`Automaton` and return its transition table.

    Raises:
        InvalidAutomatonError: a missing attribute, or a table of the wrong shape or range.
    """
    for name in ("proposition_names", "n_states", "initial", "accepting", "trap", "transition_table"):
        if not hasattr(fsa, name):
            raise InvalidAutomatonError(f"the automaton lacks {name!r} (see verify.model.Automaton)")
    table = np.asarray(fsa.transition_table())
    expected = (int(fsa.n_states), 2 ** len(fsa.proposition_names))
    if table.shape != expected:
        raise InvalidAutomatonError(f"transition table must have shape {expected}, found {table.shape}")
    if table.size and (table.min() < 0 or table.max() >= expected[0]):
        raise InvalidAutomatonError(f"transition table entries must be states in [0, {expected[0]}), found out-of-range values")
    if not 0 <= int(fsa.initial) < expected[0] or any(not 0 <= int(q) < expected[0] for q in fsa.accepting):
        raise InvalidAutomatonError("the initial or an accepting state is outside the automaton")
    return table.astype(np.int64, copy=False)


def check_model(model: Any) -> None:
    """Validate a :class:`Model`: a team whose propositions are the automaton's, a horizon, an automaton.

    Raises:
        ShapeError: no team, propositions out of the automaton's order, a horizon of the wrong type.
        InvalidAutomatonError: see :func:`check_automaton`.
    """
    team = getattr(model, "team", None)
    if team is None or not hasattr(team, "agents") or not hasattr(team, "state_shape"):
        raise ShapeError(f"a model needs a team (learners.model.team.Team), found {type(team).__name__}")
    check_automaton(model.fsa)
    names = tuple(model.fsa.proposition_names)
    if tuple(team.propositions) != names:
        raise ShapeError(f"the team's propositions {list(team.propositions)} must be the automaton's, in its "
                         f"order {list(names)} (TeamModel reorders them)")
    horizon = model.horizon
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 0:
        raise ShapeError(f"horizon must be a non-negative integer, found {horizon!r}")


def checked_actions(policy: Any, cells: np.ndarray, q: np.ndarray, action_shape: tuple[int, ...]) -> np.ndarray:
    """``policy.act(cells, q)`` checked for shape and per-agent range.

    Args:
        action_shape: ``(A_0, ..., A_{n-1})``, agent ``i``'s actions are ``0..A_i-1``.

    Raises:
        PolicyError: the policy has no ``act``, or returns the wrong shape, non-integers or
            an action outside its agent's range.
    """
    act = getattr(policy, "act", None)
    if not callable(act):
        raise PolicyError(f"a policy needs act(cells, q) -> actions, found {type(policy).__name__}")
    actions = np.asarray(act(cells, q))
    if actions.shape != cells.shape:
        raise PolicyError(f"policy.act returned shape {actions.shape}, expected {cells.shape} (batch, n_agents)")
    if actions.dtype.kind not in "iu":
        raise PolicyError(f"policy.act must return integer actions, found dtype {actions.dtype}")
    if actions.size:
        low, high = actions.min(axis=0), actions.max(axis=0)
        for i, size in enumerate(action_shape):
            if low[i] < 0 or high[i] >= size:
                bad = int(low[i] if low[i] < 0 else high[i])
                raise PolicyError(f"policy.act returned action {bad} for agent {i}, outside [0, {size})")
    return actions.astype(np.int64, copy=False)
