"""A team maker for Gymnasium environments that expose their model, as ``gymnasium.envs.toy_text`` does.

Such an environment lists, for every state ``s`` and action ``a``,
``env.unwrapped.P[s][a] = [(probability, next_state, reward, terminated), ...]`` (FrozenLake,
CliffWalking, Taxi). Each agent of the team is one copy of that MDP; a labels table
(:mod:`learners.model.labelling`) says which propositions hold in which states.

Episode ends: a transition flagged ``terminated`` ends the environment's episode, so its target
state is made absorbing (every action stays there) — the model then runs on to the horizon
without moving, which changes no verdict. A state entered both by terminating and by ordinary
transitions (Taxi's drop-off) gets an absorbing copy that the terminating transitions enter;
``team.layout.observation`` maps every model state to the observation it shows. The start is the environment's
initial state when its initial distribution is a single state; otherwise give ``starts``.

Example:
    >>> import gymnasium
    >>> from learners.model.labelling import parse_labels
    >>> env = gymnasium.make("FrozenLake-v1", is_slippery=False)
    >>> team = team_from_env(env, parse_labels({"goal": [15], "hole": [5, 7, 11, 12]}, n_states=16))
    >>> team.agent_names, team.state_shape, team.action_shape, team.agents[0].distribution(14, 2)
    (('agent',), (16,), (4,), (array([15]), array([1.])))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from learners.model.labelling import LabelTable
from learners.model.team import AgentMDP, Team
from tlkit.errors import ScenarioError

__all__ = ["agent_from_env", "team_from_env", "make_env", "has_model", "EnvLayout"]


def make_env(env_id: str, **kwargs: Any) -> Any:
    """``gymnasium.make(env_id, **kwargs)`` with a one-line error for an unknown id or argument.

    Raises:
        ScenarioError: the id is not registered or the arguments are refused.
    """
    import gymnasium

    try:
        return gymnasium.make(env_id, **kwargs)
    except gymnasium.error.Error as error:
        raise ScenarioError(f"gymnasium environment {env_id!r}: {error}") from error
    except TypeError as error:
        raise ScenarioError(f"gymnasium environment {env_id!r} refuses the arguments {kwargs}: {error}") from error


def has_model(env: Any) -> bool:
    """Whether ``env`` exposes an explicit model ``env.unwrapped.P``."""
    return isinstance(getattr(getattr(env, "unwrapped", env), "P", None), Mapping | Sequence)


def agent_from_env(env: Any, *, name: str = "agent", start: int | None = None) -> tuple[AgentMDP, np.ndarray]:
    """One agent's MDP read from ``env.unwrapped.P``, and the observation of each of its states.

    States are the environment's observations ``0..n-1``, then one absorbing copy of every state
    that some terminating transition enters while ordinary transitions enter it too (Taxi's
    drop-off): terminating transitions lead to the copy, which shows the same observation.

    Raises:
        ScenarioError: no explicit model, a malformed one, or no single start state.
    """
    inner = getattr(env, "unwrapped", env)
    if not has_model(env):
        raise ScenarioError(f"{type(inner).__name__} exposes no explicit model (env.unwrapped.P), so it cannot "
                            "be made into a team; use it through the spec wrappers, or verify by rollouts")
    model = inner.P
    n_obs = len(model)
    n_actions = _n_actions(env, model)
    rows, succ, prob, done = _entries(model, n_obs, n_actions)
    ends = np.unique(succ[done])
    shared = np.intersect1d(ends, succ[~done])  # entered both ways: terminate into an absorbing copy
    copy_of = np.full(n_obs, -1, dtype=np.int64)
    copy_of[shared] = n_obs + np.arange(shared.size)
    succ = np.where(done & (copy_of[succ] >= 0), copy_of[succ], succ)
    absorbing = np.union1d(np.setdiff1d(ends, shared), n_obs + np.arange(shared.size))
    keep = ~np.isin(rows // n_actions, absorbing)
    loops = np.repeat(absorbing, n_actions) * n_actions + np.tile(np.arange(n_actions), absorbing.size)
    n_states = n_obs + shared.size
    agent = AgentMDP.from_entries(
        name, n_states, n_actions, np.concatenate([rows[keep], loops]),
        np.concatenate([succ[keep], np.repeat(absorbing, n_actions)]), np.concatenate([prob[keep], np.ones(loops.size)]),
        start=_start(inner, n_obs) if start is None else int(start), action_names=_action_names(inner, n_actions))
    return agent, np.concatenate([np.arange(n_obs), shared]).astype(np.int64)


def _entries(model: Any, n_obs: int, n_actions: int) -> tuple[np.ndarray, ...]:
    rows, succ, prob, done = [], [], [], []
    for s in range(n_obs):  # reading a Python dict of lists: once per model
        for a in range(n_actions):
            try:
                entries = model[s][a]
            except (KeyError, IndexError, TypeError) as error:
                raise ScenarioError(f"env.unwrapped.P[{s}][{a}] is missing") from error
            for k, entry in enumerate(entries):
                p, t, term = _entry(entry, s, a, k, n_obs)
                rows.append(s * n_actions + a)
                succ.append(t)
                prob.append(p)
                done.append(term)
    return (np.array(rows, dtype=np.int64), np.array(succ, dtype=np.int64), np.array(prob, dtype=np.float64),
            np.array(done, dtype=bool))


def team_from_env(env: Any, labels: LabelTable, *, agents: Sequence[str] = ("agent",),
                  starts: Sequence[int] | None = None) -> Team:
    """A team of ``len(agents)`` copies of the environment's MDP, labelled by ``labels``.

    Raises:
        ScenarioError: see :func:`agent_from_env`; labels for another number of states.
    """
    if starts is not None and len(starts) != len(agents):
        raise ScenarioError(f"starts: one per agent ({len(agents)}) is expected, found {len(starts)}")
    base, observation = agent_from_env(env, name=str(agents[0]), start=None if starts is None else starts[0])
    n_obs = len(getattr(env, "unwrapped", env).P)
    if labels.n_states != n_obs:
        raise ScenarioError(f"labels: the environment has {n_obs} states, the labels {labels.n_states}")
    members = [base] + [base.renamed(str(name), start=None if starts is None else int(starts[k + 1]))
                        for k, name in enumerate(agents[1:])]
    tables = tuple(t[:, observation] for t in labels.for_agents([str(a) for a in agents]))
    return Team(tuple(members), labels.propositions, tables, EnvLayout(observation))


@dataclass(frozen=True, slots=True)
class EnvLayout:
    """Where a team made from an environment lives.

    Attributes:
        observation: ``(n_states,)`` the environment observation of each model state (absorbing
            copies show their original's).
    """

    observation: np.ndarray


def _n_actions(env: Any, model: Any) -> int:
    space = getattr(env, "action_space", None)
    n = getattr(space, "n", None)
    if n is not None:
        return int(n)
    try:
        return len(model[0])
    except (KeyError, IndexError, TypeError) as error:
        raise ScenarioError("env.unwrapped.P[0] lists no actions") from error


def _entry(entry: Any, s: int, a: int, k: int, n_states: int) -> tuple[float, int, bool]:
    try:
        p, t, _reward, term = entry
        p, t = float(p), int(t)
    except (TypeError, ValueError) as error:
        raise ScenarioError(f"env.unwrapped.P[{s}][{a}][{k}]: (probability, next_state, reward, terminated) "
                            f"is expected, found {entry!r}") from error
    if not 0 <= t < n_states or not 0.0 <= p <= 1.0:
        raise ScenarioError(f"env.unwrapped.P[{s}][{a}][{k}]: probability {p} or next state {t} out of range")
    return p, t, bool(term)


def _start(inner: Any, n_states: int) -> int:
    distribution = getattr(inner, "initial_state_distrib", None)
    if distribution is None:
        raise ScenarioError("the environment states no initial distribution; give the start state")
    distribution = np.asarray(distribution, dtype=np.float64).ravel()
    support = np.flatnonzero(distribution > 0)
    if distribution.size != n_states or support.size != 1:
        raise ScenarioError(f"the environment starts in one of {support.size} states at random; "
                            "the model needs one start state: give it (start / starts)")
    return int(support[0])


def _action_names(inner: Any, n_actions: int) -> tuple[str, ...]:
    if type(inner).__name__ in ("FrozenLakeEnv", "CliffWalkingEnv") and n_actions == 4:
        return ("left", "down", "right", "up") if type(inner).__name__ == "FrozenLakeEnv" else \
            ("up", "right", "down", "left")
    return ()
