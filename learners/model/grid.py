"""The Markov game of the paper's §V as a maker of a :class:`~learners.model.team.Team`: agents on a grid.

Every agent has the same four actions, ``0 up, 1 down, 2 left, 3 right`` (row 0 is the top
row). A move that would leave the grid or enter an obstacle keeps the agent where it is. With
``[grid] stay = true`` there is a fifth action, ``4 stay``, which keeps the agent where it is
anywhere (off by default: the paper's game has the four moves, so an agent can wait only by
bumping into a wall or an obstacle).
Agents do not collide: any number may share a cell (the paper's Fig. 3 trajectories cross,
and the table sizes it states count every joint position, shared cells included).

Slip: with probability ``1 - slip`` the chosen move happens; otherwise one of the four moves,
chosen uniformly (the chosen one included), happens instead (one of the five actions with ``stay``). So the chosen move happens with
probability ``1 - slip + slip / 4`` and each other move with ``slip / 4`` (moves that end in
the same cell add up). The team stores these distributions sparsely (at most four successors
per cell and action) and samples them by its rule (:mod:`learners.model.team`): one uniform per
agent and step, the first successor, in increasing cell order, whose cumulative probability
exceeds it. The nominal move of a cell and action (greedy evaluations, the optimal makespan)
is the chosen move without slip.

Labels (paper Problem 5): a site proposition has robustness ``c - distance(cell, site)`` for
the agents capable of it and ``-inf`` for the others, with the threshold ``c`` in (0, 1], so it
holds exactly when a capable agent stands on the site.

Example:
    >>> from learners.model.scenario import load_scenario
    >>> game = GridGame(load_scenario("paper"))
    >>> game.team.state_shape, game.team.action_shape, game.team.propositions, game.layout.width
    ((25, 25), (4, 4), ('a', 'b', 'c'), 5)
    >>> game.team.agents[0].distribution(20, 0)  # A1 at (4, 0) moving up
    (array([15]), array([1.]))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import automata
from learners.model.scenario import Scenario, spec_propositions
from learners.model.sites import proposition_servers
from learners.model.team import AgentMDP, Team, transition_bytes
from tlkit.errors import BudgetExceededError, ScenarioError, ShapeError, TlkitError
from tlkit.units import format_bytes

__all__ = ["GridGame", "GridLayout", "grid_team", "grid_moves", "grid_model_bytes", "check_model_budget", "distances",
           "ACTIONS", "ACTION_DELTAS", "STAY_ACTIONS", "grid_actions"]

#: Action names, by action index.
ACTIONS = ("up", "down", "left", "right")
#: ``(d_row, d_col)`` of each action.
ACTION_DELTAS = ((-1, 0), (1, 0), (0, -1), (0, 1))
#: The action names with ``[grid] stay = true`` (the stay action last, so the four moves keep their indices).
STAY_ACTIONS = ACTIONS + ("stay",)


@dataclass(frozen=True, slots=True)
class GridLayout:
    """Where a grid team lives (``team.layout``), for figures and reports; not part of the dynamics.

    Attributes:
        width, height: grid size; cell = ``row * width + col``, row 0 at the top.
        obstacles, sites: name -> cell indices.
        slip: the slip probability of the moves.
    """

    width: int
    height: int
    obstacles: Mapping[str, tuple[int, ...]]
    sites: Mapping[str, tuple[int, ...]]
    slip: float = 0.0

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    def rowcol(self, cell: int) -> tuple[int, int]:
        """``(row, col)`` of a cell index."""
        return divmod(int(cell), self.width)


def grid_actions(stay: bool) -> tuple[str, ...]:
    """The action names of a grid agent: the four moves, and ``stay`` last when the grid has it."""
    return STAY_ACTIONS if stay else ACTIONS


def grid_moves(width: int, height: int, obstacles: Sequence[int] = (), *, stay: bool = False) -> np.ndarray:
    """``(width * height, 4)`` int64 (5 with ``stay``): the cell each action leads to without slip."""
    n_cells = width * height
    rows, cols = np.divmod(np.arange(n_cells), width)
    out = np.empty((n_cells, len(grid_actions(stay))), dtype=np.int64)
    if stay:
        out[:, len(ACTIONS)] = np.arange(n_cells)
    blocked = np.zeros(n_cells, dtype=bool)
    blocked[list(obstacles)] = True
    for a, (dr, dc) in enumerate(ACTION_DELTAS):
        r, c = rows + dr, cols + dc
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        target = np.where(inside, r * width + c, 0)
        out[:, a] = np.where(inside & ~blocked[target], target, np.arange(n_cells))
    return out


def grid_model_bytes(scenario: Scenario, n_props: int) -> int:
    """Bytes a scenario's grid team takes at most while it is built and used (checked before building).

    Per agent, the transitions (at most four successors per cell and action with slip, one
    without) and the robustness table; beside them the deterministic moves, the construction's
    temporary entries (about five int64/float64 arrays per transition, once) and the copy the
    compiled kernels read (:meth:`Team.flat`).
    """
    cells = scenario.width * scenario.height
    n_actions = len(grid_actions(scenario.stay))
    rows = cells * n_actions
    nnz = rows * (n_actions if scenario.slip > 0 else 1)
    agent = transition_bytes(rows, nnz) + 8 * n_props * cells
    return 2 * scenario.n_agents * agent + 8 * rows + 40 * nnz


def check_model_budget(need: int, budget: int, what: str) -> None:
    """Raise :class:`BudgetExceededError` if building ``what`` (``need`` bytes) exceeds ``budget``."""
    if need > budget:
        raise BudgetExceededError(
            f"{what} needs about {need:,} bytes ({format_bytes(need)}), over the memory budget of {budget:,} bytes "
            f"({format_bytes(budget)}); nothing was allocated; raise the budget (--memory-budget, "
            "learning.memory_budget) or use a smaller grid")


def grid_team(scenario: Scenario, propositions: Sequence[str] | None = None, *,
              memory_budget: int | None = None) -> Team:
    """The team of a grid scenario: one sparse MDP per agent and the site robustness tables.

    Args:
        scenario: a grid scenario.
        propositions: the propositions to label (default: the spec's), in this order.
        memory_budget: bytes the model may take (default: the scenario's ``learning.memory_budget``);
            checked before anything grid-sized is allocated.

    Raises:
        BudgetExceededError: the model would exceed the budget.
        ScenarioError: a proposition no site provides, or a scenario without a grid.
    """
    if scenario.env is not None:
        raise ScenarioError(f"{scenario.source}: the scenario builds its team from {scenario.env.id}, not a grid")
    names = tuple(spec_propositions(scenario) if propositions is None else propositions)
    budget = scenario.learning.memory_budget if memory_budget is None else int(memory_budget)
    check_model_budget(grid_model_bytes(scenario, len(names)), budget,
                       f"the {scenario.width}x{scenario.height} grid model of {scenario.n_agents} agent{'s' * (scenario.n_agents != 1)}")
    moves = grid_moves(scenario.width, scenario.height, sorted(scenario.obstacle_cells), stay=scenario.stay)
    start = scenario.agents[0].start
    assert start is not None  # a grid agent always has a start cell
    base = _grid_agent(scenario.agents[0].name, moves, scenario.slip, start, grid_actions(scenario.stay))
    agents = (base,) + tuple(base.renamed(a.name, start=a.start) for a in scenario.agents[1:])
    layout = GridLayout(scenario.width, scenario.height, scenario.obstacles, scenario.sites, scenario.slip)
    return Team(agents, names, _robustness(scenario, names, moves), layout)


def _grid_agent(name: str, moves: np.ndarray, slip: float, start: int, names: tuple[str, ...]) -> AgentMDP:
    if slip == 0:
        return AgentMDP.deterministic(name, moves, start=start, action_names=names)
    n_cells, n_actions = moves.shape
    rows = np.arange(n_cells * n_actions, dtype=np.int64)
    chosen = rows % n_actions
    effective = np.arange(n_actions)[None, :]  # every row: the four effective moves
    prob = np.where(effective == chosen[:, None], 1.0 - slip + slip / n_actions, slip / n_actions)
    succ = moves[(rows // n_actions)[:, None], effective]
    return AgentMDP.from_entries(name, n_cells, n_actions, np.repeat(rows, n_actions), succ.ravel(), prob.ravel(),
                                 start=start, action_names=names, nominal=moves)


def _robustness(scenario: Scenario, names: Sequence[str], moves: np.ndarray) -> tuple[np.ndarray, ...]:
    cells = scenario.width * scenario.height
    tables = [np.full((len(names), cells), -np.inf) for _ in scenario.agents]
    for p, name in enumerate(names):  # once per proposition, at construction
        server = proposition_servers(scenario, name)
        sites = scenario.site_robustness
        robust = sites.threshold - distances(scenario.width, moves, server.cells, sites.metric)
        for i in server.agents:
            tables[i][p] = robust
    return tuple(tables)


def distances(width: int, moves: np.ndarray, targets: Sequence[int], metric: str) -> np.ndarray:
    """``(n_cells,)`` float distance from every cell to the nearest of ``targets``.

    ``geodesic`` is the number of moves around obstacles (``n_cells`` where unreachable).
    """
    n_cells = moves.shape[0]
    if metric == "geodesic":
        return _geodesic(moves, targets)
    rows, cols = np.divmod(np.arange(n_cells), width)
    out = np.full(n_cells, np.inf)
    for t in targets:  # one pass per site cell: memory stays (n_cells,)
        dr, dc = np.abs(rows - t // width).astype(np.float64), np.abs(cols - t % width).astype(np.float64)
        if metric == "manhattan":
            d = dr + dc
        elif metric == "euclidean":
            d = np.hypot(dr, dc)
        elif metric == "chebyshev":
            d = np.maximum(dr, dc)
        else:
            raise ScenarioError(f"grid.metric: unknown metric {metric!r}")
        np.minimum(out, d, out=out)
    return out


def _geodesic(moves: np.ndarray, targets: Sequence[int]) -> np.ndarray:
    n_cells = moves.shape[0]
    dist = np.full(n_cells, float(n_cells))
    dist[list(targets)] = 0.0
    frontier = np.unique(np.asarray(targets, dtype=np.int64))
    depth = 0
    while frontier.size:  # breadth-first, one array step per distance (moves are symmetric off obstacles)
        depth += 1
        reached = moves[frontier].ravel()
        reached = np.unique(reached[dist[reached] > depth])
        dist[reached] = depth
        frontier = reached
    return dist


@dataclass(frozen=True, slots=True)
class GridGame:
    """A grid scenario's team and automaton (random only through a given generator).

    Args:
        scenario: the scenario.
        fsa: the automaton of the spec; by default translated from ``scenario.spec`` with
            :func:`automata.translate`, or loaded from ``scenario.spec_file``.
        memory_budget: bytes the model may take (default: the scenario's); checked before building.

    Attributes:
        team: the :class:`~learners.model.team.Team` (agents, transitions, robustness; ``team.layout``
            the :class:`GridLayout`).
        width, height, n_cells, n_agents, n_actions: sizes (cell = row * width + col; 5 actions with ``stay``).
        start: ``(n_agents,)`` start cells.
        obstacles: obstacle cells, sorted.
        slip: slip probability.
        moves: ``(n_cells, n_actions)`` next cell of each action without slip (a grid fact).
        fsa: the automaton.
    """

    scenario: Scenario
    fsa: Any = None
    memory_budget: int | None = field(default=None, repr=False)
    team: Team = field(init=False, repr=False)
    width: int = field(init=False)
    height: int = field(init=False)
    n_cells: int = field(init=False)
    n_agents: int = field(init=False)
    n_actions: int = field(init=False, default=len(ACTIONS))
    start: np.ndarray = field(init=False, repr=False)
    obstacles: tuple[int, ...] = field(init=False)
    slip: float = field(init=False)

    def __post_init__(self) -> None:
        s = self.scenario
        put = object.__setattr__
        fsa = self.fsa if self.fsa is not None else _automaton(s)
        names = getattr(fsa, "proposition_names", None)
        put(self, "team", grid_team(s, names, memory_budget=self.memory_budget))
        put(self, "fsa", fsa)
        put(self, "width", s.width)
        put(self, "height", s.height)
        put(self, "n_cells", s.width * s.height)
        put(self, "n_agents", s.n_agents)
        put(self, "n_actions", len(grid_actions(s.stay)))
        put(self, "slip", s.slip)
        put(self, "obstacles", tuple(sorted(s.obstacle_cells)))
        put(self, "start", self.team.start)

    @property
    def layout(self) -> GridLayout:
        return self.team.layout

    @property
    def moves(self) -> np.ndarray:
        """``(n_cells, n_actions)`` the cell each action leads to without slip (the team's nominal moves)."""
        nominal = self.team.agents[0].nominal
        assert nominal is not None  # filled in on construction
        return nominal

    @property
    def transition(self) -> np.ndarray:
        """``(n_cells, 4, n_cells)`` dense ``P(next | cell, action)``, built on request from the sparse model.

        Not stored and quadratic in the cells: for small grids only (refused past 10^8 entries).
        """
        agent = self.team.agents[0]
        if agent.n_states ** 2 * agent.n_actions > 10**8:
            raise BudgetExceededError(f"a dense transition of the {self.width}x{self.height} grid would have "
                                      f"{agent.n_states ** 2 * agent.n_actions:,} entries; read game.team instead")
        return agent.dense()

    def step(self, cells: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Move every agent of a batch of joint states one step (the team's sampling rule).

        Args:
            cells: ``(B, n_agents)`` int cells.
            actions: ``(B, n_agents)`` int actions in ``[0, 4)``.
            rng: the only source of randomness (one uniform per agent and step, ``rng.random((B, n))``).

        Returns:
            ``(B, n_agents)`` int64 next cells.

        Raises:
            ShapeError: ``cells`` and ``actions`` are not both ``(B, n_agents)``.
            ValueError: a cell or an action is out of range.
        """
        cells = self.check_cells(cells)
        if np.shape(actions) != cells.shape:
            raise ShapeError(f"actions must have the shape of cells {cells.shape}, found {np.shape(actions)}")
        return self.team.sample(cells, actions, rng)

    def check_cells(self, cells: np.ndarray) -> np.ndarray:
        """``cells`` as int64 ``(B, n_agents)``, or a :class:`ShapeError` naming both shapes."""
        array = np.asarray(cells)
        if array.ndim != 2 or array.shape[1] != self.n_agents:
            raise ShapeError(f"cells must have shape (B, {self.n_agents}), found {array.shape}")
        return self.team.check_states(array)

    def distances(self, targets: tuple[int, ...], metric: str) -> np.ndarray:
        """``(n_cells,)`` float distance from every cell to the nearest of ``targets``.

        ``geodesic`` is the number of moves around obstacles (``n_cells`` where unreachable).
        """
        return distances(self.width, self.moves, targets, metric)


def _automaton(scenario: Scenario) -> Any:
    if scenario.spec_file is not None:
        return automata.load(scenario.spec_file)
    try:
        return automata.translate(scenario.spec)
    except TlkitError as error:
        raise ScenarioError(f"spec.formula: {str(error).splitlines()[0]}") from error

