"""Policies from anywhere: a function of the observation, one per agent, a table of actions, or a
trained model (Stable-Baselines3, ONNX).

A policy is deterministic and given in one of these forms:

* a callable ``policy(observation) -> action``; when it takes two positional parameters it is
  called as ``policy(observation, q)`` with ``q`` the spec's automaton state after the
  observation was read (a policy trained on the product reads it);
* a *batched* callable, marked with :func:`batched` (or an attribute ``batched = True``): it is
  called once per step on the observations of every environment copy at once,
  ``policy(observations) -> actions`` (or ``policy(observations, qs)``), the observations stacked
  along a first axis (a ``Dict``/``Tuple`` observation as a dict/tuple of stacked parts), and
  returns one action per observation;
* a Stable-Baselines3 model (:class:`SB3Policy`; ``sb3:ALGO:PATH.zip`` on the command line),
  asked ``model.predict(observations, deterministic=True)`` on the whole batch;
* an ONNX file (:class:`OnnxPolicy`; ``onnx:PATH.onnx``), run by onnxruntime on the whole batch;
* an action table: an integer array indexed by a discrete observation, ``(n_obs,)``, or by the
  observation and the automaton state, ``(n_obs, n_q)`` (on the command line a ``.npy`` file);
* for a multi-agent (PettingZoo) environment, a mapping agent -> one of the above, or one of
  them shared by every agent (called on each agent's own observation).

A policy trained on a spec wrapper (:class:`learners.SpecEnv`, :class:`learners.SpecParallelEnv`)
reads the wrapper's observation, ``{"automaton": q, "observation": o}`` (or ``(o, q)``), ``q``
the automaton state's number (an ``int64``) after reading ``o``. Such a policy says so through
its ``observation_space`` (an SB3 model's, or an attribute of a callable; an ONNX file by naming
its inputs ``automaton`` and ``observation``): verify then builds that observation from the
environment's own and the automaton state it tracks, exactly as the wrapper would have, keys
from :mod:`learners.model.keys`.

Every action is checked against the agent's action space before the environment sees it
(:class:`~tlkit.errors.PolicyError` naming the agent, the observation and the space). Automaton
states are numbered as :func:`automata.translate` numbers them for the spec. Each call of the
user's code is bounded in time (``timeout``, :data:`DEFAULT_TIMEOUT` seconds; ``--policy-timeout``),
and a policy that raises, calls ``sys.exit`` or does not return is a :class:`PolicyError`, never a
verdict.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> policy = bind(as_policy(np.array([2, 2, 1, 0])), {"agent": spaces.Discrete(4)}, {"agent": spaces.Discrete(4)}, 3)
    >>> policy.act("agent", 1, 0), policy.table("agent", 4).tolist()
    (2, [[2, 2, 2], [2, 2, 2], [1, 1, 1], [0, 0, 0]])
    >>> @batched
    ... def nearest(observations):
    ...     return np.where(observations < 2, 2, 0)
    >>> bind(as_policy(nearest), {"agent": spaces.Discrete(4)}, {"agent": spaces.Discrete(4)}, 3).act_many(
    ...     ["agent"] * 4, [0, 1, 2, 3], np.zeros(4, dtype=np.int64))
    [2, 2, 0, 0]
"""

from __future__ import annotations

import inspect
import math
import signal
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learners.model.keys import AUTOMATON, OBSERVATION
from tlkit.errors import PolicyError, SpaceError
from tlkit.objects import describe_error, load_object

__all__ = ["Rule", "UserPolicy", "BoundPolicy", "SB3Policy", "OnnxPolicy", "batched", "as_policy", "bind",
           "load_policy", "load_sb3", "load_onnx", "check_action", "discrete_size", "agents_of", "DEFAULT_TIMEOUT",
           "stack_observations"]

#: Seconds one call of a policy may take (``--policy-timeout``): far above any policy's step, so only one
#: that hangs meets it.
DEFAULT_TIMEOUT = 60.0


def batched(function: Callable[..., Any]) -> Callable[..., Any]:
    """Mark ``function`` as taking a batch of observations (see the module docstring); returns it."""
    try:
        function.batched = True  # type: ignore[attr-defined]
    except AttributeError:
        raise PolicyError(f"@batched needs a function or an object that takes attributes, found "
                          f"{type(function).__name__}") from None
    return function


@dataclass(frozen=True, slots=True, eq=False)
class Rule:
    """One agent's policy: a function or an action table (exactly one).

    Attributes:
        function: ``f(observation)`` or, with ``reads_q``, ``f(observation, q)``; with ``batched``
            the same over a batch.
        table: int64 ``(n_obs,)`` or ``(n_obs, n_q)``, read only.
        reads_q: whether the automaton state is an input.
        batched: whether ``function`` takes a batch of observations.
    """

    function: Callable[..., Any] | None = None
    table: np.ndarray | None = field(default=None, repr=False)
    reads_q: bool = False
    batched: bool = False

    def __post_init__(self) -> None:
        if (self.function is None) == (self.table is None):
            raise PolicyError("a policy rule is a function or an action table, exactly one")

    def __call__(self, observation: Any, q: int) -> Any:
        if self.table is not None:
            row = self.table[observation]
            return row if self.table.ndim == 1 else row[q]
        assert self.function is not None  # exactly one of function and table, checked on construction
        return self.function(observation, q) if self.reads_q else self.function(observation)

    @property
    def observation_space(self) -> Any:
        """The observation space the function says it reads (an SB3 model's), or None."""
        return getattr(self.function, "observation_space", None)


def _positional(function: Callable[..., Any]) -> int | None:
    """Number of positional parameters ``function`` needs (None when it takes ``*args``)."""
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):  # builtins without a signature: called with the observation only
        return 1
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    if any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters):
        return None
    return sum(1 for p in parameters if p.kind in kinds and p.default is inspect.Parameter.empty)


def _table(value: Any, who: str) -> np.ndarray:
    table = np.asarray(value)
    if table.ndim not in (1, 2) or table.size == 0:
        raise PolicyError(f"{who}: an action table has shape (n_obs,) or (n_obs, n_q), found {table.shape}")
    if table.dtype.kind not in "iu":
        raise PolicyError(f"{who}: an action table holds integer actions, found dtype {table.dtype}")
    out = table.astype(np.int64)
    out.setflags(write=False)
    return out


def _is_sb3_model(value: Any) -> bool:
    """A Stable-Baselines3 algorithm object (duck-typed: SB3 need not be importable to rule it out)."""
    return callable(getattr(value, "predict", None)) and hasattr(value, "policy") and hasattr(value, "observation_space") \
        and any(c.__module__.startswith(("stable_baselines3", "sb3_contrib")) for c in type(value).__mro__)


def _is_onnx_session(value: Any) -> bool:
    return type(value).__module__.startswith("onnxruntime") and callable(getattr(value, "get_inputs", None))


def _rule(value: Any, who: str) -> Rule:
    if isinstance(value, Rule):
        return value
    if _is_sb3_model(value):
        value = SB3Policy(value)
    elif _is_onnx_session(value):
        value = OnnxPolicy(value)
    if isinstance(value, np.ndarray | list | tuple):
        return Rule(table=_table(value, who))
    if not callable(value):
        raise PolicyError(f"{who}: a policy is a callable observation -> action, a trained model or an action table, "
                          f"found {type(value).__name__}")
    needed = _positional(value)
    if needed not in (None, 1, 2):
        raise PolicyError(f"{who}: a policy takes (observation) or (observation, automaton_state), "
                          f"{getattr(value, '__name__', type(value).__name__)} needs {needed} arguments")
    return Rule(function=value, reads_q=needed == 2, batched=getattr(value, "batched", False) is True)


@dataclass(frozen=True, slots=True, eq=False)
class UserPolicy:
    """A policy for every agent: ``shared`` for all, or one rule per agent name in ``rules``."""

    shared: Rule | None = None
    rules: Mapping[str, Rule] = field(default_factory=dict)

    def rule(self, agent: str) -> Rule:
        if self.shared is not None:
            return self.shared
        if agent not in self.rules:
            raise PolicyError(f"the policy has no rule for agent {agent!r} (it has: {', '.join(self.rules)})")
        return self.rules[agent]


def as_policy(policy: Any) -> UserPolicy:
    """Normalize one of the forms of the module docstring.

    Raises:
        PolicyError: none of the forms.
    """
    if isinstance(policy, UserPolicy):
        return policy
    if isinstance(policy, Mapping):
        if not policy:
            raise PolicyError("the per-agent policy mapping is empty")
        return UserPolicy(rules={str(agent): _rule(value, f"the policy of {agent!r}") for agent, value in policy.items()})
    return UserPolicy(shared=_rule(policy, "the policy"))


# -- trained models ----------------------------------------------------------------------------------------------

class SB3Policy:
    """A Stable-Baselines3 model as a batched policy: ``model.predict(observations, deterministic=True)``.

    Its ``observation_space`` is the model's, so a model trained on a spec wrapper gets the
    wrapper's observations (module docstring).
    """

    batched = True

    def __init__(self, model: Any) -> None:
        self.model = model
        self.observation_space = model.observation_space
        self.__name__ = f"the {type(model).__name__} model"

    def __call__(self, observations: Any) -> Any:
        actions, _state = self.model.predict(observations, deterministic=True)
        return actions


def load_sb3(algorithm: str, path: str | Path) -> SB3Policy:
    """The model ``ALGO.load(path)`` of Stable-Baselines3 (or sb3-contrib), on the CPU.

    Raises:
        PolicyError: Stable-Baselines3 not installed, an unknown algorithm, no such file, or a file
            that is not such a model.
    """
    try:
        import stable_baselines3
    except ImportError:
        raise PolicyError("sb3: policies need Stable-Baselines3: pip install 'tlkit[sb3]'") from None
    from stable_baselines3.common.base_class import BaseAlgorithm

    cls = getattr(stable_baselines3, algorithm, None)
    if cls is None:
        try:
            import sb3_contrib

            cls = getattr(sb3_contrib, algorithm, None)
        except ImportError:
            pass
    if not (isinstance(cls, type) and issubclass(cls, BaseAlgorithm)):
        known = ", ".join(n for n in dir(stable_baselines3) if isinstance(getattr(stable_baselines3, n), type)
                          and issubclass(getattr(stable_baselines3, n), BaseAlgorithm))
        raise PolicyError(f"sb3:{algorithm}: not a Stable-Baselines3 algorithm (one of {known})")
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"no model file {str(path)!r}")
    try:
        model = cls.load(path, device="cpu")
    except Exception as error:  # SB3's own complaint (not a zip, another algorithm's parameters), in one line
        raise PolicyError(f"{path}: not a {algorithm} model saved by Stable-Baselines3: {describe_error(error)}") from None
    return SB3Policy(model)


_ONNX_TYPES = {"tensor(float)": np.float32, "tensor(double)": np.float64, "tensor(int64)": np.int64,
               "tensor(int32)": np.int32, "tensor(bool)": np.bool_, "tensor(uint8)": np.uint8,
               "tensor(float16)": np.float16}


class OnnxPolicy:
    """An ONNX model as a batched policy, run by onnxruntime on the CPU.

    Inputs: one input takes the batch of observations (cast to the input's element type; a
    trailing axis added when the input has one more dimension, as a ``Discrete`` observation's
    ``(B, 1)``); several inputs take the parts of a ``Dict`` observation of the same names, and
    inputs named ``automaton`` and ``observation`` make it a policy trained on a spec wrapper.
    Output: the first one. For a ``Discrete(n)`` action space, one number per observation is the
    action and ``n`` numbers per observation are scores (logits, Q-values): the action is their
    argmax. For a ``Box`` the output is the action, clipped to the box as Stable-Baselines3's
    ``predict`` clips it.
    """

    batched = True

    def __init__(self, session: Any, name: str = "the ONNX model") -> None:
        self.session = session
        self.inputs = [(i.name, i.type, i.shape) for i in session.get_inputs()]
        self.__name__ = name
        self.observation_space: Any = None
        self.action_space: Any = None
        self._keyed = len(self.inputs) > 1

    def for_spaces(self, observation_space: Any, action_space: Any, n_q: int) -> None:
        """Read the spaces of the environment (the spec wrapper's observation when the inputs say so)."""
        from gymnasium import spaces

        names = {name for name, _t, _s in self.inputs}
        if names == {AUTOMATON, OBSERVATION}:
            self.observation_space = spaces.Dict({OBSERVATION: observation_space, AUTOMATON: spaces.Discrete(n_q)})
        elif self._keyed and not (isinstance(observation_space, spaces.Dict) and names <= set(observation_space.spaces)):
            raise PolicyError(f"{self.__name__} has inputs {', '.join(sorted(names))}; the environment's observations "
                              f"{observation_space} have no parts of those names")
        self.action_space = action_space

    def _feed(self, value: Any, kind: str, shape: Any) -> np.ndarray:
        array = np.asarray(value)
        array = array.astype(_ONNX_TYPES.get(kind, array.dtype), copy=False)
        if isinstance(shape, list | tuple) and len(shape) == array.ndim + 1:
            array = array[..., None]
        return array

    def __call__(self, observations: Any) -> Any:
        if self._keyed:
            feed = {name: self._feed(observations[name], kind, shape) for name, kind, shape in self.inputs}
        else:
            name, kind, shape = self.inputs[0]
            feed = {name: self._feed(observations, kind, shape)}
        output = np.asarray(self.session.run(None, feed)[0])
        return self._actions(output, len(next(iter(feed.values()))))

    def _actions(self, output: np.ndarray, n: int) -> np.ndarray:
        from gymnasium import spaces

        space = self.action_space
        if isinstance(space, spaces.Discrete):
            if output.ndim == 2 and output.shape == (n, int(space.n)) and int(space.n) > 1:
                return output.argmax(axis=1).astype(np.int64) + int(space.start)
            flat = output.reshape(n, -1) if output.size == n else output
            if flat.ndim == 2 and flat.shape[1] == 1:
                flat = flat[:, 0]
            if flat.ndim == 1 and flat.dtype.kind == "f" and np.all(flat == np.round(flat)):
                flat = flat.astype(np.int64)
            return flat
        if isinstance(space, spaces.Box):
            return np.clip(output, space.low, space.high).astype(space.dtype, copy=False)
        return output


def load_onnx(path: str | Path) -> OnnxPolicy:
    """An :class:`OnnxPolicy` of the file at ``path``.

    Raises:
        PolicyError: onnxruntime not installed, no such file, or a file onnxruntime cannot read.
    """
    try:
        import onnxruntime
    except ImportError:
        raise PolicyError("onnx: policies need onnxruntime: pip install 'tlkit[onnx]'") from None
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"no ONNX file {str(path)!r}")
    try:
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1  # a policy per step is small: threads cost more than they give
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise PolicyError(f"{path}: not an ONNX model onnxruntime can run: {message}") from None
    return OnnxPolicy(session, f"the ONNX model {path.name}")


_NPY_MAGIC = b"\x93NUMPY"


def load_policy(text: str) -> Any:
    """A policy named on the command line: ``sb3:ALGO:PATH.zip``, ``onnx:PATH.onnx``, a ``.npy``
    action table, or ``module:attribute``.

    Raises:
        PolicyError: an unreadable ``.npy`` file, model file or ONNX file.
        ImportTargetError: see :func:`tlkit.objects.load_object`.
    """
    prefix, sep, rest = str(text).partition(":")
    if sep and prefix == "sb3":
        algorithm, sep, path = rest.partition(":")
        if not sep or not algorithm or not path:
            raise PolicyError(f"--policy sb3: takes sb3:ALGO:PATH.zip (e.g. sb3:PPO:model.zip), found {text!r}")
        policy = load_sb3(algorithm, path)
        import torch

        torch.set_num_threads(1)  # a step's batch is small: more threads only contend (the command's own process)
        return policy
    if sep and prefix == "onnx":
        if not rest:
            raise PolicyError(f"--policy onnx: takes onnx:PATH.onnx, found {text!r}")
        return load_onnx(rest)
    if text.endswith(".npy"):
        try:
            with open(text, "rb") as handle:
                if handle.read(len(_NPY_MAGIC)) != _NPY_MAGIC:
                    raise PolicyError(f"{text}: not a .npy file (an action table is saved with numpy.save)")
                handle.seek(0)
                return np.load(handle, allow_pickle=False)
        except FileNotFoundError:
            raise PolicyError(f"no action table file {text!r}") from None
        except IsADirectoryError:
            raise PolicyError(f"{text}: a folder, not an action table file") from None
        except (OSError, ValueError, EOFError) as error:
            detail = "it holds Python objects, not integers" if "pickle" in str(error) else str(error)
            raise PolicyError(f"{text}: not an action table (.npy of integers): {detail}") from None

    return load_object(text)


# -- calling the user's code: one batch at a time, bounded in time -------------------------------------------------

class _Expired(BaseException):
    """Raised in the policy's frame when its time is up (a BaseException, so ``except Exception`` does not eat it)."""


@contextmanager
def _deadline(seconds: float | None) -> Iterator[None]:
    """Raise :class:`_Expired` if the body runs longer than ``seconds`` (main thread only; elsewhere no limit)."""
    if seconds is None or not math.isfinite(seconds) or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(_signum: int, _frame: Any) -> None:
        raise _Expired

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def stack_observations(observations: Sequence[Any], space: Any) -> Any:
    """A batch of observations: stacked on a first axis, a ``Dict``/``Tuple`` part by part."""
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return {key: stack_observations([o[key] for o in observations], sub) for key, sub in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        return tuple(stack_observations([o[i] for o in observations], sub) for i, sub in enumerate(space.spaces))
    if isinstance(space, spaces.Discrete):
        return np.asarray(observations, dtype=np.int64)
    return np.stack([np.asarray(o) for o in observations])


def _joined(observation: Any, q: Any, kind: str | None) -> Any:
    """The spec wrapper's observation (:mod:`learners.envs.spec_env`), or the observation as it is."""
    if kind == "dict":
        return {AUTOMATON: np.asarray(q, dtype=np.int64) if np.ndim(q) else np.int64(q), OBSERVATION: observation}
    if kind == "tuple":
        return (observation, np.asarray(q, dtype=np.int64) if np.ndim(q) else np.int64(q))
    return observation


def _spec_kind(declared: Any, env_space: Any, n_q: int, who: str) -> str | None:
    """``"dict"``/``"tuple"`` when ``declared`` is a spec wrapper's observation space over ``env_space``."""
    from gymnasium import spaces

    if declared is None or declared == env_space:
        return None
    if isinstance(declared, spaces.Dict) and set(declared.spaces) == {AUTOMATON, OBSERVATION}:
        kind, inner, automaton = "dict", declared[OBSERVATION], declared[AUTOMATON]
    elif isinstance(declared, spaces.Tuple) and len(declared.spaces) == 2 and declared.spaces[0] == env_space:
        kind, inner, automaton = "tuple", declared.spaces[0], declared.spaces[1]
    else:
        raise PolicyError(f"{who} reads observations {declared}; the environment gives {env_space}")
    if inner != env_space:
        raise PolicyError(f"{who} reads observations {inner} beside the automaton state; the environment gives {env_space}")
    if not isinstance(automaton, spaces.Discrete) or int(automaton.n) != int(n_q):
        raise PolicyError(f"{who} was trained on a spec wrapper whose automaton has {automaton} states; the spec's "
                          f"automaton has Discrete({n_q}): give the spec it was trained with")
    return kind


@dataclass(frozen=True, slots=True, eq=False)
class BoundPolicy:
    """A :class:`UserPolicy` checked against the environment's spaces; :meth:`act` checks each action.

    Attributes:
        timeout: seconds one call of the user's code may take (None: no limit).
        kinds: per agent, how the automaton state joins its observation (None: it does not).
    """

    policy: UserPolicy
    observation_spaces: Mapping[str, Any]
    action_spaces: Mapping[str, Any]
    n_q: int
    timeout: float | None = DEFAULT_TIMEOUT
    kinds: Mapping[str, str | None] = field(default_factory=dict)

    def act(self, agent: str, observation: Any, q: int) -> Any:
        """The agent's action, checked.

        Raises:
            PolicyError: the policy raised, did not return in time, or returned something outside the action space.
        """
        return self.act_many([agent], [observation], np.array([int(q)], dtype=np.int64))[0]

    def act_many(self, agents: Sequence[str], observations: Sequence[Any], qs: np.ndarray) -> list[Any]:
        """The actions of ``agents[i]`` at ``observations[i]`` in automaton state ``qs[i]``, checked.

        Rules that take batches (tables, batched callables, trained models) are asked once for
        all the entries they serve; the others once per entry.

        Raises:
            PolicyError: as :meth:`act`.
        """
        out: list[Any] = [None] * len(agents)
        groups: dict[tuple[int, int], list[int]] = {}
        for i, agent in enumerate(agents):
            groups.setdefault((id(self.policy.rule(agent)), id(self.observation_spaces[agent])), []).append(i)
        for members in groups.values():
            agent = agents[members[0]]
            rule, kind = self.policy.rule(agent), self.kinds.get(agent)
            obs = [observations[i] for i in members]
            q = np.asarray(qs, dtype=np.int64)[members]
            if rule.table is not None:
                actions = self._from_table(rule.table, agent, obs, q)
            elif rule.batched:
                actions = self._batch(rule, agent, obs, q, kind)
            else:
                actions = [self._call(rule, agent, o, int(k), kind) for o, k in zip(obs, q, strict=True)]
            for i, action, o in zip(members, actions, obs, strict=True):
                out[i] = check_action(action, self.action_spaces[agents[i]], agents[i], o)
        return out

    def _from_table(self, table: np.ndarray, agent: str, observations: list, q: np.ndarray) -> list:
        try:
            rows = table[np.asarray(observations, dtype=np.int64)]
        except (IndexError, ValueError, TypeError) as error:
            bad = next((o for o in observations if not (isinstance(o, int | np.integer) and 0 <= o < table.shape[0])),
                       observations[0])
            raise PolicyError(f"{_who(agent)} (an action table) has no action for observation {_show(bad)}: "
                              f"{error}") from None
        return (rows if table.ndim == 1 else rows[np.arange(len(observations)), q]).tolist()

    def _guarded(self, agent: str, where: str, call: Callable[[], Any]) -> Any:
        """``call()``: the user's code, its failures as one :class:`PolicyError` line (``where``: for what input)."""
        try:
            with _deadline(self.timeout):
                return call()
        except PolicyError:
            raise
        except _Expired:
            raise PolicyError(f"{_who(agent)} did not return within {self.timeout:g} s {where} "
                              "(--policy-timeout)") from None
        except SystemExit as error:
            raise PolicyError(f"{_who(agent)} called sys.exit({error.code!r}) {where}; a policy returns an action") from None
        except Exception as error:  # the user's code failed: one line saying where, not our traceback
            raise PolicyError(f"{_who(agent)} raised {_describe(error)} {where}") from None

    def _call(self, rule: Rule, agent: str, observation: Any, q: int, kind: str | None) -> Any:
        given = _joined(observation, q, kind)
        return self._guarded(agent, f"for observation {_show(observation)}", lambda: rule(given, q))

    def _batch(self, rule: Rule, agent: str, observations: list, q: np.ndarray, kind: str | None) -> list:
        assert rule.function is not None  # a batched rule is a function
        batch = _joined(stack_observations(observations, self.observation_spaces[agent]), q, kind)
        function = rule.function
        where = f"for a batch of {len(observations)} observations (the first {_show(observations[0])})"
        result = self._guarded(agent, where, lambda: function(batch, q) if rule.reads_q else function(batch))
        try:
            actions = list(result) if not isinstance(result, np.ndarray) or result.ndim else None
        except TypeError:
            actions = None
        if actions is None or len(actions) != len(observations):
            found = f"shape {np.shape(result)}" if isinstance(result, np.ndarray) else type(result).__name__
            raise PolicyError(f"{_who(agent)} takes batches but returned {found} for a batch of {len(observations)} "
                              "observations; it returns one action per observation")
        return actions

    def table(self, agent: str, n_obs: int) -> np.ndarray:
        """``(n_obs, n_q)`` int64: the action for every observation and automaton state (the policy asked once each)."""
        rule = self.policy.rule(agent)
        reads_q = rule.reads_q or self.kinds.get(agent) is not None or (rule.table is not None and rule.table.ndim == 2)
        states = np.arange(self.n_q) if reads_q else np.zeros(1, dtype=np.int64)
        o, q = np.repeat(np.arange(n_obs), states.size), np.tile(states, n_obs)
        actions = np.asarray(self.act_many([agent] * o.size, o.tolist(), q), dtype=np.int64).reshape(n_obs, states.size)
        return actions if reads_q else np.repeat(actions, self.n_q, axis=1)


def bind(policy: UserPolicy, observation_spaces: Mapping[str, Any], action_spaces: Mapping[str, Any],
         n_q: int, *, timeout: float | None = DEFAULT_TIMEOUT) -> BoundPolicy:
    """Check the policy's tables against the spaces (``n_q``: the automaton's states).

    Raises:
        PolicyError: a table with rows for another number of observations, columns for another
            number of automaton states, or an action outside the space; a missing agent; a
            trained model that reads other observations than the environment gives.
        SpaceError: a table for observations that are not discrete.
    """
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0):
        raise PolicyError(f"the policy timeout is a positive number of seconds or None, found {timeout!r}")
    agents_of(policy, tuple(observation_spaces))
    kinds: dict[str, str | None] = {}
    for agent, space in observation_spaces.items():
        rule = policy.rule(agent)
        who = "the action table" if policy.shared is not None else f"the action table of {agent!r}"
        if rule.table is None:
            prepare = getattr(rule.function, "for_spaces", None)
            if callable(prepare):
                prepare(space, action_spaces[agent], int(n_q))
            kinds[agent] = _spec_kind(rule.observation_space, space, int(n_q), _who(agent))
            continue
        n_obs = discrete_size(space, f"{who} is indexed by observation; the observation space")
        if rule.table.shape[0] != n_obs:
            raise PolicyError(f"{who} has {rule.table.shape[0]} rows, the observation space {space} has {n_obs} observations")
        if rule.table.ndim == 2 and rule.table.shape[1] != n_q:
            raise PolicyError(f"{who} has {rule.table.shape[1]} columns, the spec's automaton has {n_q} states")
        actions = action_spaces[agent]
        bad = [int(a) for a in np.unique(rule.table) if not _in_discrete(int(a), actions)]
        if bad:
            raise PolicyError(f"{who} holds action {bad[0]}, outside the action space {actions}")
    return BoundPolicy(policy, dict(observation_spaces), dict(action_spaces), int(n_q),
                       None if timeout is None else float(timeout), kinds)


def discrete_size(space: Any, what: str) -> int:
    """``space.n`` of a ``Discrete`` space starting at 0.

    Raises:
        SpaceError: another kind of space.
    """
    from gymnasium import spaces

    if not isinstance(space, spaces.Discrete):
        raise SpaceError(f"{what} must be Discrete(n), found {space}")
    if int(space.start) != 0:
        raise SpaceError(f"{what} must start at 0, found {space}")
    return int(space.n)


def _in_discrete(action: int, space: Any) -> bool:
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return int(space.start) <= action < int(space.start) + int(space.n)
    return bool(space.contains(action))


def _show(value: Any) -> str:
    text = np.array2string(np.asarray(value), precision=3, threshold=8) if np.ndim(value) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(error: BaseException) -> str:
    return describe_error(error)


def _who(agent: str) -> str:
    return f"the policy of {agent!r}" if agent != "agent" else "the policy"


def _discrete(value: Any, space: Any, who: str, where: str) -> int:
    if isinstance(value, np.ndarray):
        if value.shape != ():
            raise PolicyError(f"{who} returned an array of shape {value.shape} {where}; {space} takes one integer")
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int):
        raise PolicyError(f"{who} returned {value!r} ({type(value).__name__}) {where}; {space} takes an integer")
    if not _in_discrete(value, space):
        low = int(space.start)
        raise PolicyError(f"{who} returned action {value} {where}, outside {space} (actions {low}..{low + int(space.n) - 1})")
    return value


def check_action(action: Any, space: Any, agent: str, observation: Any) -> Any:
    """``action`` if it lies in ``space`` (a Discrete action as a Python int).

    Raises:
        PolicyError: the wrong type or shape, or outside the space.
    """
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        value = action.item() if isinstance(action, np.generic) else action
        if type(value) is int and int(space.start) <= value < int(space.start) + int(space.n):
            return value  # the common case, checked without building a message
        return _discrete(value, space, _who(agent), f"for observation {_show(observation)}")
    def fail(what: str) -> PolicyError:
        return PolicyError(f"{_who(agent)} returned {what.format(where=f'for observation {_show(observation)}')}")

    shape = getattr(space, "shape", None)
    if shape is not None and isinstance(space, spaces.Box | spaces.MultiDiscrete | spaces.MultiBinary):
        try:
            value = np.asarray(action, dtype=space.dtype)
        except (TypeError, ValueError):
            raise fail(f"{_show(action)} {{where}}; {space} takes an array of shape {shape}") from None
        if value.shape != tuple(shape):
            raise fail(f"shape {value.shape} {{where}}; {space} takes shape {tuple(shape)}")
        if not space.contains(value):
            raise fail(f"{_show(value)} {{where}}, outside {space}")
        return value
    if not space.contains(action):
        raise fail(f"{_show(action)} {{where}}, outside the action space {space}")
    return action


def agents_of(policy: UserPolicy, agents: Sequence[str]) -> None:
    """Check that a per-agent policy names exactly ``agents``.

    Raises:
        PolicyError: a missing or an unknown agent.
    """
    if policy.shared is not None:
        return
    missing = [a for a in agents if a not in policy.rules]
    extra = [a for a in policy.rules if a not in agents]
    if missing or extra:
        raise PolicyError(f"the per-agent policy names {', '.join(policy.rules)}; the environment's agents are "
                          f"{', '.join(agents)}")
