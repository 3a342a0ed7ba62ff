"""A spec put on any PettingZoo ``ParallelEnv``: one automaton shared by all agents (paper Definition 6).

Labelling, one of two forms:

* joint (``per_agent=False``): ``labelling(observations, infos) -> {signal: value}`` over the dicts
  the environment returned, so a signal may combine agents (``dmin``, the distance between two of
  them);
* per agent (``per_agent=True``): ``labelling(agent, observation, info) -> {signal: value}`` for each
  agent on its own observation. An atom's robustness is then the max over the agents whose signals
  carry it, and it holds iff it holds for one of them (as on tlkit's grid, paper Problem 5): with
  ``F(d1 < 0.1)`` some agent must come within 0.1; an agent that leaves a signal out cannot serve
  atoms over it. To say that a given agent must, name its signal apart (``d1_a0``).

Rewards, per agent (eq. 4.14): ``r_i = w_i r_g + (1 - w_i) r_{i,l}``. The global reward
``r_g`` (3.10) is the spec's at the new joint step, in any design of
:class:`~learners.SpecEnv`. The local reward ``r_{i,l}`` (3.11) is the same at "the joint state
where only agent i has moved", which a black box can only offer as the combination of agent i's
new signals with every other agent's signals of the step before, so it needs the per-agent
labelling; with a joint labelling the weights must be 1.

Observations are ``{"automaton": q, "observation": o_i}`` per agent (or ``(o_i, q)``); ``infos``
carry the keys of :class:`~learners.SpecEnv` plus ``global_reward`` and, per agent,
``local_reward`` (per-agent labelling) and ``env_reward``. Every agent terminates when the
automaton reaches a terminal state; otherwise agents end as the environment ends them. The
labelling sees, at each step, the agents the environment returned observations for.

Example:
    >>> from learners import GridEnv
    >>> def labelling(agent, observation, info):
    ...     return {"a": 1.0 if observation[0] == 0 else -1.0}
    >>> env = SpecParallelEnv(GridEnv("paper", observation="local"), "F a", labelling, per_agent=True)
    >>> observations, infos = env.reset(seed=0)
    >>> observations["A1"]["automaton"], infos["A1"]["robustness"]
    (np.int64(0), {'a': -1.0})
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from numbers import Real
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from learners.envs.spec_env import check_labelling, spec_info, spec_observation, spec_space
from learners.spec.monitor import SpecMonitor
from learners.spec.rewards import one_moved
from tlkit.errors import LabellingError

if TYPE_CHECKING:
    from automata.fsa import FSA
    from tlkit.formula import Formula

__all__ = ["SpecParallelEnv"]


class SpecParallelEnv(ParallelEnv):
    """PettingZoo wrapper: ``env`` with the automaton of ``spec`` run on ``labelling``'s signals.

    Args:
        env: a PettingZoo ``ParallelEnv``.
        spec: formula text, a :class:`tlkit.Formula` or an :class:`automata.FSA`.
        labelling: joint or per agent (see the module docstring).
        per_agent: which form ``labelling`` takes.
        weights: ``w_i`` of eq. 4.14, one number for all agents or agent -> number, each in [0, 1].
        reward: ``dense``, ``sparse`` or ``indicator`` (eq. 3.10; :data:`learners.model.settings.REWARD_MODES`).
        rho_max: robustness of ``true`` in a progress guard.
        step_cost: ``c >= 0`` subtracted from the spec's reward on every step; a step into the trap, or one
            that ends every agent's episode before acceptance, also pays ``c gamma / (1 - gamma)``.
        shaping: ``none`` or ``automaton`` (potential-based shaping over the automaton state).
        gamma: your learner's discount, used by the shaping term ``gamma Phi(q') - Phi(q)`` and, below 1,
            by what an episode that ends unsatisfied owes, ``step_cost gamma / (1 - gamma)``.
        observation: ``dict`` or ``tuple``.

    Raises:
        LabellingError: a labelling that is not callable, weights below 1 without a per-agent
            labelling, or (on reset and step) a labelling output that is not a mapping of the
            spec's signals to finite numbers.
    """

    def __init__(self, env: ParallelEnv, spec: str | Formula | FSA, labelling: Callable[..., Any], *, per_agent: bool = False,
                 weights: float | Mapping[str, float] = 1.0, reward: str = "dense", rho_max: float = 1.0,
                 step_cost: float = 0.0, shaping: str = "none", gamma: float = 1.0, observation: str = "dict") -> None:
        self.env = env
        self.labelling = check_labelling(labelling, "(agent, observation, info)" if per_agent
                                         else "(observations, infos)")
        self.per_agent = bool(per_agent)
        self.monitor = SpecMonitor.of(spec, reward=reward, rho_max=rho_max, step_cost=step_cost, shaping=shaping,
                                      gamma=gamma)
        self.observation_kind = observation
        spec_space(spaces.Discrete(1), 1, observation)  # checks the kind
        self.possible_agents = list(env.possible_agents)
        #: The monitor's reward design with these weights ``w_i`` (:class:`~learners.spec.rewards.RewardDesign`).
        self.design = self.monitor.design.with_weights(_weights(weights, self.possible_agents))
        self.weights = self.design.weights
        if not self.per_agent and (self.weights < 1).any():
            raise LabellingError("local rewards (eq. 3.11; weights below 1) need the per-agent labelling "
                                 "(per_agent=True): a joint labelling cannot tell one agent's move from the others'")
        self.metadata = dict(getattr(env, "metadata", {}))
        self.render_mode = getattr(env, "render_mode", None)
        self.agents: list[str] = []
        self._spaces: dict[str, spaces.Space] = {}
        self._q: int | None = None
        self._rows: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def unwrapped(self) -> ParallelEnv:
        return self.env.unwrapped

    @property
    def automaton_state(self) -> int | None:
        return self._q

    def observation_space(self, agent: str) -> spaces.Space:
        if agent not in self._spaces:  # PettingZoo wants the same object on every call
            self._spaces[agent] = spec_space(self.env.observation_space(agent), self.monitor.n_states,
                                             self.observation_kind)
        return self._spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.env.action_space(agent)

    def state(self) -> np.ndarray:
        return self.env.state()

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        rho, holds, rows = self._read(observations, infos)
        self._q = self.monitor.start(holds)
        self._rows = rows
        self.agents = [a for a in self.env.agents if a in observations]
        extra = spec_info(self.monitor, int(self.monitor.fsa.initial), self._q, rho, holds)
        return ({a: spec_observation(o, self._q, self.observation_kind) for a, o in observations.items()},
                {a: {**infos.get(a, {}), **extra} for a in observations})

    def step(self, actions: Mapping[str, Any]):
        if self._q is None:
            raise RuntimeError("call reset() before step()")
        observations, env_rewards, terminations, truncations, infos = self.env.step(actions)
        rho, holds, rows = self._read(observations, infos)
        q = self._q
        r_global, self._q = self.monitor.transition(q, rho, holds)
        local = self._local_rewards(q, rows, observations) if self.per_agent else {}
        self._rows = rows
        over = self.monitor.is_terminal(self._q)
        extra = {**spec_info(self.monitor, q, self._q, rho, holds), "global_reward": r_global}
        agents = list(observations)
        index = {a: i for i, a in enumerate(self.possible_agents)}
        rewards, out_infos = {}, {}
        for a in agents:
            r_local = local.get(a, r_global)
            rewards[a] = self.design.agent_reward(index[a], r_global, r_local)
            out_infos[a] = {**infos.get(a, {}), **extra, "env_reward": float(env_rewards.get(a, 0.0))}
            if a in local:
                out_infos[a]["local_reward"] = r_local
        if agents and not (over or self.monitor.accepting[self._q]) and all(terminations.get(a, False) for a in agents):
            owed = self.design.cost_for_ever  # the environment ended the team's episode unsatisfied, as the trap would
            rewards = {a: r - owed for a, r in rewards.items()}
        terms = {a: over or bool(terminations.get(a, False)) for a in agents}
        truncs = {a: bool(truncations.get(a, False)) for a in agents}
        self.agents = [] if over else [a for a in agents if not (terms[a] or truncs[a]) and a in self.env.agents]
        return ({a: spec_observation(observations[a], self._q, self.observation_kind) for a in agents},
                rewards, terms, truncs, out_infos)

    def _read(self, observations: Mapping, infos: Mapping):
        """Atoms ``(rho, holds)`` at the joint step, and per-agent rows ``(n_agents, n_props)`` (or None)."""
        if not self.per_agent:
            rho, holds = self.monitor.read(self.labelling(observations, infos))
            return rho, holds, None
        outputs = {a: self.labelling(a, observations[a], infos.get(a, {})) if a in observations else {}
                   for a in self.possible_agents}
        rows_rho, rows_holds = self.monitor.read_rows(outputs)
        return rows_rho.max(axis=0), rows_holds.any(axis=0), (rows_rho, rows_holds)

    def _local_rewards(self, q: int, rows: tuple[np.ndarray, np.ndarray], present: Mapping) -> dict[str, float]:
        """Eq. 3.11: the global reward where only agent j's signals are new (:func:`~learners.spec.rewards.one_moved`)."""
        new_rho, new_holds = rows
        assert self._rows is not None  # set by reset(), which step() requires
        old_rho, old_holds = self._rows
        rho = one_moved(old_rho, new_rho).max(axis=1)  # (n_j, n_props): the atoms when only agent j moved
        holds = cast(np.ndarray, one_moved(old_holds, new_holds).any(axis=1))
        return {agent: self.monitor.global_reward(q, rho[j], holds[j])
                for j, agent in enumerate(self.possible_agents) if agent in present}


def _weights(weights: float | Mapping[str, float], agents: list[str]) -> np.ndarray:
    if isinstance(weights, Mapping):
        unknown = sorted(set(map(str, weights)) - set(agents))
        missing = [a for a in agents if a not in weights]
        if unknown or missing:
            raise LabellingError(f"weights must give every agent ({', '.join(agents)}), found "
                                 + (f"unknown {', '.join(unknown)}" if unknown else f"none for {missing[0]}"))
        values = [weights[a] for a in agents]
    else:
        values = [weights] * len(agents)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, Real) or not (0 <= v <= 1) or math.isnan(v):
            raise LabellingError(f"a weight w_i (eq. 4.14) must be a number in [0, 1], found {v!r}")
    return np.array(values, dtype=np.float64)
