"""The user's environment as verify sees it: how to make it, step it and label what it shows.

Environments are named on the command line as

* ``gymnasium:ID`` — ``gymnasium.make(ID, **args)`` (``gymnasium:FrozenLake-v1``);
* ``pettingzoo:MODULE`` or ``pettingzoo:MODULE:FUNCTION`` — ``MODULE.FUNCTION(**args)``, the
  function defaulting to ``parallel_env`` (``pettingzoo:mpe2.simple_spread_v4``);
* ``MODULE:ATTRIBUTE`` — the user's own: a function or class called with the arguments, or an
  environment object (used as it is; only one copy then runs).

``--env-arg key=value`` values are TOML literals (``true``, ``8``, ``0.5``, ``"8x8"``, ``[1, 2]``);
a bare word that is no literal (``8x8``) stays a string.

Both APIs are stepped through one small adapter (:class:`Stepper`): observations and infos as
dicts keyed by agent (a Gymnasium env's only agent is ``"agent"``), one ``terminated`` and one
``truncated`` flag for the whole episode. A PettingZoo episode ends when the environment has no
agents left; it *terminated* when no agent was truncated.

A labelling turns one step into the robustness of each of the automaton's propositions:

* a labels table (:mod:`learners.model.labelling`) for discrete observations: the proposition's value
  at the agent's observation, the max over the agents that can serve it (paper Problem 5);
* a function ``labelling(observation, info) -> {signal: value}`` (Gymnasium) or
  ``labelling(observations, infos) -> {signal: value}`` over the dicts keyed by agent
  (PettingZoo); the spec's atoms (``goal``, ``d1 < 0.1``) are evaluated on those signals with
  :func:`tlkit.robustness`.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learners.model.labelling import LabelTable, load_labels, parse_labels
from learners.model.team import proposition_robustness
from tlkit.errors import EnvError, ImportTargetError, LabellingError, SpaceError
from tlkit.formula import Prop
from tlkit.formula import signals as signals_of
from tlkit.objects import describe_error, load_object
from tlkit.semantics import robustness
from tlkit.trace import short_repr, signal_number
from verify.env.policies import discrete_size
from verify.spec import proposition_atoms

__all__ = ["EnvSource", "Stepper", "Labelling", "TableLabelling", "FunctionLabelling", "parse_env_arg",
           "env_source", "stepper", "labelling_of"]


def parse_env_arg(text: str) -> tuple[str, Any]:
    """``"map_name=8x8"`` -> ``("map_name", "8x8")``; ``"is_slippery=true"`` -> ``("is_slippery", True)``.

    Raises:
        EnvError: no ``=``, an empty key, or a Python spelling (``True``, ``None``) of a TOML literal.
    """
    key, sep, raw = str(text).partition("=")
    key = key.strip()
    if not sep or not key.isidentifier():
        raise EnvError(f"--env-arg takes key=value with a Python identifier as key, found {text!r}")
    raw = raw.strip()
    if raw in ("True", "False", "None"):
        raise EnvError(f"--env-arg {key}={raw}: values are TOML literals; write {raw.lower() if raw != 'None' else 'nothing'}"
                       f"{'' if raw != 'None' else ' (leave the argument out)'}")
    try:
        return key, tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return key, json.loads(raw)
    except ValueError:
        return key, raw


@dataclass(frozen=True, slots=True, eq=False)
class EnvSource:
    """How to make the environment (again, for each parallel copy).

    Attributes:
        name: as given (``gymnasium:FrozenLake-v1``).
        kind: ``gymnasium`` or ``pettingzoo``.
        make: makes a fresh copy; None when only ``instance`` exists.
        instance: the first copy.
        args: the keyword arguments it was made with.
    """

    name: str
    kind: str
    make: Callable[[], Any] | None
    instance: Any = field(repr=False)
    args: Mapping[str, Any] = field(default_factory=dict)


def _kind(env: Any, name: str) -> str:
    import gymnasium

    if isinstance(env, gymnasium.Env):
        return "gymnasium"
    if hasattr(env, "possible_agents") and callable(getattr(env, "observation_space", None)):
        return "pettingzoo"
    raise EnvError(f"{name} made a {type(env).__name__}, which is neither a Gymnasium Env nor a PettingZoo ParallelEnv")


def _call(maker: Callable[..., Any], args: Mapping[str, Any], name: str) -> Any:
    try:
        return maker(**args)
    except TypeError as error:
        raise EnvError(f"{name} refuses the arguments {dict(args)}: {error}") from None
    except Exception as error:  # the environment's own complaint, in one line
        raise EnvError(f"making {name} failed: {describe_error(error)}") from None


def _gymnasium(env_id: str, args: Mapping[str, Any], name: str) -> Callable[[], Any]:
    import gymnasium

    def make() -> Any:
        try:
            return gymnasium.make(env_id, **args)
        except gymnasium.error.Error as error:
            raise EnvError(f"{name}: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None
        except TypeError as error:
            raise EnvError(f"{name} refuses the arguments {dict(args)}: {error}") from None

    return make


def env_source(target: str, args: Mapping[str, Any] | None = None) -> EnvSource:
    """Resolve an environment name (see the module docstring) and make its first copy.

    Raises:
        EnvError: an unknown id, refused arguments, or something that is not an environment.
        ImportTargetError: a module or attribute that does not import.
    """
    args = dict(args or {})
    prefix, sep, rest = str(target).partition(":")
    if sep and prefix == "gymnasium":
        if not rest:
            raise EnvError("gymnasium: needs an environment id, e.g. gymnasium:FrozenLake-v1")
        make = _gymnasium(rest, args, target)
    elif sep and prefix == "pettingzoo":
        module, _, function = rest.partition(":")
        if not module:
            raise EnvError("pettingzoo: needs a module, e.g. pettingzoo:mpe2.simple_spread_v4")
        maker = load_object(f"{module}:{function or 'parallel_env'}")
        make = lambda: _call(maker, args, target)  # noqa: E731
    elif sep:
        try:
            value = load_object(target)
        except ImportTargetError as error:
            raise ImportTargetError(f"--env: {error} (or write gymnasium:ID / pettingzoo:MODULE)") from None
        if callable(value) and not hasattr(value, "step"):
            make = lambda: _call(value, args, target)  # noqa: E731
        else:
            if args:
                raise EnvError(f"{target} is an environment object; --env-arg needs a function or class to call")
            return EnvSource(target, _kind(value, target), None, value, args)
    else:
        raise EnvError(f"--env takes gymnasium:ID, pettingzoo:MODULE[:FUNCTION] or MODULE:ATTRIBUTE, found {target!r}")
    first = make()
    return EnvSource(target, _kind(first, target), make, first, args)


class Stepper:
    """One environment copy behind the common interface (dicts keyed by agent)."""

    def __init__(self, env: Any, kind: str) -> None:
        self.env, self.kind = env, kind
        if kind == "gymnasium":
            self.agents: tuple[str, ...] = ("agent",)
            self.observation_spaces = {"agent": env.observation_space}
            self.action_spaces = {"agent": env.action_space}
        else:
            self.agents = tuple(env.possible_agents)
            self.observation_spaces = {a: env.observation_space(a) for a in self.agents}
            self.action_spaces = {a: env.action_space(a) for a in self.agents}
        self.live: tuple[str, ...] = ()
        self._truncated = False

    def reset(self, seed: int) -> tuple[dict, dict]:
        if self.kind == "gymnasium":
            observation, info = self.env.reset(seed=int(seed))
            self.live = self.agents
            return {"agent": observation}, {"agent": info}
        observations, infos = self.env.reset(seed=int(seed))
        self.live, self._truncated = tuple(self.env.agents), False
        return dict(observations), dict(infos or {})

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, bool, bool]:
        """``(observations, infos, terminated, truncated)`` of the whole episode after one joint move."""
        if self.kind == "gymnasium":
            observation, _reward, terminated, truncated, info = self.env.step(actions["agent"])
            return {"agent": observation}, {"agent": info}, bool(terminated), bool(truncated) and not terminated
        observations, _rewards, terminations, truncations, infos = self.env.step(dict(actions))
        self._truncated = self._truncated or any(bool(v) for v in truncations.values())
        self.live = tuple(self.env.agents)
        over = not self.live
        return dict(observations), dict(infos or {}), over and not self._truncated, over and self._truncated


def stepper(source: EnvSource, copy: int) -> Stepper:
    """Copy number ``copy`` of the environment (0 is the one already made)."""
    if copy == 0:
        return Stepper(source.instance, source.kind)
    if source.make is None:
        raise EnvError(f"{source.name} is one environment object; only one copy can run")
    return Stepper(source.make(), source.kind)


class Labelling:
    """Robustness ``(B, n_props)`` of the automaton's propositions at one step of ``B`` episodes."""

    names: tuple[str, ...]

    def robustness(self, observations: Sequence[Mapping[str, Any]], infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        raise NotImplementedError


class TableLabelling(Labelling):
    """A labels table over discrete observations; per agent the table, max over the agents
    (the team's rule, :func:`learners.model.team.proposition_robustness`).

    An agent absent from a step (a PettingZoo agent whose episode is over) reads an extra
    observation whose robustness is ``-inf``: it serves no proposition.
    """

    def __init__(self, tables: Mapping[str, np.ndarray], names: tuple[str, ...]) -> None:
        self.tables, self.names = dict(tables), names
        self._padded = [np.concatenate([t, np.full((t.shape[0], 1), -np.inf)], axis=1) for t in self.tables.values()]

    def robustness(self, observations, infos) -> np.ndarray:
        absent = [t.shape[1] - 1 for t in self._padded]
        states = np.array([[int(obs[agent]) if agent in obs else absent[i] for i, agent in enumerate(self.tables)]
                           for obs in observations], dtype=np.int64).reshape(len(observations), len(self._padded))
        return proposition_robustness(self._padded, states)

    def per_observation(self, agent: str) -> np.ndarray:
        """``(n_props, n_obs)`` for one agent (``-inf`` where it cannot serve a proposition)."""
        return self.tables[agent]


class FunctionLabelling(Labelling):
    """A labelling function; the spec's atoms evaluated on its signals with :func:`tlkit.robustness`."""

    def __init__(self, function: Callable[..., Any], fsa: Any, kind: str) -> None:
        self.function, self.kind = function, kind
        self.atoms = proposition_atoms(fsa)
        self.names = tuple(self.atoms)
        self.signals = tuple(dict.fromkeys(s for atom in self.atoms.values() for s in sorted(signals_of(atom))))

    def call(self, observation: Any, info: Any) -> Mapping[str, Any]:
        try:
            return self.function(observation, info)
        except LabellingError:
            raise
        except Exception as error:
            raise LabellingError(f"the labelling function raised {describe_error(error)}") from None

    def robustness(self, observations, infos) -> np.ndarray:
        values = np.empty((len(self.signals), len(observations), 1))
        for k, (obs, info) in enumerate(zip(observations, infos, strict=True)):
            output = self.call(obs["agent"], info["agent"]) if self.kind == "gymnasium" else self.call(obs, info)
            values[:, k, 0] = self.check(output)
        trace = {name: values[i] for i, name in enumerate(self.signals)}
        columns = [np.asarray(robustness(atom, trace, every_step=True), dtype=np.float64).reshape(-1)
                   for atom in self.atoms.values()]
        return np.stack(columns, axis=-1) if columns else np.zeros((len(observations), 0))

    def check(self, output: Any) -> list[float]:
        """The spec's signals of one labelling output, as finite floats.

        Raises:
            LabellingError: not a mapping, a missing signal, a value that is not a finite real number.
        """
        if not isinstance(output, Mapping):
            raise LabellingError(f"the labelling must return a mapping signal -> number, found "
                                 f"{type(output).__name__} {short_repr(output)}")
        out = []
        for name in self.signals:
            if name not in output:
                given = ", ".join(sorted(map(str, output))) or "none"
                raise LabellingError(f"the labelling gave no signal {name!r}, which the spec reads (given: {given})")
            out.append(signal_number("the labelling", name, output[name]))
        return out


def labelling_of(value: Any, fsa: Any, step: Stepper) -> Labelling:
    """A :class:`Labelling` from a labels file path, a ``[labels]`` mapping, a LabelTable or a function.

    Raises:
        LabellingError: a spec atom a labels table cannot give (a predicate), or a proposition it lacks.
        SpaceError: a labels table for observations that are not ``Discrete(n)``.
        ScenarioError: a bad labels table (the key at fault named).
    """
    if callable(value) and not isinstance(value, LabelTable):
        return FunctionLabelling(value, fsa, step.kind)
    sizes = {}
    for agent, space in step.observation_spaces.items():
        sizes[agent] = discrete_size(space, f"a labels table needs discrete observations; the observation space of {agent!r}"
                                     if step.kind == "pettingzoo" else
                                     "a labels table needs discrete observations (else give a labelling function); "
                                     "the observation space")
    if len(set(sizes.values())) != 1:
        raise SpaceError(f"a labels table needs every agent to see the same observations, found sizes {sizes}")
    n_obs = next(iter(sizes.values()))
    if isinstance(value, LabelTable):
        table = value
        if table.n_states != n_obs:
            raise LabellingError(f"the labels table has {table.n_states} observations, the environment {n_obs}")
    elif isinstance(value, Mapping):
        table = parse_labels(value.get("labels", value) if "labels" in value else value, n_states=n_obs)
    else:
        table = load_labels(str(value), n_states=n_obs)
    return _table_labelling(table, fsa, step.agents)


def _table_labelling(table: Any, fsa: Any, agents: tuple[str, ...]) -> TableLabelling:
    rows = []
    for name, atom in proposition_atoms(fsa).items():
        if not isinstance(atom, Prop):
            raise LabellingError(f"the spec reads {fsa.propositions.get(name, name)!r}, but a labels table gives "
                                 f"propositions only ({', '.join(table.propositions)}); use a labelling function")
        if atom.name not in table.propositions:
            raise LabellingError(f"the spec reads proposition {atom.name!r}, which the labels table does not label "
                                 f"(it labels: {', '.join(table.propositions)})")
        rows.append(table.propositions.index(atom.name))
    per_agent = table.for_agents(agents)
    return TableLabelling({a: t[rows] for a, t in zip(agents, per_agent, strict=True)}, tuple(proposition_atoms(fsa)))
