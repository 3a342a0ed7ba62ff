"""Grid teams and hand-written policies for verify's tests (actions as in learners: up, down, left, right).

``grid_team`` is the paper's grid world (Fig. 3a, Problem 5) written as a
:class:`learners.model.team.Team` straight from its deterministic moves, sparsely: the chosen
move happens with probability ``1 - slip``, one of the four drawn uniformly with
probability ``slip``; a move off the grid or onto an obstacle stays put. A proposition
holds where a capable agent stands on one of its sites; its robustness is
``threshold - Manhattan distance`` to the nearest site, ``-inf`` for the other agents.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from learners.model.team import AgentMDP, Team
from verify.model import TeamModel

ACTIONS = ("up", "down", "left", "right")
ACTION_DELTAS = ((-1, 0), (1, 0), (0, -1), (0, 1))
UP, DOWN, LEFT, RIGHT = range(4)


def grid_moves(width: int, height: int, obstacles: Iterable[int] = ()) -> np.ndarray:
    """``(cells, 4)`` the cell each deterministic move leads to."""
    cells = np.arange(width * height)
    col, row = cells % width, cells // width
    blocked = np.zeros(cells.size, dtype=bool)
    blocked[list(obstacles)] = True
    out = np.empty((cells.size, 4), dtype=np.int64)
    for a, (dr, dc) in enumerate(ACTION_DELTAS):
        c2, r2 = col + dc, row + dr
        inside = (c2 >= 0) & (c2 < width) & (r2 >= 0) & (r2 < height)
        moved = np.where(inside, r2 * width + c2, cells)
        out[:, a] = np.where(blocked[moved], cells, moved)
    return out


def grid_agent(name: str, width: int, height: int, start: int, *, slip: float = 0.0,
               obstacles: Iterable[int] = ()) -> AgentMDP:
    moves = grid_moves(width, height, obstacles)
    n = moves.shape[0]
    chosen = np.eye(4)[None, :, :] * (1.0 - slip) + slip / 4  # (1, chosen action, effective move)
    rows = np.repeat(np.arange(n * 4), 4)
    succ = np.repeat(moves, 4, axis=0).reshape(n, 4, 4)  # [cell, chosen, effective]
    prob = np.broadcast_to(chosen, (n, 4, 4))
    return AgentMDP.from_entries(name, n, 4, rows, succ.ravel(), prob.ravel(), start=start, action_names=ACTIONS)


def grid_team(width: int, height: int, start: Iterable[int], sites: Mapping[str, Iterable[int]],
              capable: Mapping[str, Iterable[int]], *, slip: float = 0.0, obstacles: Iterable[int] = (),
              threshold: float = 0.5) -> Team:
    start, obstacles = [int(s) for s in start], tuple(obstacles)
    cells = np.arange(width * height)
    col, row = cells % width, cells // width
    names = tuple(sites)
    distance = np.empty((len(names), cells.size))
    for p, name in enumerate(names):
        site = np.asarray(list(sites[name]), dtype=np.int64)
        distance[p] = (np.abs(col[:, None] - site % width) + np.abs(row[:, None] - site // width)).min(axis=1)
    tables = []
    for i in range(len(start)):
        ok = np.array([i in tuple(capable[name]) for name in names], dtype=bool)
        tables.append(np.where(ok[:, None], threshold - distance, -np.inf))
    agents = tuple(grid_agent(f"A{i + 1}", width, height, s, slip=slip, obstacles=obstacles) for i, s in enumerate(start))
    return Team(agents, names, tuple(tables))


def grid_model(width, height, start, sites, capable, *, fsa, spec, horizon, slip=0.0, obstacles=()) -> TeamModel:
    from learners.model.grid import GridLayout

    team = grid_team(width, height, start, sites, capable, slip=slip, obstacles=obstacles)
    layout = GridLayout(width, height, {"o": tuple(obstacles)} if obstacles else {},
                        {k: tuple(v) for k, v in sites.items()}, slip)
    return TeamModel(team, horizon, fsa, spec, layout=layout)


class Constant:
    """Every agent always takes the same action."""

    def __init__(self, action):
        self.action = action

    def act(self, cells, q):
        return np.full_like(cells, self.action)


class Toward:
    """Each agent walks to its own goal: columns first, then rows."""

    def __init__(self, width, goals):
        self.width, self.goals = width, np.asarray(goals)

    def act(self, cells, q):
        c, r = cells % self.width, cells // self.width
        gc, gr = self.goals % self.width, self.goals // self.width
        return np.where(gc > c, RIGHT, np.where(gc < c, LEFT, np.where(gr > r, DOWN, UP))).astype(np.int64)


def dense(agent):
    """``(S, A, S)`` of one agent, for the obvious checks written out by hand."""
    out = np.zeros((agent.n_states, agent.n_actions, agent.n_states))
    for s in range(agent.n_states):
        for a in range(agent.n_actions):
            succ, prob = agent.distribution(s, a)
            out[s, a, succ] = prob
    return out
