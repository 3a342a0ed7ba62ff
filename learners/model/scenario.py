"""Scenarios: the grid, the agents, the spec, the rewards and the learning settings, from TOML.

A scenario file is read with the standard library's :mod:`tomllib` and validated in full;
every :class:`~tlkit.errors.ScenarioError` names the key at fault. Cells are written
``[row, col]`` with row 0 at the top and stored as indices ``row * width + col``.

Instead of ``[grid]`` and ``[sites]``, a scenario may build its team from a Gymnasium
environment that exposes an explicit model (``env.unwrapped.P``, as ``toy_text`` does): an
``[env]`` table (``id``, optional ``args``), agents with a name, an optional start state and a
weight (each agent is one copy of the environment's MDP), and a ``[labels]`` table as in
:mod:`learners.model.labelling` (``goal_a = { states = [15], agents = ["a"] }``). Distances and metrics
are grid notions; there the robustness comes from the labels.

On a grid, ``[grid] threshold`` and ``metric`` say what a site proposition means (its robustness
``threshold - distance``, :class:`~learners.model.settings.SiteRobustness`); files written before
they moved there give them in ``[reward]``, which is still read with the same result.

A key a file leaves out takes a default, as its top-level ``defaults`` says: ``"tlkit"`` (when absent) the
settings chosen on random layouts (:data:`~learners.model.settings.TLKIT_REWARD`,
:data:`~learners.model.settings.TLKIT_LEARNING`: the level reward with a step cost, CRM, each learner's own
step and exploration, the semi learner's lambda-returns, the best greedy policy kept; on a grid without slip
:data:`~learners.model.settings.TLKIT_NEVER_SLIPS`' rising rate for the semi learner), ``"algorithm-1"`` the
dataclasses' own: the paper's Algorithm 1 and eq. 4.13 as written, with the dense reward. A key given always
wins. Files tlkit writes (:meth:`Scenario.to_dict`) give every setting and say ``"algorithm-1"``.

Built-in scenarios ship as TOML files in ``learners/scenarios`` (:func:`builtin_names`).

Example:
    >>> s = load_scenario("paper")
    >>> s.width, s.height, s.agent_names, s.spec
    (5, 5, ('A1', 'A2'), 'F a & F b & F c')
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import automata
from learners.model.settings import (
    DEFAULTS,
    Hyperparameters,
    RewardSettings,
    SiteRobustness,
    check_seed_count,
    parse_learning,
    parse_reward,
    parse_site_robustness,
)
from learners.model.sites import proposition_servers
from learners.model.tomlcheck import Table, check_keys, choice, flag, integer, number, text
from tlkit.errors import BudgetExceededError, InvalidAutomatonError, ParseError, ScenarioError
from tlkit.formula import Predicate, Prop, atoms
from tlkit.parser import parse

__all__ = ["Agent", "EnvSettings", "Scenario", "load_scenario", "parse_scenario", "parse_stored_scenario", "ScenarioDocument",
           "scenario_document", "builtin_names",
           "spec_propositions"]

_TOP_KEYS = ("name", "description", "defaults", "seeds", "grid", "sites", "env", "labels", "agents", "spec",
             "reward", "learning")


@dataclass(frozen=True, slots=True)
class Agent:
    """One agent of the team.

    Attributes:
        name: unique name (``A1``).
        start: start cell index (grid), or start state (env; None: the environment's initial state).
        capabilities: the sites it can serve (paper §V, ``T_i``), sorted (grid only; env
            scenarios say who serves what in their labels).
        weight: weight ``w_i`` of the global reward in its own reward (eq. 4.14), in (0, 1].
    """

    name: str
    start: int | None
    capabilities: tuple[str, ...]
    weight: float


@dataclass(frozen=True, slots=True)
class EnvSettings:
    """The Gymnasium environment an env scenario's team is read from (its ``[env]`` table).

    Attributes:
        id: the registered id (``FrozenLake-v1``).
        args: keyword arguments of ``gymnasium.make``.
    """

    id: str
    args: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True, slots=True)
class Scenario:
    """A validated multi-agent grid scenario (build one with :func:`load_scenario`).

    Attributes:
        name: short name (``paper``).
        description: free text.
        width, height: grid size in cells.
        obstacles: obstacle name -> its cell indices (a move into one stays put).
        sites: site name -> its cell indices (a site proposition holds on any of them).
        agents: the agents, in the order of the policy's agent axis.
        slip: probability that the chosen move is replaced by a uniformly random one of the 4.
        stay: whether grid agents have a fifth action, ``stay`` (``[grid] stay``, default false: the
            paper's four moves; :mod:`learners.model.grid`).
        spec: the task specification as formula text.
        spec_file: the FSA file the automaton is loaded from, or None to translate ``spec``.
        reward: the reward design (mode, step cost, shaping, ``rho_max``).
        learning: learning hyper-parameters (alpha, gamma, epsilon schedule, episodes, ...).
        seeds: the seeds of independent runs.
        learning_by_algo: per learner (``centralized``, ``semi``), the settings with its
            ``[learning.ALGO]`` overrides applied; :meth:`learning_for` picks one.
        source: where the scenario came from (a path, or ``builtin:NAME``).
        env: for a scenario built from an environment, its settings (then ``width``, ``height``,
            ``slip`` are 0 and ``obstacles``, ``sites`` empty); None for a grid scenario.
        labels: an env scenario's ``[labels]`` table, as written (:mod:`learners.model.labelling`).
        site_robustness: what a site proposition means on the grid (threshold, metric): the model's
            labels, which verify checks; the default in a scenario without a grid.
    """

    name: str
    description: str
    width: int
    height: int
    obstacles: Mapping[str, tuple[int, ...]]
    sites: Mapping[str, tuple[int, ...]]
    agents: tuple[Agent, ...]
    slip: float
    spec: str
    spec_file: str | None
    reward: RewardSettings
    learning: Hyperparameters
    seeds: tuple[int, ...]
    learning_by_algo: Mapping[str, Hyperparameters] = field(default_factory=lambda: MappingProxyType({}))
    source: str = "<dict>"
    stay: bool = False
    env: EnvSettings | None = None
    labels: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    site_robustness: SiteRobustness = SiteRobustness()

    @property
    def rho_max(self) -> float:
        """Robustness of ``true`` in a progress guard (:meth:`RewardSettings.true_robustness`)."""
        return self.reward.true_robustness(self.site_robustness)

    @property
    def horizon(self) -> int:
        """The step cap of an episode (Algorithm 1's ``n_s``)."""
        return self.learning.horizon

    @property
    def agent_names(self) -> tuple[str, ...]:
        return tuple(agent.name for agent in self.agents)

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def obstacle_cells(self) -> frozenset[int]:
        return frozenset(cell for cells in self.obstacles.values() for cell in cells)

    def learning_for(self, algo: str) -> Hyperparameters:
        """The learning settings of learner ``algo`` (its overrides over the shared ones)."""
        return self.learning_by_algo.get(algo, self.learning)

    def rowcol(self, cell: int) -> tuple[int, int]:
        """``(row, col)`` of a cell index."""
        return divmod(int(cell), self.width)

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with top-level fields or learning fields (``episodes=``, ``horizon=``...) replaced."""
        learning_fields = set(Hyperparameters.__dataclass_fields__)
        learning = {k: changes.pop(k) for k in list(changes) if k in learning_fields}
        if learning:
            changes["learning"] = replace(self.learning, **learning)
            changes["learning_by_algo"] = MappingProxyType(
                {algo: replace(hp, **learning) for algo, hp in self.learning_by_algo.items()})
        if "seeds" in changes:
            if not isinstance(changes["seeds"], tuple | list):  # a range(10**9): refused before it is listed
                _check_seed_count(len(changes["seeds"]), changes.get("learning", self.learning),
                                  changes.get("learning_by_algo", self.learning_by_algo))
            changes["seeds"] = tuple(int(s) for s in changes["seeds"])
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The scenario in the TOML file's structure (JSON-able); :func:`parse_scenario` reads it back.

        It gives every setting that differs from the dataclasses' defaults, so it says ``defaults =
        "algorithm-1"``: read back, a key it leaves out takes the value it had.
        """
        spec: dict[str, Any] = {"file": self.spec_file} if self.spec_file else {"formula": self.spec}
        if self.env is not None:
            agents = [{"name": a.name, "weight": a.weight, **({} if a.start is None else {"start": a.start})}
                      for a in self.agents]
            return {"name": self.name, "description": self.description, "defaults": "algorithm-1",
                    "seeds": list(self.seeds),
                    "env": {"id": self.env.id, "args": dict(self.env.args)}, "labels": _plain(self.labels),
                    "agents": agents, "spec": spec, "reward": self.reward.to_dict(),
                    "learning": self._learning_dict()}
        cell = self.rowcol

        def start_cell(a: Agent) -> list[int]:
            assert a.start is not None  # a grid agent always has a start cell
            return list(cell(a.start))

        return {
            "name": self.name, "description": self.description, "defaults": "algorithm-1", "seeds": list(self.seeds),
            "grid": {"width": self.width, "height": self.height, "slip": self.slip, **({"stay": True} if self.stay else {}),
                     "obstacles": {k: [list(cell(c)) for c in v] for k, v in self.obstacles.items()},
                     **self.site_robustness.to_dict()},
            "sites": {k: [list(cell(c)) for c in v] for k, v in self.sites.items()},
            "agents": [{"name": a.name, "start": start_cell(a), "capabilities": list(a.capabilities),
                        "weight": a.weight} for a in self.agents],
            "spec": spec, "reward": self.reward.to_dict(), "learning": self._learning_dict(),
        }

    def _learning_dict(self) -> dict[str, Any]:
        out = self.learning.to_dict()
        for algo, hp in self.learning_by_algo.items():
            override = hp.to_dict()
            del override["horizon"]
            out[algo] = override
        return out


def builtin_names() -> tuple[str, ...]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("learners") / "scenarios"
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def load_scenario(name_or_path: str | Path, changes: Iterable[tuple[str, Any]] = ()) -> Scenario:
    """Load a built-in scenario by name or a scenario TOML file by path, with ``changes`` (dotted key, value:
    :meth:`ScenarioDocument.changed`) applied to the file as written.

    Raises:
        ScenarioError: unknown name, unreadable file, bad TOML, a change into a key that is not a table, or a key
            with a wrong value.
    """
    document = scenario_document(name_or_path).changed(changes)
    return parse_scenario(document.data, source=document.source, base=document.base)


@dataclass(frozen=True, slots=True)
class ScenarioDocument:
    """A scenario file as written (its parsed TOML, before any default is filled in), where it came from and the
    folder a relative ``spec.file`` is resolved against: what a change to a key (``--set``, a sweep's grid) is
    applied to, so that it means what the same key written in the file means."""

    data: dict[str, Any]
    source: str
    base: Path | None

    def changed(self, changes: Iterable[tuple[str, Any]]) -> ScenarioDocument:
        """The document with each (dotted key, value) of ``changes`` set, in order, as if the file said so
        (``learning.semi.alpha``: ``alpha`` in its ``[learning.semi]`` table, created if absent); this one stays
        as it was. The parser then fills in every default and merges ``[learning]`` into each
        ``[learning.ALGO]``, as for the file with that key.

        Raises:
            ScenarioError: a key's prefix names a value that is not a table (``grid.width.cells``).

        Example:
            >>> doc = ScenarioDocument({"grid": {"width": 5}}, "x.toml", None)
            >>> doc.changed([("grid.width", 6), ("learning.semi.alpha", 0.2)]).data
            {'grid': {'width': 6}, 'learning': {'semi': {'alpha': 0.2}}}
            >>> doc.data
            {'grid': {'width': 5}}
        """
        data = copy.deepcopy(self.data)
        for key, value in changes:
            *path, last = key.split(".")
            node = data
            for depth, part in enumerate(path):
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    inside = ".".join(path[:depth + 1])
                    raise ScenarioError(f'"{key}": {inside} is not a table in the scenario, found {node!r}')
            node[last] = copy.deepcopy(value)
        return ScenarioDocument(data, self.source, self.base)


def scenario_document(name_or_path: str | Path) -> ScenarioDocument:
    """The document of a built-in scenario by name or of a scenario TOML file by path (:func:`load_scenario`).

    Raises:
        ScenarioError: unknown name, unreadable file, or bad TOML.
    """
    text_name = str(name_or_path)
    if text_name in builtin_names() and not Path(text_name).exists():
        resource = resources.files("learners") / "scenarios" / f"{text_name}.toml"
        return _document(resource.read_text(encoding="utf-8"), f"builtin:{text_name}", None)
    path = Path(name_or_path)
    if not path.is_file():
        known = ", ".join(builtin_names())
        raise ScenarioError(f"no scenario file {text_name!r} and no built-in scenario of that name (built-in: {known})")
    try:
        body = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read the scenario file: {error}") from error
    return _document(body, str(path), path.parent)


def _document(body: str, source: str, base: Path | None) -> ScenarioDocument:
    try:
        data = tomllib.loads(body)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: not valid TOML: {error}") from error
    return ScenarioDocument(data, source, base)


def parse_scenario(data: Mapping[str, Any], *, source: str = "<dict>", base: Path | None = None) -> Scenario:
    """Validate a scenario given as a mapping (the parsed TOML) and build it.

    Args:
        data: the TOML document as a mapping.
        source: where it came from, prefixed to error messages.
        base: folder that a relative ``spec.file`` is resolved against.

    Raises:
        ScenarioError: the message names the key at fault.
    """
    try:
        return _build(Table(data, ""), source, base)
    except ScenarioError as error:
        raise ScenarioError(f"{source}: {error}") from None


def parse_stored_scenario(data: Mapping[str, Any], *, source: str = "<dict>", base: Path | None = None) -> Scenario:
    """A scenario that tlkit wrote (:meth:`Scenario.to_dict`: a run's ``scenario.json``, ``policy.json``, a sweep
    cell's settings), read as :func:`parse_scenario` does. Those files give every setting that differs from
    the dataclasses' defaults; one written before the top-level ``defaults`` key existed does not say so, and is
    read with ``defaults = "algorithm-1"``, as it was meant.

    Raises:
        ScenarioError: as :func:`parse_scenario`.
    """
    if isinstance(data, Mapping) and "defaults" not in data:
        data = {**data, "defaults": "algorithm-1"}
    return parse_scenario(data, source=source, base=base)


def _build(top: Table, source: str, base: Path | None) -> Scenario:
    if "env" in top:
        return _build_env(top, source, base)
    check_keys(top, _TOP_KEYS, required=("name", "grid", "sites", "agents", "spec"))
    for key in ("labels",):
        if key in top:
            raise ScenarioError(f"{key}: a grid scenario labels its sites in [sites]; [labels] goes with [env]")
    grid = top.table("grid")
    check_keys(grid, ("width", "height", "slip", "stay", "obstacles", "threshold", "metric"),
               required=("width", "height"))
    width, height = integer(grid, "width", low=1), integer(grid, "height", low=1)
    slip = number(grid, "slip", default=0.0, low=0.0, high=1.0)
    stay = flag(grid, "stay")
    obstacles = _named_cells(grid.sub("obstacles"), width, height, {}) if "obstacles" in grid else {}
    blocked = {c: name for name, cells in obstacles.items() for c in cells}
    sites = _named_cells(top.table("sites"), width, height, blocked)
    if not sites:
        raise ScenarioError("sites: at least one site is needed")
    agents = _agents(top, width, height, blocked, sites)
    spec, spec_file = _spec(top.table("spec"), base)
    reward_table = top.sub("reward") if "reward" in top else Table({}, "reward")
    defaults = choice(top, "defaults", DEFAULTS, default="tlkit")
    reward = parse_reward(reward_table, defaults)
    site_robustness = parse_site_robustness(grid, reward_table)
    learning, by_algo = parse_learning(top.sub("learning") if "learning" in top else Table({}, "learning"), defaults,
                                       never_slips=slip == 0)
    scenario = Scenario(
        name=text(top, "name"), description=text(top, "description", default=""), width=width, height=height,
        obstacles=MappingProxyType(obstacles), sites=MappingProxyType(sites), agents=agents, slip=slip,
        spec=spec, spec_file=spec_file, reward=reward, learning=learning, seeds=_seeds(top, learning, by_algo),
        learning_by_algo=MappingProxyType(by_algo), source=source, site_robustness=site_robustness, stay=stay,
    )
    _check_spec_servable(scenario)
    return scenario


def _build_env(top: Table, source: str, base: Path | None) -> Scenario:
    check_keys(top, _TOP_KEYS, required=("name", "env", "labels", "agents", "spec"))
    for key in ("grid", "sites"):
        if key in top:
            raise ScenarioError(f"{key}: a scenario built from [env] has no [{key}] (its states and labels come "
                                "from the environment and [labels])")
    table = top.table("env")
    check_keys(table, ("id", "args"), required=("id",))
    args = table.table("args").data if "args" in table else {}
    env = EnvSettings(text(table, "id"), MappingProxyType(dict(args)))
    agents: list[Agent] = []
    for entry in top.array_of_tables("agents"):
        check_keys(entry, ("name", "start", "weight"), required=("name",))
        name = text(entry, "name")
        _check_name(entry.path("name"), name)
        if name in {a.name for a in agents}:
            raise ScenarioError(f"{entry.path('name')}: agent name {name!r} is used twice")
        start = integer(entry, "start", low=0) if "start" in entry else None
        agents.append(Agent(name, start, (), number(entry, "weight", default=1.0, low=0.0, high=1.0, low_open=True)))
    if not agents:
        raise ScenarioError("agents: at least one agent is needed")
    spec, spec_file = _spec(top.table("spec"), base)
    reward_table = top.sub("reward") if "reward" in top else Table({}, "reward")
    defaults = choice(top, "defaults", DEFAULTS, default="tlkit")
    reward = parse_reward(reward_table, defaults)
    legacy = parse_site_robustness(Table({}, "grid"), reward_table)  # without a grid, threshold only sets rho_max
    if "threshold" in reward_table and reward.rho_max is None:
        reward = replace(reward, rho_max=legacy.threshold)
    # the environment's moves are read only when its team is built, so tlkit's defaults take them as slipping
    learning, by_algo = parse_learning(top.sub("learning") if "learning" in top else Table({}, "learning"), defaults,
                                       never_slips=False)
    scenario = Scenario(
        name=text(top, "name"), description=text(top, "description", default=""), width=0, height=0,
        obstacles=MappingProxyType({}), sites=MappingProxyType({}), agents=tuple(agents), slip=0.0, spec=spec,
        spec_file=spec_file, reward=reward, learning=learning, seeds=_seeds(top, learning, by_algo),
        learning_by_algo=MappingProxyType(by_algo), source=source, env=env,
        labels=MappingProxyType(dict(top.table("labels").data)))
    from learners.model.game import env_team

    team = env_team(scenario)  # reads the environment once: labels, starts and the model checked here
    missing = [p for p in spec_propositions(scenario) if p not in team.propositions]
    if missing:
        raise ScenarioError(f"spec: proposition {missing[0]!r} is not labelled (labels: {', '.join(team.propositions)})")
    return scenario


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _cell(table: Table, key: str, value: Any, width: int, height: int) -> int:
    where = table.path(key)
    if not (isinstance(value, list) and len(value) == 2 and all(_is_int(v) for v in value)):
        raise ScenarioError(f"{where}: a cell is [row, col] with two integers, found {value!r}")
    row, col = value
    if not (0 <= row < height and 0 <= col < width):
        raise ScenarioError(f"{where}: [{row}, {col}] is outside the {width}x{height} grid (rows 0..{height - 1}, "
                            f"cols 0..{width - 1})")
    return row * width + col


def _named_cells(table: Table, width: int, height: int, blocked: Mapping[int, str]) -> dict[str, tuple[int, ...]]:
    """``name = [row, col]`` or ``name = [[row, col], ...]`` entries of a table."""
    out: dict[str, tuple[int, ...]] = {}
    for name, value in table.items():
        _check_name(table.path(name), name)
        cells_given = value if isinstance(value, list) and value and isinstance(value[0], list) else [value]
        cells = tuple(dict.fromkeys(_cell(table, name, v, width, height) for v in cells_given))
        for c in cells:
            if c in blocked:
                raise ScenarioError(f"{table.path(name)}: [{c // width}, {c % width}] is on obstacle {blocked[c]}")
        out[name] = cells
    return out


def _check_name(where: str, name: str) -> None:
    if not name or not (name[0].isalpha() or name[0] == "_") or not all(ch.isalnum() or ch == "_" for ch in name):
        raise ScenarioError(f"{where}: a name is letters, digits and '_' starting with a letter, found {name!r}")


def _agents(top: Table, width: int, height: int, blocked: Mapping[int, str],
            sites: Mapping[str, tuple[int, ...]]) -> tuple[Agent, ...]:
    entries = top.array_of_tables("agents")
    if not entries:
        raise ScenarioError("agents: at least one agent is needed")
    agents: list[Agent] = []
    for entry in entries:
        check_keys(entry, ("name", "start", "capabilities", "weight"), required=("name", "start", "capabilities"))
        name = text(entry, "name")
        _check_name(entry.path("name"), name)
        if name in {a.name for a in agents}:
            raise ScenarioError(f"{entry.path('name')}: agent name {name!r} is used twice")
        start = _cell(entry, "start", entry["start"], width, height)
        if start in blocked:
            raise ScenarioError(f"{entry.path('start')}: [{start // width}, {start % width}] is on obstacle "
                                f"{blocked[start]}")
        agents.append(Agent(name, start, _capabilities(entry, sites),
                            number(entry, "weight", default=1.0, low=0.0, high=1.0, low_open=True)))
    return tuple(agents)


def _capabilities(entry: Table, sites: Mapping[str, tuple[int, ...]]) -> tuple[str, ...]:
    value = entry["capabilities"]
    where = entry.path("capabilities")
    if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
        raise ScenarioError(f"{where}: a list of site names is expected, found {value!r}")
    for site in value:
        if site not in sites:
            raise ScenarioError(f"{where}: {site!r} names no site (sites: {', '.join(sites)})")
    return tuple(sorted(set(value)))


def _spec(table: Table, base: Path | None) -> tuple[str, str | None]:
    check_keys(table, ("formula", "file"), required=())
    if ("formula" in table) == ("file" in table):
        raise ScenarioError("spec: give exactly one of spec.formula (formula text) and spec.file (an FSA file)")
    if "formula" in table:
        return text(table, "formula"), None
    path = Path(text(table, "file"))
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise ScenarioError(f"spec.file: no FSA file at {str(path)!r}")

    try:
        fsa = automata.load(path)
    except (InvalidAutomatonError, OSError, ValueError) as error:
        raise ScenarioError(f"spec.file: {path}: {error}") from error
    return (fsa.formula or ""), str(path.resolve())


def _seeds(top: Table, learning: Hyperparameters, by_algo: Mapping[str, Hyperparameters]) -> tuple[int, ...]:
    if "seeds" not in top:
        return (0,)
    value = top["seeds"]
    if _is_int(value):
        if value < 1:
            raise ScenarioError(f"seeds: a count must be >= 1, found {value}")
        _check_seed_count(value, learning, by_algo, episodes=1, steps=False)  # --seeds, --episodes may lower them
        return tuple(range(value))
    if isinstance(value, list) and value and all(_is_int(v) and v >= 0 for v in value):
        if len(set(value)) != len(value):
            raise ScenarioError(f"seeds: each seed must appear once, found {value!r}")
        return tuple(value)
    raise ScenarioError(f"seeds: a count or a non-empty list of non-negative integers is expected, found {value!r}")


def _check_seed_count(count: int, learning: Hyperparameters, by_algo: Mapping[str, Hyperparameters],
                      episodes: int | None = None, steps: bool = True) -> None:
    """Refuse a count of seeds that no learner's settings could train over ``episodes`` (default: theirs),
    before the seeds are listed (:func:`~learners.model.settings.check_seed_count`)."""
    first = None
    for settings in (learning, *by_algo.values()):
        try:
            check_seed_count(count, settings, episodes, steps=steps)
            return
        except BudgetExceededError as error:
            first = first or error
    raise ScenarioError(f"seeds: {first}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_spec_servable(scenario: Scenario) -> None:
    """Every proposition of the spec names a site some agent can serve (or ``site.agent``)."""
    names = spec_propositions(scenario)
    for name in names:
        proposition_servers(scenario, name)


def spec_propositions(scenario: Scenario) -> tuple[str, ...]:
    """The propositions of a scenario's spec, in order of first appearance (or its FSA file's).

    Raises:
        ScenarioError: the formula does not parse, or uses predicates over signals.
    """
    if scenario.spec_file is not None:
        return automata.load(scenario.spec_file).proposition_names

    try:
        formula = parse(scenario.spec)
    except ParseError as error:
        raise ScenarioError(f"spec.formula: {error.reason} at column {error.column}") from error
    names = []
    for atom in atoms(formula):
        if isinstance(atom, Predicate):
            what = "labelled propositions" if scenario.env is not None else \
                "site propositions (a site name, or SITE.AGENT)"
            raise ScenarioError(f"spec.formula: predicates over signals are not supported in a scenario; use {what}")
        if isinstance(atom, Prop):
            names.append(atom.name)
    return tuple(names)
