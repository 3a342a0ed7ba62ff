"""Labels of discrete states: which propositions hold where, and with what robustness.

A labels table maps each proposition to the states (observation values) where it holds, or to a
full list of robustness values, one per state. Written in TOML (a ``[labels]`` table, the whole
file or a scenario's):

.. code-block:: toml

    [labels]
    goal = [15]                                  # robustness +1 on these states, -1 elsewhere
    hole = [5, 7, 11, 12]
    near = { values = [0.5, -0.5, ...] }         # one robustness value per state
    goal_a = { states = [15], agents = ["a"] }   # only agent a can make it hold

A proposition without ``agents`` can be served by every agent of a team (its robustness is the
max over them, paper Problem 5); elsewhere its robustness is ``-inf`` for the agents not listed.

Example:
    >>> labels = parse_labels({"goal": [3], "wall": {"values": [1.0, -2.0, -2.0, -2.0]}}, n_states=4)
    >>> labels.propositions, labels.values.tolist()
    (('goal', 'wall'), [[-1.0, -1.0, -1.0, 1.0], [1.0, -2.0, -2.0, -2.0]])
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learners.model.tomlcheck import Table, check_keys
from tlkit.errors import ScenarioError

__all__ = ["LabelTable", "parse_labels", "load_labels"]


@dataclass(frozen=True, slots=True)
class LabelTable:
    """Robustness of each proposition in each state of one state space.

    Attributes:
        propositions: the proposition names, in row order.
        values: ``(n_props, n_states)`` float64 robustness (holds iff > 0); finite.
        agents: per proposition, the agent names that can serve it, or None for every agent.
    """

    propositions: tuple[str, ...]
    values: np.ndarray = field(repr=False)
    agents: tuple[tuple[str, ...] | None, ...]

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float64, copy=True)
        if values.ndim != 2 or values.shape[0] != len(self.propositions) or len(self.agents) != values.shape[0]:
            raise ScenarioError(f"labels: {len(self.propositions)} propositions need a table of that many rows, "
                                f"found shape {values.shape}")
        if not np.isfinite(values).all():
            raise ScenarioError("labels: robustness values must be finite numbers")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @property
    def n_states(self) -> int:
        return int(self.values.shape[1])

    def for_agents(self, agent_names: Sequence[str]) -> tuple[np.ndarray, ...]:
        """Per agent the ``(n_props, n_states)`` table of a :class:`learners.model.team.Team`: ``-inf`` where not capable.

        Raises:
            ScenarioError: a proposition names an agent that is not in ``agent_names``.
        """
        names = tuple(agent_names)
        for p, allowed in zip(self.propositions, self.agents, strict=True):
            unknown = [a for a in (allowed or ()) if a not in names]
            if unknown:
                raise ScenarioError(f"labels.{p}.agents: {unknown[0]!r} names no agent (agents: {', '.join(names)})")
        out = []
        for name in names:
            mask = np.array([allowed is None or name in allowed for allowed in self.agents], dtype=bool)
            out.append(np.where(mask[:, None], self.values, -np.inf))
        return tuple(out)


def parse_labels(data: Mapping[str, Any], *, n_states: int, source: str = "labels") -> LabelTable:
    """Validate a ``[labels]`` table for a state space of ``n_states`` states.

    Raises:
        ScenarioError: naming the key at fault (``labels.hole[2]: 17 is not a state in [0, 16)``).
    """
    table = Table(data, source)
    if not data:
        raise ScenarioError(f"{source}: no proposition is labelled")
    names, rows, agents = [], [], []
    for name, entry in table.items():
        where = table.path(name)
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"{where}: a proposition name must be a non-empty string")
        allowed = None
        if isinstance(entry, Mapping):
            spec = Table(entry, where)
            check_keys(spec, ("states", "values", "agents"), required=())
            if ("states" in entry) == ("values" in entry):
                raise ScenarioError(f"{where}: give exactly one of 'states' or 'values'")
            row = (_states(spec.path("states"), entry["states"], n_states) if "states" in entry
                   else _values(spec.path("values"), entry["values"], n_states))
            if "agents" in entry:
                allowed = _agent_names(spec.path("agents"), entry["agents"])
        else:
            row = _states(where, entry, n_states)
        names.append(name)
        rows.append(row)
        agents.append(allowed)
    return LabelTable(tuple(names), np.array(rows), tuple(agents))


def load_labels(path: str | Path, *, n_states: int) -> LabelTable:
    """Read a labels TOML file (its ``[labels]`` table).

    Raises:
        ScenarioError: unreadable file, not TOML, no ``[labels]`` table, or a bad entry.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read the labels file ({error.strerror or error})") from error
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ScenarioError(f"{path}: not a TOML file ({error})") from error
    if "labels" not in data:
        raise ScenarioError(f"{path}: no [labels] table")
    check_keys(Table(data, ""), ("labels",), required=())
    return parse_labels(data["labels"], n_states=n_states, source=f"{path}: labels")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _states(where: str, value: Any, n_states: int) -> np.ndarray:
    items = [value] if _is_int(value) else value
    if not isinstance(items, list) or not items:
        raise ScenarioError(f"{where}: a state or a non-empty list of states is expected, found {value!r}")
    row = np.full(n_states, -1.0)
    for k, state in enumerate(items):
        if not _is_int(state):
            raise ScenarioError(f"{where}[{k}]: a state index (integer) is expected, found {state!r}")
        if not 0 <= state < n_states:
            raise ScenarioError(f"{where}[{k}]: {state} is not a state in [0, {n_states})")
        row[state] = 1.0
    return row


def _values(where: str, value: Any, n_states: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n_states:
        found = f"{len(value)} values" if isinstance(value, list) else repr(value)
        raise ScenarioError(f"{where}: one robustness value per state ({n_states}) is expected, found {found}")
    for k, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(f"{where}[{k}]: a finite number is expected, found {v!r}")
    return np.array(value, dtype=np.float64)


def _agent_names(where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ScenarioError(f"{where}: a non-empty list of agent names is expected, found {value!r}")
    return tuple(value)
