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
  :func:`tlkit.robustness`;
* for PettingZoo, a per-agent function ``labelling(agent, observation, info)`` (the form
  :class:`learners.SpecParallelEnv` takes with ``per_agent=True``): an atom's robustness is the max
  over the agents whose output carries its signals (paper Problem 5), ``-inf`` when none does.

A labelling function that has a parameter named ``env`` is also given the environment copy the
step came from, ``env=...`` (what ``gymnasium.make`` or the PettingZoo function returned; read
its state through ``env.unwrapped``): ``labelling(observation, info, env)``. MiniGrid's ``info``
is empty and its observation an image, but ``env.unwrapped.carrying`` and its grid say whether
the key is held and the door open (``examples/doorkey.py``).

Step limits: the horizon defaults to the environment's own, read from a ``TimeLimit``
(``max_episode_steps``), PettingZoo's ``max_cycles`` or MiniGrid's ``max_steps``
(:func:`step_limit`); an environment made again for a longer horizon gets that limit raised.

Kinds: a PettingZoo AEC environment is converted with PettingZoo's ``aec_to_parallel``; a vector
environment (Gymnasium's ``SyncVectorEnv``/``AsyncVectorEnv``, as ``gymnasium.make_vec`` makes
them, or Stable-Baselines3's ``DummyVecEnv``) is the source of the copies stepped side by side.
Anything else is refused in one line (:class:`~tlkit.errors.EnvError`).
"""

from __future__ import annotations

import inspect
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from learners.model.labelling import LabelTable, load_labels, parse_labels
from learners.model.team import proposition_robustness
from tlkit import jsonfile
from tlkit.errors import EnvError, ImportTargetError, JSONError, LabellingError, SpaceError, TlkitError
from tlkit.formula import Prop
from tlkit.formula import signals as signals_of
from tlkit.objects import describe_error, load_object
from tlkit.semantics import robustness
from tlkit.trace import short_repr, signal_number
from verify.env.policies import discrete_size
from verify.spec import proposition_atoms

__all__ = ["EnvSource", "Stepper", "Labelling", "TableLabelling", "FunctionLabelling", "parse_env_arg",
           "env_source", "stepper", "labelling_of", "step_limit", "with_args", "source_of"]


def parse_env_arg(text: str) -> tuple[str, Any]:
    """``"map_name=8x8"`` -> ``("map_name", "8x8")``; ``"is_slippery=true"`` -> ``("is_slippery", True)``.

    Raises:
        EnvError: no ``=``, an empty key, a Python spelling (``True``, ``None``) of a TOML literal, or a
            list or object that is neither TOML nor strict JSON (a key twice, nesting too deep to read).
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
    except RecursionError:
        raise EnvError(f"--env-arg {key}: a value nested too deep to read") from None
    try:  # JSON where TOML has no spelling (null, a key with spaces), strict: no key twice
        return key, jsonfile.loads(raw, finite=False)
    except JSONError as error:
        if raw[:1] in ("[", "{"):
            raise EnvError(f"--env-arg {key}: a list or object is expected as TOML or JSON, found "
                           f"{short_repr(raw)} ({error})") from None
        return key, raw  # a bare string: 8x8, FrozenLake-v1


@dataclass(frozen=True, slots=True, eq=False)
class EnvSource:
    """How to make the environment (again, for each parallel copy).

    Attributes:
        name: as given (``gymnasium:FrozenLake-v1``).
        kind: ``gymnasium`` or ``pettingzoo``.
        make: makes a fresh copy; None when only the given copies exist.
        instance: the first copy.
        args: the keyword arguments it was made with.
        factory: ``factory(**args)`` makes a copy (before an AEC environment's conversion), so
            that it can be made with other arguments (a longer step limit); None for an object.
        copies: further copies given with the first (the rest of a vector environment's).
    """

    name: str
    kind: str
    make: Callable[[], Any] | None
    instance: Any = field(repr=False)
    args: Mapping[str, Any] = field(default_factory=dict)
    factory: Callable[..., Any] | None = field(default=None, repr=False)
    copies: tuple[Any, ...] = field(default=(), repr=False)


def _is_aec(env: Any) -> bool:
    return hasattr(env, "possible_agents") and callable(getattr(env, "agent_iter", None)) \
        and callable(getattr(env, "last", None))


def _kind(env: Any, name: str) -> str:
    import gymnasium

    if isinstance(env, gymnasium.Env):
        return "gymnasium"
    if hasattr(env, "possible_agents") and callable(getattr(env, "observation_space", None)):
        return "pettingzoo"
    raise EnvError(f"{name} made a {type(env).__name__}, which is neither a Gymnasium Env nor a PettingZoo ParallelEnv")


def _parallel(env: Any, name: str) -> Any:
    """``env``, a PettingZoo AEC environment converted to a ParallelEnv by PettingZoo's ``aec_to_parallel``."""
    if not _is_aec(env):
        return env
    from pettingzoo.utils.conversions import aec_to_parallel

    try:
        return aec_to_parallel(env)
    except Exception as error:
        why = "its metadata does not set is_parallelizable (a game where agents take turns)" \
            if "is_parallelizable" in str(error) else describe_error(error)
        raise EnvError(f"{name} is a PettingZoo AEC environment that PettingZoo's aec_to_parallel cannot convert: "
                       f"{why}; verify --env steps every agent at once, so give a ParallelEnv") from None


def _vector_copies(env: Any, name: str) -> list[Any] | None:
    """The sub-environments of a vector environment, or None for anything that is not one.

    Raises:
        EnvError: a vector environment whose copies cannot be stepped one by one here.
    """
    import gymnasium

    if isinstance(env, gymnasium.vector.VectorEnv):
        if isinstance(env, gymnasium.vector.SyncVectorEnv):
            return list(env.envs)
        if isinstance(env, gymnasium.vector.AsyncVectorEnv):  # its copies live in other processes: made again here
            return [_call(fn, {}, name) for fn in env.env_fns]
        raise EnvError(f"{name} is a {type(env).__name__}, a vector environment that steps its copies itself; give a "
                       "SyncVectorEnv or AsyncVectorEnv (gymnasium.make_vec) or the function making one copy")
    modules = [c.__module__ for c in type(env).__mro__]
    if not any(m.startswith("stable_baselines3.common.vec_env") for m in modules):
        return None
    kind = type(env).__name__
    if hasattr(env, "venv"):  # VecNormalize, VecFrameStack, ...: they change what the policy sees
        raise EnvError(f"{name} is a {kind} around a vector environment: the observations it changes would not be "
                       "verified; give the DummyVecEnv it wraps, or the function making one copy")
    if not isinstance(getattr(env, "envs", None), list):
        raise EnvError(f"{name} is a {kind}, whose copies run in other processes; give a DummyVecEnv or the function "
                       "making one copy")
    return list(env.envs)


def _call(maker: Callable[..., Any], args: Mapping[str, Any], name: str) -> Any:
    try:
        return maker(**args)
    except TlkitError:
        raise
    except TypeError as error:
        raise EnvError(f"{name} refuses the arguments {dict(args)}: {error}") from None
    except (Exception, SystemExit) as error:  # the environment's own complaint, in one line
        given = f" with {dict(args)}" if args else ""
        raise EnvError(f"making {name}{given} failed: {_what(error)}") from None


def _what(error: BaseException) -> str:
    if isinstance(error, SystemExit):
        return f"it called sys.exit({error.code!r})"
    return describe_error(error)


def _gymnasium(env_id: str, name: str) -> Callable[..., Any]:
    import gymnasium

    def make(**args: Any) -> Any:
        try:
            return gymnasium.make(env_id, **args)
        except gymnasium.error.Error as error:
            raise EnvError(f"{name}: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None

    return make


def source_of(name: str, factory: Callable[..., Any] | None, args: Mapping[str, Any], made: Any) -> EnvSource:
    """The :class:`EnvSource` of a first copy ``made`` (an environment, an AEC one or a vector one).

    Raises:
        EnvError: ``made`` is not an environment.
    """
    args = dict(args)
    copies = _vector_copies(made, name)
    if copies is not None:
        if not copies:
            raise EnvError(f"{name} is a vector environment with no copies")
        return EnvSource(name, _kind(copies[0], name), None, copies[0], args, None, tuple(copies[1:]))
    first = _parallel(made, name)
    if factory is None:
        return EnvSource(name, _kind(first, name), None, first, args)
    make = lambda: _parallel(_call(factory, args, name), name)  # noqa: E731
    return EnvSource(name, _kind(first, name), make, first, args, factory)


def with_args(source: EnvSource, **extra: Any) -> EnvSource | None:
    """``source`` made again with ``extra`` arguments, or None when it cannot be made again."""
    if source.factory is None:
        return None
    args = {**source.args, **extra}
    return source_of(source.name, source.factory, args, _call(source.factory, args, source.name))


def env_source(target: str, args: Mapping[str, Any] | None = None) -> EnvSource:
    """Resolve an environment name (see the module docstring) and make its first copy.

    Raises:
        EnvError: an unknown id, refused arguments, an environment that fails while it is made,
            or something that is not an environment.
        ImportTargetError: a module or attribute that does not import.
    """
    args = dict(args or {})
    prefix, sep, rest = str(target).partition(":")
    if sep and prefix == "gymnasium":
        if not rest:
            raise EnvError("gymnasium: needs an environment id, e.g. gymnasium:FrozenLake-v1")
        factory = _gymnasium(rest, target)
    elif sep and prefix == "pettingzoo":
        module, _, function = rest.partition(":")
        if not module:
            raise EnvError("pettingzoo: needs a module, e.g. pettingzoo:mpe2.simple_spread_v4")
        factory = load_object(f"{module}:{function or 'parallel_env'}")
    elif sep:
        try:
            value = load_object(target)
        except ImportTargetError as error:
            raise ImportTargetError(f"--env: {error} (or write gymnasium:ID / pettingzoo:MODULE)") from None
        if callable(value) and not hasattr(value, "step") and not hasattr(value, "possible_agents"):
            factory = value
        else:
            if args:
                raise EnvError(f"{target} is an environment object; --env-arg needs a function or class to call")
            return source_of(target, None, args, value)
    else:
        raise EnvError(f"--env takes gymnasium:ID, pettingzoo:MODULE[:FUNCTION] or MODULE:ATTRIBUTE, found {target!r}")
    return source_of(target, factory, args, _call(factory, args, target))


def step_limit(env: Any, kind: str) -> tuple[int | None, str | None]:
    """The environment's own step limit and the argument that sets it, or ``(None, None)``.

    Read from a Gymnasium ``TimeLimit`` (``max_episode_steps``, the wrapper's or the spec's),
    PettingZoo's ``max_cycles`` or MiniGrid's ``max_steps`` on ``env.unwrapped``.
    """
    inner = getattr(env, "unwrapped", env)
    if kind == "gymnasium":
        layer = env
        while layer is not None:
            limit = getattr(layer, "_max_episode_steps", None)
            if isinstance(limit, int | np.integer) and not isinstance(limit, bool):
                return int(limit), "max_episode_steps"
            layer = getattr(layer, "env", None) if layer is not inner else None
        limit = getattr(getattr(env, "spec", None), "max_episode_steps", None)
        if limit is not None:
            return int(limit), "max_episode_steps"
        limit = getattr(inner, "max_steps", None)
    else:
        limit = getattr(inner, "max_cycles", None)
        if limit is None:
            limit = getattr(env, "max_cycles", None)
    if isinstance(limit, int | np.integer) and not isinstance(limit, bool) and limit > 0:
        return int(limit), "max_steps" if kind == "gymnasium" else "max_cycles"
    return None, None


class Stepper:
    """One environment copy behind the common interface (dicts keyed by agent).

    Whatever the environment raises (or a ``sys.exit`` inside it) is an :class:`EnvError` naming the
    call, never a traceback or a verdict.
    """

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

    def _guard(self, what: str, call: Callable[[], Any]) -> Any:
        try:
            return call()
        except TlkitError:
            raise
        except (Exception, SystemExit) as error:
            raise EnvError(f"the environment ({type(getattr(self.env, 'unwrapped', self.env)).__name__}) failed in "
                           f"{what}: {_what(error)}") from None

    def reset(self, seed: int) -> tuple[dict, dict]:
        if self.kind == "gymnasium":
            observation, info = self._guard(f"reset(seed={int(seed)})", lambda: self.env.reset(seed=int(seed)))
            self.live = self.agents
            return {"agent": observation}, {"agent": info}
        observations, infos = self._guard(f"reset(seed={int(seed)})", lambda: self.env.reset(seed=int(seed)))
        self.live, self._truncated = tuple(self.env.agents), False
        return dict(observations), dict(infos or {})

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, bool, bool]:
        """``(observations, infos, terminated, truncated)`` of the whole episode after one joint move."""
        if self.kind == "gymnasium":
            observation, _reward, terminated, truncated, info = self._guard(
                "step", lambda: self.env.step(actions["agent"]))
            return {"agent": observation}, {"agent": info}, bool(terminated), bool(truncated) and not terminated
        observations, _rewards, terminations, truncations, infos = self._guard("step", lambda: self.env.step(dict(actions)))
        self._truncated = self._truncated or any(bool(v) for v in truncations.values())
        self.live = tuple(self.env.agents)
        over = not self.live
        return dict(observations), dict(infos or {}), over and not self._truncated, over and self._truncated


def stepper(source: EnvSource, copy: int) -> Stepper:
    """Copy number ``copy`` of the environment (0 is the one already made)."""
    if copy == 0:
        return Stepper(source.instance, source.kind)
    if copy <= len(source.copies):
        return Stepper(source.copies[copy - 1], source.kind)
    if source.make is None:
        raise EnvError(f"{source.name} is {1 + len(source.copies)} environment object(s); no more copies can run")
    return Stepper(source.make(), source.kind)


class Labelling:
    """Robustness ``(B, n_props)`` of the automaton's propositions at one step of ``B`` episodes."""

    names: tuple[str, ...]
    #: Whether it reads the environment itself (and so cannot be tabulated over observations).
    reads_env = False

    def robustness(self, observations: Sequence[Mapping[str, Any]], infos: Sequence[Mapping[str, Any]],
                   envs: Sequence[Any] | None = None) -> np.ndarray:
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

    def robustness(self, observations, infos, envs=None) -> np.ndarray:
        absent = [t.shape[1] - 1 for t in self._padded]
        states = np.array([[int(obs[agent]) if agent in obs else absent[i] for i, agent in enumerate(self.tables)]
                           for obs in observations], dtype=np.int64).reshape(len(observations), len(self._padded))
        return proposition_robustness(self._padded, states)

    def per_observation(self, agent: str) -> np.ndarray:
        """``(n_props, n_obs)`` for one agent (``-inf`` where it cannot serve a proposition)."""
        return self.tables[agent]


def _labelling_form(function: Callable[..., Any], kind: str) -> tuple[str, bool]:
    """``(form, reads_env)``: form ``single`` (observation, info), ``joint`` (observations, infos) or
    ``agent`` (agent, observation, info); ``reads_env`` when it has a parameter named ``env``.

    Raises:
        LabellingError: another number of parameters.
    """
    try:
        parameters = list(inspect.signature(function).parameters.values())
    except (TypeError, ValueError):
        return ("single" if kind == "gymnasium" else "joint"), False
    reads_env = any(p.name == "env" and p.kind is not inspect.Parameter.VAR_KEYWORD for p in parameters)
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    needed = sum(1 for p in parameters if p.kind in positional and p.default is inspect.Parameter.empty
                 and p.name != "env")
    if any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters):
        needed = 2
    if kind == "gymnasium" and needed == 2:
        return "single", reads_env
    if kind == "pettingzoo" and needed in (2, 3):
        return ("joint" if needed == 2 else "agent"), reads_env
    forms = "(observation, info[, env])" if kind == "gymnasium" else \
        "(observations, infos[, env]) or, per agent, (agent, observation, info[, env])"
    name = getattr(function, "__name__", type(function).__name__)
    raise LabellingError(f"a labelling function takes {forms}; {name} takes {needed} argument(s)")


class FunctionLabelling(Labelling):
    """A labelling function; the spec's atoms evaluated on its signals with :func:`tlkit.robustness`.

    Forms: see the module docstring (``form`` is ``single``, ``joint`` or ``agent``).
    """

    def __init__(self, function: Callable[..., Any], fsa: Any, kind: str, agents: Sequence[str] = ("agent",)) -> None:
        self.function, self.kind = function, kind
        self.form, self.reads_env = _labelling_form(function, kind)
        self.agents = tuple(agents)
        self.atoms = proposition_atoms(fsa)
        self.names = tuple(self.atoms)
        self.signals = tuple(dict.fromkeys(s for atom in self.atoms.values() for s in sorted(signals_of(atom))))
        self._needs = [[self.signals.index(s) for s in sorted(signals_of(atom))] for atom in self.atoms.values()]

    def call(self, *args: Any, env: Any = None) -> Mapping[str, Any]:
        try:
            return self.function(*args, env=env) if self.reads_env else self.function(*args)
        except LabellingError:
            raise
        except (Exception, SystemExit) as error:
            raise LabellingError(f"the labelling function raised {_what(error)}") from None

    def robustness(self, observations, infos, envs=None) -> np.ndarray:
        envs = list(envs) if envs is not None else [None] * len(observations)
        if self.form == "agent":
            return self._per_agent(observations, infos, envs)
        values = np.empty((len(self.signals), len(observations), 1))
        for k, (obs, info, env) in enumerate(zip(observations, infos, envs, strict=True)):
            output = self.call(obs["agent"], info["agent"], env=env) if self.form == "single" else \
                self.call(obs, info, env=env)
            values[:, k, 0] = self.check(output)
        return self._atoms(values, len(observations))

    def _atoms(self, values: np.ndarray, rows: int) -> np.ndarray:
        trace = {name: values[i] for i, name in enumerate(self.signals)}
        columns = [np.asarray(robustness(atom, trace, every_step=True), dtype=np.float64).reshape(-1)
                   for atom in self.atoms.values()]
        return np.stack(columns, axis=-1) if columns else np.zeros((rows, 0))

    def _per_agent(self, observations, infos, envs) -> np.ndarray:
        """Each present agent's signals; an atom's robustness the max over the agents that give all its signals."""
        rows = [(k, a) for k, obs in enumerate(observations) for a in self.agents if a in obs]
        values = np.zeros((len(self.signals), len(rows), 1))
        given = np.zeros((len(rows), len(self.signals)), dtype=bool)
        for r, (k, a) in enumerate(rows):
            output = self.call(a, observations[k][a], infos[k].get(a, {}), env=envs[k])
            values[:, r, 0], given[r] = self.check(output, partial=True)
        per_row = self._atoms(values, len(rows)) if rows else np.zeros((0, len(self.names)))
        out = np.full((len(observations), len(self.names)), -np.inf)
        for i, need in enumerate(self._needs):
            serves = given[:, need].all(axis=1) if need else np.ones(len(rows), dtype=bool)
            for r in np.flatnonzero(serves).tolist():
                row = rows[r][0]
                out[row, i] = max(out[row, i], per_row[r, i])
        return out

    def check(self, output: Any, partial: bool = False) -> Any:
        """The spec's signals of one labelling output, as finite floats (with ``partial``, also which were given).

        Raises:
            LabellingError: not a mapping, a missing signal (unless ``partial``), a value that is not a
                finite real number.
        """
        if not isinstance(output, Mapping):
            raise LabellingError(f"the labelling must return a mapping signal -> number, found "
                                 f"{type(output).__name__} {short_repr(output)}")
        out, given = [], []
        for name in self.signals:
            if name not in output:
                if partial:
                    out.append(0.0)
                    given.append(False)
                    continue
                shown = ", ".join(sorted(map(str, output))) or "none"
                raise LabellingError(f"the labelling gave no signal {name!r}, which the spec reads (given: {shown})")
            out.append(signal_number("the labelling", name, output[name]))
            given.append(True)
        return (out, given) if partial else out


def labelling_of(value: Any, fsa: Any, step: Stepper) -> Labelling:
    """A :class:`Labelling` from a labels file path, a ``[labels]`` mapping, a LabelTable or a function.

    Raises:
        LabellingError: a spec atom a labels table cannot give (a predicate), or a proposition it lacks.
        SpaceError: a labels table for observations that are not ``Discrete(n)``.
        ScenarioError: a bad labels table (the key at fault named).
    """
    if callable(value) and not isinstance(value, LabelTable):
        return FunctionLabelling(value, fsa, step.kind, step.agents)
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
