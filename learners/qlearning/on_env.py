"""Tabular Q-learning on any environment with finite observations, through the spec wrappers.

The environment is a black box stepped one step at a time (a Python loop: see
``benchmarks/wrappers.py`` for its speed); what makes it learnable by a table is the wrapper's
automaton state beside a finite observation (:mod:`learners.envs.spaces`):

* :func:`train_q`: one table over (observation, automaton state) x action, for a :class:`SpecEnv`
  (eq. 4.13 with the reward 3.10);
* :func:`train_semi`: Algorithm 1 on a :class:`SpecParallelEnv`, one table per agent over (own
  observation, shared automaton state) x own action, each learning from its own reward (4.14);
* :func:`train_centralized`: one table over (joint observation, automaton state) x joint action,
  from the global reward (3.10), when it fits the memory budget.

Table axis order: ``(observation, automaton state, action)``; joint observations and actions are
numbered in mixed radix over the agents in ``possible_agents`` order, the first most significant.
Actions are epsilon-greedy with ties among the best broken at random; the step cap is
``hyperparameters.horizon`` (or the environment's own truncation, whichever comes first); a
terminated step does not bootstrap, a truncated one does. Everything random comes from ``seed``:
the table's initial noise, exploration, and the environment's ``reset(seed=seed)`` before the
first episode (later episodes reset without a seed, continuing the environment's stream), so a
seed reproduces a run exactly.

Example:
    >>> import gymnasium as gym
    >>> from learners import Hyperparameters, SpecEnv
    >>> def labelling(observation, info):
    ...     return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in (5, 7, 11, 12) else -1.0}
    >>> env = SpecEnv(gym.make("FrozenLake-v1", is_slippery=False), "F goal & G !hole", labelling, reward="sparse")
    >>> hp = Hyperparameters(episodes=300, horizon=100, epsilon_schedule="linear", epsilon_rate=None,
    ...                      epsilon_decay_episodes=240)
    >>> result = train_q(env, seed=0, hyperparameters=hp)
    >>> result.tables[0].shape, evaluate_policy(env, result.policy(), episodes=1, seed=0).steps.tolist()
    ((16, 3, 4), [6])
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from learners.envs.keys import AUTOMATON, OBSERVATION
from learners.envs.spaces import SpaceIndex, space_index
from learners.envs.spec_env import SpecEnv
from learners.envs.spec_parallel import SpecParallelEnv
from learners.model.settings import Hyperparameters
from tlkit.errors import BudgetExceededError, ScenarioError, SpaceError
from tlkit.units import format_bytes

__all__ = ["EnvTrainingResult", "TablePolicy", "Evaluation", "train_q", "train_semi", "train_centralized",
           "evaluate_policy"]


@dataclass(frozen=True, slots=True)
class TablePolicy:
    """The greedy policy of Q-tables, a callable on the wrapper's observations.

    Single agent: ``policy(observation) -> action``. Several (``agents`` set): ``policy(observations)
    -> actions``, dicts keyed by agent; semi-decentralized, each agent reads only its own
    observation and the automaton state; centralized, the joint observation.
    """

    tables: tuple[np.ndarray, ...]
    observations: tuple[SpaceIndex, ...]
    actions: tuple[SpaceIndex, ...]
    agents: tuple[str, ...] | None = None
    centralized: bool = False

    def __call__(self, observation: Any) -> Any:
        if self.agents is None:
            obs, q = _split(observation)
            row = self.tables[0][self.observations[0].index(obs), q]
            return self.actions[0].value(int(np.argmax(row)))
        if self.centralized:
            joint, q = _joint_index(self.observations, self.agents, observation)
            number = int(np.argmax(self.tables[0][joint, q]))
            return dict(zip(self.agents, _unravel(number, self.actions), strict=True))
        out = {}
        for i, agent in enumerate(self.agents):
            if agent in observation:
                obs, q = _split(observation[agent])
                out[agent] = self.actions[i].value(int(np.argmax(self.tables[i][self.observations[i].index(obs), q])))
        return out


@dataclass(frozen=True, slots=True)
class EnvTrainingResult:
    """One training run.

    Attributes:
        algo: ``q``, ``semi`` or ``centralized``.
        seed: the run's seed.
        tables: one ``(n_observations, n_automaton_states, n_actions)`` float64 table per agent
            (semi), or one (q, centralized).
        episode_returns: ``(episodes, k)`` undiscounted return of each agent's own reward (k
            agents, semi) or of the reward learned from (k = 1).
        episode_steps: ``(episodes,)`` environment steps.
        accepted: ``(episodes,)`` the automaton accepted at the episode's end.
        hyperparameters: the settings used.
        seconds: wall-clock time of training.
    """

    algo: str
    seed: int
    tables: tuple[np.ndarray, ...]
    episode_returns: np.ndarray
    episode_steps: np.ndarray
    accepted: np.ndarray
    hyperparameters: Hyperparameters
    seconds: float
    _policy: TablePolicy

    @property
    def env_steps(self) -> int:
        return int(self.episode_steps.sum())

    @property
    def steps_per_second(self) -> float:
        return self.env_steps / self.seconds if self.seconds > 0 else 0.0

    def policy(self) -> TablePolicy:
        """The greedy policy of the learned tables."""
        return self._policy


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Episodes of a policy: ``accepted (episodes,)``, ``steps (episodes,)``; ``success_rate`` their mean."""

    accepted: np.ndarray
    steps: np.ndarray

    @property
    def success_rate(self) -> float:
        return float(self.accepted.mean())


def _split(observation: Any) -> tuple[Any, int]:
    if isinstance(observation, Mapping):
        return observation[OBSERVATION], int(observation[AUTOMATON])
    return observation[0], int(observation[1])


def _joint_index(indices: tuple[SpaceIndex, ...], agents: tuple[str, ...], observations: Mapping) -> tuple[int, int]:
    joint, q = 0, 0
    for index, agent in zip(indices, agents, strict=True):
        obs, q = _split(observations[agent])
        joint = joint * index.n + index.index(obs)
    return joint, q


def _unravel(number: int, indices: tuple[SpaceIndex, ...]) -> list[Any]:
    out = []
    for index in reversed(indices):
        number, digit = divmod(number, index.n)
        out.append(index.value(digit))
    return out[::-1]


def _inner_space(space: Any) -> Any:
    from gymnasium import spaces

    return space[OBSERVATION] if isinstance(space, spaces.Dict) else space.spaces[0]


def _tables(shapes: list[tuple[int, ...]], hp: Hyperparameters, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    total = 8 * sum(int(np.prod(shape, dtype=object)) for shape in shapes)
    if total > hp.memory_budget:
        listed = " + ".join("x".join(map(str, s)) for s in shapes)
        raise BudgetExceededError(f"the Q-table{'s' if len(shapes) > 1 else ''} ({listed} float64) would take "
                                  f"{format_bytes(total)}, over the memory budget of {format_bytes(hp.memory_budget)}")
    out = []
    for shape in shapes:
        table = np.full(shape, float(hp.q_init))
        if hp.q_init_noise > 0:
            table += rng.uniform(0.0, hp.q_init_noise, size=shape)
        out.append(table)
    return tuple(out)


def _choose(row: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    if rng.random() < epsilon:
        return int(rng.integers(row.shape[0]))
    values = row.tolist()  # a handful of actions: Python lists beat numpy calls here
    best = max(values)
    if values.count(best) == 1:
        return values.index(best)
    return int(rng.choice([a for a, v in enumerate(values) if v == best]))


def _update(table: np.ndarray, s: int, q: int, a: int, reward: float, s2: int, q2: int, done: bool,
            gamma: float, alpha: float) -> None:
    target = reward if done else reward + gamma * max(table[s2, q2].tolist())
    table[s, q, a] += alpha * (target - table[s, q, a])


def _check(env: Any, kind: type, name: str, hp: Hyperparameters) -> None:
    if not isinstance(env, kind):
        raise SpaceError(f"{name} learns over (observation, automaton state): wrap the environment in "
                         f"{kind.__name__} first, found {type(env).__name__}")
    # the grid kernels' options, which these loops do not have: refused rather than ignored
    found = {"crm": hp.crm, "update": hp.update, "exploration": hp.exploration, "trace_decay": hp.trace_decay,
             "keep": hp.keep}
    plain = {"crm": False, "update": "plain", "exploration": "joint", "trace_decay": 0.0, "keep": "last"}
    other = [f"{key} {value!r}" for key, value in found.items() if value != plain[key]]
    if other:
        raise ScenarioError(f"{name} learns with one-step updates of the plain rule, without CRM, every agent "
                            f"exploring, and returns its last table: found {', '.join(other)} (those options are "
                            f"the grid learners')")


def train_q(env: SpecEnv, *, seed: int, hyperparameters: Hyperparameters | None = None) -> EnvTrainingResult:
    """Q-learning over (observation, automaton state) on a :class:`SpecEnv` (reward: eq. 3.10).

    Raises:
        SpaceError: the observation or action space cannot index a table.
        BudgetExceededError: the table would exceed ``hyperparameters.memory_budget``.
        ScenarioError: ``hyperparameters`` asks for CRM, an update rule other than ``plain``, exploration in
            turns, lambda-returns or the best tables kept (the grid learners' options).
    """
    hp = hyperparameters or Hyperparameters()
    _check(env, SpecEnv, "train_q", hp)
    rng = np.random.default_rng(seed)
    obs_index = space_index(_inner_space(env.observation_space))
    act_index = space_index(env.action_space, "action")
    (table,) = _tables([(obs_index.n, env.monitor.n_states, act_index.n)], hp, rng)
    returns, steps, accepted = np.zeros((hp.episodes, 1)), np.zeros(hp.episodes, dtype=np.int64), np.zeros(
        hp.episodes, dtype=bool)
    started = time.perf_counter()
    for episode, (epsilon, alpha) in enumerate(zip(hp.epsilons().tolist(), hp.alphas().tolist(), strict=True)):
        observation, info = env.reset(seed=seed if episode == 0 else None)
        obs, q = _split(observation)
        s = obs_index.index(obs)
        for _ in range(hp.horizon):
            steps[episode] += 1
            a = _choose(table[s, q], epsilon, rng)
            observation, reward, terminated, truncated, info = env.step(act_index.value(a))
            obs, q2 = _split(observation)
            s2 = obs_index.index(obs)
            _update(table, s, q, a, reward, s2, q2, terminated, hp.gamma, alpha)
            returns[episode, 0] += reward
            s, q = s2, q2
            if terminated or truncated:
                break
        accepted[episode] = info["accepting"]
    seconds = time.perf_counter() - started
    policy = TablePolicy((table,), (obs_index,), (act_index,))
    return EnvTrainingResult("q", int(seed), (table,), returns, steps, accepted, hp, seconds, policy)


def _agent_indices(env: SpecParallelEnv) -> tuple[tuple[SpaceIndex, ...], tuple[SpaceIndex, ...]]:
    agents = env.possible_agents
    observations = tuple(space_index(_inner_space(env.observation_space(a)), f"observation of agent {a!r}")
                         for a in agents)
    actions = tuple(space_index(env.action_space(a), f"action of agent {a!r}") for a in agents)
    return observations, actions


def train_semi(env: SpecParallelEnv, *, seed: int, hyperparameters: Hyperparameters | None = None) -> EnvTrainingResult:
    """Semi-decentralized Q-learning (Algorithm 1) on a :class:`SpecParallelEnv`: one table per agent
    over (own observation, automaton state) x own action, each agent learning from its own reward.

    Raises:
        SpaceError: an agent's observation or action space cannot index a table.
        BudgetExceededError: the tables would exceed ``hyperparameters.memory_budget``.
        ScenarioError: ``hyperparameters`` asks for CRM, an update rule other than ``plain``, exploration in
            turns, lambda-returns or the best tables kept (the grid learners' options).
    """
    hp = hyperparameters or Hyperparameters()
    _check(env, SpecParallelEnv, "train_semi", hp)
    rng = np.random.default_rng(seed)
    agents = tuple(env.possible_agents)
    obs_idx, act_idx = _agent_indices(env)
    n_q = env.monitor.n_states
    tables = _tables([(o.n, n_q, a.n) for o, a in zip(obs_idx, act_idx, strict=True)], hp, rng)
    position = {a: i for i, a in enumerate(agents)}
    returns = np.zeros((hp.episodes, len(agents)))
    steps, accepted = np.zeros(hp.episodes, dtype=np.int64), np.zeros(hp.episodes, dtype=bool)
    started = time.perf_counter()
    for episode, (epsilon, alpha) in enumerate(zip(hp.epsilons().tolist(), hp.alphas().tolist(), strict=True)):
        observations, infos = env.reset(seed=seed if episode == 0 else None)
        states = {a: _split(o) for a, o in observations.items()}
        info = next(iter(infos.values()))
        for _ in range(hp.horizon):
            steps[episode] += 1
            chosen = {a: _choose(tables[position[a]][obs_idx[position[a]].index(states[a][0]), states[a][1]],
                                 epsilon, rng) for a in env.agents}
            observations, rewards, terminations, truncations, infos = env.step(
                {a: act_idx[position[a]].value(k) for a, k in chosen.items()})
            for a, k in chosen.items():
                i = position[a]
                if a not in observations:
                    continue
                obs, q2 = _split(observations[a])
                s, q = obs_idx[i].index(states[a][0]), states[a][1]
                _update(tables[i], s, q, k, rewards[a], obs_idx[i].index(obs), q2, terminations[a], hp.gamma, alpha)
                returns[episode, i] += rewards[a]
                states[a] = (obs, q2)
                info = infos[a]
            if not env.agents:
                break
        accepted[episode] = info["accepting"]
    seconds = time.perf_counter() - started
    policy = TablePolicy(tables, obs_idx, act_idx, agents)
    return EnvTrainingResult("semi", int(seed), tables, returns, steps, accepted, hp, seconds, policy)


def train_centralized(env: SpecParallelEnv, *, seed: int,
                      hyperparameters: Hyperparameters | None = None) -> EnvTrainingResult:
    """Centralized Q-learning (eq. 4.13) on a :class:`SpecParallelEnv` over (joint observation,
    automaton state) x joint action, from the global reward (3.10). An episode ends for learning
    when any agent leaves.

    Raises:
        SpaceError: an agent's observation or action space cannot index a table.
        BudgetExceededError: the joint table would exceed ``hyperparameters.memory_budget``.
        ScenarioError: ``hyperparameters`` asks for CRM, an update rule other than ``plain``, exploration in
            turns, lambda-returns or the best tables kept (the grid learners' options).
    """
    hp = hyperparameters or Hyperparameters()
    _check(env, SpecParallelEnv, "train_centralized", hp)
    rng = np.random.default_rng(seed)
    agents = tuple(env.possible_agents)
    obs_idx, act_idx = _agent_indices(env)
    n_obs = int(np.prod([o.n for o in obs_idx], dtype=object))
    n_act = int(np.prod([a.n for a in act_idx], dtype=object))
    (table,) = _tables([(n_obs, env.monitor.n_states, n_act)], hp, rng)
    returns = np.zeros((hp.episodes, 1))
    steps, accepted = np.zeros(hp.episodes, dtype=np.int64), np.zeros(hp.episodes, dtype=bool)
    started = time.perf_counter()
    for episode, (epsilon, alpha) in enumerate(zip(hp.epsilons().tolist(), hp.alphas().tolist(), strict=True)):
        observations, infos = env.reset(seed=seed if episode == 0 else None)
        s, q = _joint_index(obs_idx, agents, observations)
        info = next(iter(infos.values()))
        for _ in range(hp.horizon):
            steps[episode] += 1
            a = _choose(table[s, q], epsilon, rng)
            observations, rewards, terminations, truncations, infos = env.step(
                dict(zip(agents, _unravel(a, act_idx), strict=True)))
            info = next(iter(infos.values()))
            whole = set(observations) == set(agents)
            s2, q2 = _joint_index(obs_idx, agents, observations) if whole else (s, info[AUTOMATON])
            done = any(terminations.values()) or not whole
            _update(table, s, q, a, info["global_reward"], s2, q2, done, hp.gamma, alpha)
            returns[episode, 0] += info["global_reward"]
            s, q = s2, q2
            if done or not env.agents or len(env.agents) < len(agents):
                break
        accepted[episode] = info["accepting"]
    seconds = time.perf_counter() - started
    policy = TablePolicy((table,), obs_idx, act_idx, agents, centralized=True)
    return EnvTrainingResult("centralized", int(seed), (table,), returns, steps, accepted, hp, seconds, policy)


def evaluate_policy(env: SpecEnv | SpecParallelEnv, policy: Callable[[Any], Any], *, episodes: int, seed: int,
             horizon: int | None = None) -> Evaluation:
    """Run ``policy`` for ``episodes`` episodes (the first reset seeded by ``seed``; ``horizon`` caps
    the steps, besides the environment's own truncation)."""
    accepted, steps = np.zeros(episodes, dtype=bool), np.zeros(episodes, dtype=np.int64)
    multi = isinstance(env, SpecParallelEnv)
    for episode in range(episodes):
        observation, info = env.reset(seed=seed if episode == 0 else None)
        info = next(iter(info.values())) if multi else info
        t = 0
        while horizon is None or t < horizon:
            out = env.step(policy(observation))
            observation, info, t = out[0], out[4], t + 1
            if isinstance(env, SpecParallelEnv):  # multi
                info = next(iter(info.values()))
                if not env.agents:
                    break
            elif out[2] or out[3]:
                break
        accepted[episode], steps[episode] = info["accepting"], t
    return Evaluation(accepted, steps)
