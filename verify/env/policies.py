"""Policies from anywhere: a function of the observation, one per agent, or a table of actions.

A policy is deterministic and given in one of these forms:

* a callable ``policy(observation) -> action``; when it takes two positional parameters it is
  called as ``policy(observation, q)`` with ``q`` the spec's automaton state after the
  observation was read (a policy trained on the product reads it);
* an action table: an integer array indexed by a discrete observation, ``(n_obs,)``, or by the
  observation and the automaton state, ``(n_obs, n_q)`` (on the command line a ``.npy`` file);
* for a multi-agent (PettingZoo) environment, a mapping agent -> one of the above, or one of
  them shared by every agent (called on each agent's own observation).

Every action is checked against the agent's action space before the environment sees it
(:class:`~tlkit.errors.PolicyError` naming the agent, the observation and the space). Automaton
states are numbered as :func:`automata.translate` numbers them for the spec.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> policy = bind(as_policy(np.array([2, 2, 1, 0])), {"agent": spaces.Discrete(4)}, {"agent": spaces.Discrete(4)}, 3)
    >>> policy.act("agent", 1, 0), policy.table("agent", 4).tolist()
    (2, [[2, 2, 2], [2, 2, 2], [1, 1, 1], [0, 0, 0]])
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tlkit.errors import PolicyError, SpaceError
from tlkit.objects import describe_error, load_object

__all__ = ["Rule", "UserPolicy", "BoundPolicy", "as_policy", "bind", "load_policy", "check_action", "discrete_size",
           "agents_of"]


@dataclass(frozen=True, slots=True, eq=False)
class Rule:
    """One agent's policy: a function or an action table (exactly one).

    Attributes:
        function: ``f(observation)`` or, with ``reads_q``, ``f(observation, q)``.
        table: int64 ``(n_obs,)`` or ``(n_obs, n_q)``, read only.
        reads_q: whether the automaton state is an input.
    """

    function: Callable[..., Any] | None = None
    table: np.ndarray | None = field(default=None, repr=False)
    reads_q: bool = False

    def __post_init__(self) -> None:
        if (self.function is None) == (self.table is None):
            raise PolicyError("a policy rule is a function or an action table, exactly one")

    def __call__(self, observation: Any, q: int) -> Any:
        if self.table is not None:
            row = self.table[observation]
            return row if self.table.ndim == 1 else row[q]
        assert self.function is not None  # exactly one of function and table, checked on construction
        return self.function(observation, q) if self.reads_q else self.function(observation)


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


def _rule(value: Any, who: str) -> Rule:
    if isinstance(value, Rule):
        return value
    if isinstance(value, np.ndarray | list | tuple):
        return Rule(table=_table(value, who))
    if not callable(value):
        raise PolicyError(f"{who}: a policy is a callable observation -> action or an action table, "
                          f"found {type(value).__name__}")
    needed = _positional(value)
    if needed not in (None, 1, 2):
        raise PolicyError(f"{who}: a policy takes (observation) or (observation, automaton_state), "
                          f"{getattr(value, '__name__', type(value).__name__)} needs {needed} arguments")
    return Rule(function=value, reads_q=needed == 2)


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


def load_policy(text: str) -> Any:
    """A policy named on the command line: a ``.npy`` action table, or ``module:attribute``.

    Raises:
        PolicyError: an unreadable ``.npy`` file.
        ImportTargetError: see :func:`tlkit.objects.load_object`.
    """
    if text.endswith(".npy"):
        try:
            return np.load(Path(text), allow_pickle=False)
        except FileNotFoundError:
            raise PolicyError(f"no action table file {text!r}") from None
        except (OSError, ValueError) as error:
            raise PolicyError(f"{text}: not an action table (.npy of integers): {error}") from None

    return load_object(text)


@dataclass(frozen=True, slots=True, eq=False)
class BoundPolicy:
    """A :class:`UserPolicy` checked against the environment's spaces; :meth:`act` checks each action."""

    policy: UserPolicy
    observation_spaces: Mapping[str, Any]
    action_spaces: Mapping[str, Any]
    n_q: int

    def act(self, agent: str, observation: Any, q: int) -> Any:
        """The agent's action, checked.

        Raises:
            PolicyError: the policy raised, or returned something outside the action space.
        """
        rule = self.policy.rule(agent)
        try:
            action = rule(observation, int(q))
        except PolicyError:
            raise
        except IndexError as error:
            if rule.table is None:
                raise PolicyError(f"{_who(agent)} raised {_describe(error)} for observation {_show(observation)}") from None
            raise PolicyError(f"{_who(agent)} (an action table) has no action for observation {_show(observation)}: "
                              f"{error}") from None
        except Exception as error:  # the user's code failed: one line saying where, not our traceback
            raise PolicyError(f"{_who(agent)} raised {_describe(error)} for observation {_show(observation)}") from None
        return check_action(action, self.action_spaces[agent], agent, observation)

    def table(self, agent: str, n_obs: int) -> np.ndarray:
        """``(n_obs, n_q)`` int64: the action for every observation and automaton state (the policy asked once each)."""
        rule = self.policy.rule(agent)
        out = np.empty((n_obs, self.n_q), dtype=np.int64)
        states = range(self.n_q) if rule.reads_q or (rule.table is not None and rule.table.ndim == 2) else (0,)
        for o in range(n_obs):
            for q in states:
                out[o, q] = self.act(agent, o, q)
            if len(states) == 1:
                out[o, 1:] = out[o, 0]
        return out


def bind(policy: UserPolicy, observation_spaces: Mapping[str, Any], action_spaces: Mapping[str, Any],
         n_q: int) -> BoundPolicy:
    """Check the policy's tables against the spaces (``n_q``: the automaton's states).

    Raises:
        PolicyError: a table with rows for another number of observations, columns for another
            number of automaton states, or an action outside the space; a missing agent.
        SpaceError: a table for observations that are not discrete.
    """
    agents_of(policy, tuple(observation_spaces))
    for agent, space in observation_spaces.items():
        rule = policy.rule(agent)
        if rule.table is None:
            continue
        who = "the action table" if policy.shared is not None else f"the action table of {agent!r}"
        n_obs = discrete_size(space, f"{who} is indexed by observation; the observation space")
        if rule.table.shape[0] != n_obs:
            raise PolicyError(f"{who} has {rule.table.shape[0]} rows, the observation space {space} has {n_obs} observations")
        if rule.table.ndim == 2 and rule.table.shape[1] != n_q:
            raise PolicyError(f"{who} has {rule.table.shape[1]} columns, the spec's automaton has {n_q} states")
        actions = action_spaces[agent]
        bad = [int(a) for a in np.unique(rule.table) if not _in_discrete(int(a), actions)]
        if bad:
            raise PolicyError(f"{who} holds action {bad[0]}, outside the action space {actions}")
    return BoundPolicy(policy, dict(observation_spaces), dict(action_spaces), int(n_q))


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
