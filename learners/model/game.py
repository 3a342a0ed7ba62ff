"""A scenario's Markov game, whatever made its team: the team, the automaton, the scenario.

Everything downstream (the product, the learners, the PettingZoo view, policies) reads a game's
``team`` (:class:`learners.model.team.Team`), ``fsa`` and ``scenario``. A grid scenario's game is a
:class:`learners.GridGame` (grid facts beside the team); a scenario with an ``[env]`` table
gets a :class:`TeamGame` over the team read from the Gymnasium environment's explicit model
(:mod:`learners.model.toytext`), labelled by its ``[labels]``.

Example:
    >>> from learners.model.scenario import load_scenario
    >>> game = make_game(load_scenario("frozenlake-two"))
    >>> type(game).__name__, game.team.agent_names, game.team.state_shape, game.team.propositions
    ('TeamGame', ('a', 'b'), (16, 16), ('goal_a', 'goal_b', 'hole'))
    >>> game.team.agents[0].distribution(14, 2), int(game.team.agents[0].nominal[14, 2])  # right, next to the goal
    ((array([10, 14, 15]), array([0.33333333, 0.33333333, 0.33333333])), 15)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learners.model.grid import GridGame, _automaton, check_model_budget, grid_team
from learners.model.labelling import parse_labels
from learners.model.scenario import Scenario
from learners.model.team import Team
from learners.model.toytext import agent_from_env, make_env, team_from_env
from tlkit.errors import ScenarioError, ShapeError

__all__ = ["TeamGame", "make_game", "env_team", "scenario_team"]


def scenario_team(scenario: Scenario, *, memory_budget: int | None = None) -> Team:
    """The team of a scenario, grid or env, labelled with its spec's propositions."""
    if scenario.env is not None:
        return env_team(scenario, memory_budget=memory_budget)

    return grid_team(scenario, memory_budget=memory_budget)


def env_team(scenario: Scenario, *, memory_budget: int | None = None) -> Team:
    """The team of an env scenario: one copy of the environment's MDP per agent, labelled by ``[labels]``.

    Raises:
        ScenarioError: an unknown environment, one without an explicit model, labels that do
            not fit its states, a start outside them.
        BudgetExceededError: the model exceeds the memory budget.
    """
    if scenario.env is None:
        raise ScenarioError(f"{scenario.source}: a grid scenario; its team is made by learners.model.grid.grid_team")
    env = make_env(scenario.env.id, **dict(scenario.env.args))
    try:
        inner = env.unwrapped
        model = getattr(inner, "P", None)
        if model is None:
            raise ScenarioError(f"env.id: {scenario.env.id} exposes no explicit model (env.unwrapped.P); a scenario "
                                "needs one to build its team")
        n_states = len(model)
        for i, agent in enumerate(scenario.agents):
            if agent.start is not None and agent.start >= n_states:
                raise ScenarioError(f"agents[{i}].start: {agent.start} is not a state in [0, {n_states})")
        labels = parse_labels(dict(scenario.labels), n_states=n_states, source="labels")
        starts = None
        if any(a.start is not None for a in scenario.agents):
            default = _initial_state(env)
            starts = [default if a.start is None else a.start for a in scenario.agents]
        team = _with_nominal(team_from_env(env, labels, agents=scenario.agent_names, starts=starts), scenario)
    finally:
        env.close()
    budget = scenario.learning.memory_budget if memory_budget is None else int(memory_budget)
    check_model_budget(2 * team.nbytes, budget, f"the model of {scenario.env.id} for {scenario.n_agents} agent{'s' * (scenario.n_agents != 1)}")
    return team


def _with_nominal(team: Team, scenario: Scenario) -> Team:
    """A slippery environment's nominal moves are those of the same environment without slip.

    ``is_slippery = true`` (FrozenLake) makes every move go the intended way or to either side;
    the greedy evaluations and the optimal makespan read the intended way, as on a grid
    without slip. Other environments keep the most likely successor.
    """
    if scenario.env is None or scenario.env.args.get("is_slippery") is not True:
        return team

    env = make_env(scenario.env.id, **{**dict(scenario.env.args), "is_slippery": False})
    try:
        plain, _ = agent_from_env(env)
    finally:
        env.close()
    if plain.n_states != team.agents[0].n_states or plain.n_actions != team.agents[0].n_actions:
        return team
    return team.replace(agents=tuple(a.replace(nominal=plain.nominal) for a in team.agents))


def _initial_state(env: Any) -> int:
    agent, _ = agent_from_env(env)
    return agent.start


@dataclass(frozen=True, slots=True)
class TeamGame:
    """A scenario's team and automaton (for teams that are not grids).

    Args:
        scenario: the scenario.
        team: its team (default: read with :func:`env_team`).
        fsa: the automaton (default: translated from the spec, or loaded from ``spec.file``).
        memory_budget: bytes the model may take (default: the scenario's).

    Attributes:
        n_agents, start: the team's.
    """

    scenario: Scenario
    team: Team = None  # type: ignore[assignment]
    fsa: Any = None
    memory_budget: int | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        if self.team is None:
            put(self, "team", env_team(self.scenario, memory_budget=self.memory_budget))
        if self.fsa is None:
            put(self, "fsa", _automaton(self.scenario))

    @property
    def n_agents(self) -> int:
        return self.team.n_agents

    @property
    def start(self) -> np.ndarray:
        return self.team.start

    @property
    def layout(self) -> Any:
        return self.team.layout

    def step(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Next states ``(B, n)`` by the team's sampling rule (one ``rng.random((B, n))`` draw)."""
        states = self.check_cells(states)
        if np.shape(actions) != states.shape:
            raise ShapeError(f"actions must have the shape of states {states.shape}, found {np.shape(actions)}")
        return self.team.sample(states, actions, rng)

    def check_cells(self, states: np.ndarray) -> np.ndarray:
        """``states`` as int64 ``(B, n_agents)`` in range (the team's check)."""
        return self.team.check_states(states)


def make_game(scenario: Scenario, *, fsa: Any = None, memory_budget: int | None = None) -> Any:
    """The game of a scenario: a :class:`learners.GridGame` for a grid, a :class:`TeamGame` for an env."""
    if scenario.env is not None:
        return TeamGame(scenario, fsa=fsa, memory_budget=memory_budget)

    return GridGame(scenario, fsa=fsa, memory_budget=memory_budget)
