"""The FSA-augmented game of a scenario (grid or env team) as a PettingZoo ``ParallelEnv``.

Observations, per agent: ``joint`` (default) is every agent's state and the automaton state,
``MultiDiscrete([S_0, ..., S_{n-1}, n_states])``, the full Markov state; ``local`` is the agent's
own state and the automaton state, ``MultiDiscrete([S_i, n_states])``, what a
semi-decentralized agent sees (Algorithm 1). Actions: ``Discrete(A_i)`` (on a grid 4: up, down,
left, right). Moves are sampled by the team's rule (:mod:`learners.model.team`).
Rewards are the per-agent rewards of eq. 4.14 (the product's reward design); ``infos`` carry the
automaton state (``automaton``, :data:`learners.envs.keys.AUTOMATON`, as in the spec wrappers; ``q``
is a deprecated alias kept for this release), the valuation index and the global reward. All agents
terminate together on acceptance or the trap and are truncated together at the step cap.

Example:
    >>> env = GridEnv("paper")
    >>> observations, infos = env.reset(seed=0)
    >>> observations["A1"].tolist(), infos["A1"]["automaton"]
    ([20, 4, 0], 0)
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from learners.envs.keys import AUTOMATON, DEPRECATED_AUTOMATON
from learners.model.game import make_game
from learners.model.scenario import Scenario, load_scenario
from learners.spec.product import Product

__all__ = ["GridEnv"]


class GridEnv(ParallelEnv):
    """PettingZoo parallel environment over a scenario's product (Definition 6).

    Args:
        scenario: a :class:`~learners.Scenario`, a built-in name or a TOML path.
        observation: ``joint`` or ``local`` (see the module docstring).
        max_cycles: step cap (default: the scenario's horizon).
        render_mode: None or ``ansi`` (a text grid).
    """

    metadata = {"name": "tlkit_grid_v0", "render_modes": ["ansi"], "is_parallelizable": True}

    def __init__(self, scenario: Scenario | str, *, observation: str = "joint", max_cycles: int | None = None,
                 render_mode: str | None = None) -> None:
        if observation not in ("joint", "local"):
            raise ValueError(f"observation must be 'joint' or 'local', found {observation!r}")
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', found {render_mode!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.game = make_game(self.scenario)
        self.product = Product(self.game)
        self.team = self.product.team
        self.observation_kind = observation
        self.max_cycles = int(max_cycles if max_cycles is not None else self.scenario.horizon)
        self.render_mode = render_mode
        self.possible_agents = list(self.scenario.agent_names)
        self.agents: list[str] = []
        self._rng = np.random.default_rng()
        self._cells = self.team.start.copy()
        self._q = self.product.q_start
        self._t = 0

    @functools.cache  # noqa: B019 - PettingZoo requires the same space object per agent
    def observation_space(self, agent: str) -> spaces.MultiDiscrete:
        if self.observation_kind == "joint":
            return self.state_space
        index = self.possible_agents.index(agent)
        return spaces.MultiDiscrete([self.team.state_shape[index], self.product.n_states])

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(self.team.action_shape[self.possible_agents.index(agent)])

    @functools.cached_property
    def state_space(self) -> spaces.MultiDiscrete:
        return spaces.MultiDiscrete(list(self.team.state_shape) + [self.product.n_states])

    def state(self) -> np.ndarray:
        """The Markov state: every cell, then the automaton state."""
        return np.append(self._cells, self._q).astype(np.int64)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        cells, q = self.product.initial(1)
        self._cells, self._q, self._t = cells[0], int(q[0]), 0
        valuation = int(self.product.valuation(cells)[0])
        infos = {a: {AUTOMATON: self._q, DEPRECATED_AUTOMATON: self._q, "valuation": valuation} for a in self.agents}
        return self._observations(), infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for agent(s) {', '.join(missing)}")
        joint = np.array([[int(actions[a]) for a in self.possible_agents]], dtype=np.int64)
        out = self.product.step(self._cells[None, :], np.array([self._q]), joint, self._rng)
        self._cells, self._q, self._t = out.cells[0], int(out.q[0]), self._t + 1
        terminated = bool(out.terminated[0])
        truncated = not terminated and self._t >= self.max_cycles
        agents = list(self.agents)
        observations = self._observations(agents)
        rewards = {a: float(out.rewards[0, i]) for i, a in enumerate(self.possible_agents) if a in agents}
        info = {AUTOMATON: self._q, DEPRECATED_AUTOMATON: self._q, "valuation": int(self.product.valuation(out.cells)[0]),
                "global_reward": float(out.global_reward[0]), "accepting": bool(self.product.accepting[self._q])}
        if terminated or truncated:
            self.agents = []
        return (observations, rewards, dict.fromkeys(agents, terminated), dict.fromkeys(agents, truncated),
                {a: dict(info) for a in agents})

    def _observations(self, agents: list[str] | None = None) -> dict[str, np.ndarray]:
        agents = self.agents if agents is None else agents
        if self.observation_kind == "joint":
            joint = self.state()
            return {a: joint.copy() for a in agents}
        index = {a: i for i, a in enumerate(self.possible_agents)}
        return {a: np.array([self._cells[index[a]], self._q], dtype=np.int64) for a in agents}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        state = self.product.fsa.states[self._q].name
        layout = self.team.layout
        if not hasattr(layout, "width"):  # not a grid: the agents' states
            where = ", ".join(f"{a} in {int(c)}" for a, c in zip(self.possible_agents, self._cells, strict=True))
            return f"{where}\nstep {self._t}, automaton {state}\n"
        grid = [["." for _ in range(layout.width)] for _ in range(layout.height)]
        for name, cells in list(layout.obstacles.items()) + list(layout.sites.items()):
            for c in cells:
                grid[c // layout.width][c % layout.width] = name[0]
        for i, c in enumerate(self._cells):
            grid[int(c) // layout.width][int(c) % layout.width] = str(i + 1)
        return "\n".join(" ".join(row) for row in grid) + f"\nstep {self._t}, automaton {state}\n"

    def close(self) -> None:
        return None
