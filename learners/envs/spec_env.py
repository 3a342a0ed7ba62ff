"""A spec put on any Gymnasium environment: the FSA-augmented MDP as a wrapper (paper Definition 6).

The user brings an environment and a labelling function ``(observation, info) -> {signal: value}``
that names what the spec talks about; :class:`SpecEnv` runs the spec's automaton on it
(:mod:`learners.spec.monitor`: a proposition holds iff its signal is > 0, a predicate such as
``x >= 0.5`` iff its comparison does) and returns

* observations ``{"automaton": q, "observation": o}`` in a ``Dict`` space, the automaton state a
  ``Discrete(n_states)`` (``observation="tuple"``: ``(o, q)`` in a ``Tuple`` space);
* rewards of eq. 3.10 in ``reward``, the designs of :mod:`learners.spec.rewards`: ``dense``, the
  robustness of the progress guard ``D_phi^q`` at the new step; ``sparse``, the drop in the
  automaton's level (its distance to acceptance) when it advances to a non-trap state;
  ``indicator``, 1 on such an advance; optionally minus a ``step_cost`` and plus potential-based
  ``shaping`` over the automaton state;
* in ``info``, beside the environment's own keys: ``automaton`` (the state after the step;
  :data:`learners.envs.keys.AUTOMATON`, the key every environment face uses),
  ``valuation`` (the texts of the atoms that hold), ``robustness`` (atom text -> value),
  ``accepting`` (whether the word so far satisfies the spec), ``guard_robustness`` (the dense
  reward, in either mode) and, after a step, ``env_reward`` (the environment's own reward).

The automaton reads the reset observation too: an episode starts in ``delta(q0, L(o_0))``. It
terminates as the product does: in the trap, or in an accepting state when accepting states are
absorbing (co-safe specs such as ``F a & F b``); any other automaton runs until the environment
ends the episode. Should a reset land in such a terminal state already, the next step ends the
episode with reward 0.

Example:
    >>> import gymnasium as gym
    >>> holes = {5, 7, 11, 12}
    >>> def labelling(observation, info):
    ...     return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in holes else -1.0}
    >>> env = SpecEnv(gym.make("FrozenLake-v1", is_slippery=False), "F goal & G !hole", labelling)
    >>> observation, info = env.reset(seed=0)
    >>> observation, info["valuation"]
    ({'automaton': np.int64(0), 'observation': 0}, ())
    >>> observation, reward, terminated, truncated, info = env.step(1)  # down, onto cell 4
    >>> reward, terminated, info["robustness"]
    (-1.0, False, {'goal': -1.0, 'hole': -1.0})
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from learners.envs.keys import AUTOMATON, OBSERVATION
from learners.spec.monitor import Holds, Rhos, SpecMonitor
from tlkit.errors import LabellingError

if TYPE_CHECKING:
    from automata.fsa import FSA
    from tlkit.formula import Formula

__all__ = ["SpecEnv", "OBSERVATION_KINDS", "spec_space", "spec_info"]

#: How the automaton state joins the observation.
OBSERVATION_KINDS = ("dict", "tuple")


def spec_space(inner: spaces.Space, n_states: int, kind: str) -> spaces.Space:
    """The observation space of an environment's observation beside the automaton state."""
    if kind not in OBSERVATION_KINDS:
        raise ValueError(f"observation must be one of {', '.join(OBSERVATION_KINDS)}, found {kind!r}")
    automaton = spaces.Discrete(n_states)
    if kind == "dict":
        return spaces.Dict({OBSERVATION: inner, AUTOMATON: automaton})
    return spaces.Tuple((inner, automaton))


def spec_observation(observation: Any, q: int, kind: str) -> Any:
    if kind == "dict":
        return {AUTOMATON: np.int64(q), OBSERVATION: observation}
    return (observation, np.int64(q))


def spec_info(monitor: SpecMonitor, q_before: int, q: int, rho: Rhos, holds: Holds) -> dict[str, Any]:
    """The keys the wrappers add to ``info`` (see the module docstring)."""
    texts = monitor.texts
    return {AUTOMATON: q, "valuation": tuple(t for t, h in zip(texts, holds, strict=True) if h),
            "robustness": {t: float(r) for t, r in zip(texts, rho, strict=True)},
            "accepting": bool(monitor.accepting[q]), "guard_robustness": monitor.guard_robustness(q_before, rho)}


def check_labelling(labelling: object, expected: str) -> Callable:
    if not callable(labelling):
        raise LabellingError(f"the labelling must be a function {expected} -> {{signal: value}}, "
                             f"found {type(labelling).__name__}")
    return labelling


class SpecEnv(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Gymnasium wrapper: ``env`` with the automaton of ``spec`` run on ``labelling``'s signals.

    Args:
        env: any Gymnasium environment.
        spec: formula text, a :class:`tlkit.Formula` or an :class:`automata.FSA`.
        labelling: ``(observation, info) -> {signal: value}``, values finite real numbers; it
            must give every signal the spec reads (others are ignored).
        reward: ``dense``, ``sparse`` or ``indicator`` (eq. 3.10; :data:`learners.model.settings.REWARD_MODES`).
        rho_max: robustness of ``true`` in a progress guard.
        step_cost: ``c >= 0`` subtracted from the spec's reward on every step; a step into the trap, or one
            the environment ends before acceptance, also pays ``c gamma / (1 - gamma)``.
        shaping: ``none`` or ``automaton`` (potential-based shaping over the automaton state).
        gamma: your learner's discount, used by the shaping term ``gamma Phi(q') - Phi(q)`` and, below 1,
            by what an episode that ends unsatisfied owes, ``step_cost gamma / (1 - gamma)``.
        observation: ``dict`` or ``tuple`` (see the module docstring).

    Raises:
        LabellingError: ``labelling`` is not callable, or (on reset and step) returns a
            non-mapping, lacks a signal, or gives a value that is not a finite number.
    """

    def __init__(self, env: gym.Env, spec: str | Formula | FSA, labelling: Callable[[Any, dict], Any], *,
                 reward: str = "dense", rho_max: float = 1.0, step_cost: float = 0.0, shaping: str = "none",
                 gamma: float = 1.0, observation: str = "dict") -> None:
        # What gymnasium.make needs to rebuild this wrapper (env.spec); kept as given, not deep-copied as
        # RecordConstructorArgs would: an FSA holds read-only mappings, and it is immutable anyway.
        self._saved_kwargs = {"spec": spec, "labelling": labelling, "reward": reward, "rho_max": rho_max,
                              "step_cost": step_cost, "shaping": shaping, "gamma": gamma, "observation": observation}
        gym.Wrapper.__init__(self, env)
        self.labelling = check_labelling(labelling, "(observation, info)")
        self.monitor = SpecMonitor.of(spec, reward=reward, rho_max=rho_max, step_cost=step_cost, shaping=shaping,
                                      gamma=gamma)
        self.observation_kind = observation
        self.observation_space = spec_space(env.observation_space, self.monitor.n_states, observation)
        self._q: int | None = None

    @property
    def automaton_state(self) -> int | None:
        """The automaton state now (None before the first reset)."""
        return self._q

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        rho, holds = self.monitor.read_one(self.labelling(observation, info))
        self._q = self.monitor.start(holds)
        info = {**info, **spec_info(self.monitor, self.fsa_initial, self._q, rho, holds)}
        return spec_observation(observation, self._q, self.observation_kind), info

    @property
    def fsa_initial(self) -> int:
        return int(self.monitor.fsa.initial)

    def step(self, action: Any):
        if self._q is None:
            raise ResetNeeded("call reset() before step()")
        observation, env_reward, terminated, truncated, info = self.env.step(action)
        rho, holds = self.monitor.read_one(self.labelling(observation, info))
        q = self._q
        reward, self._q = self.monitor.transition(q, rho, holds)
        info = {**info, **spec_info(self.monitor, q, self._q, rho, holds), "env_reward": float(env_reward)}
        if terminated and not (self.monitor.is_terminal(self._q) or self.monitor.accepting[self._q]):
            reward -= self.monitor.design.cost_for_ever  # ended unsatisfied by the environment, as in the trap
        terminated = bool(terminated) or self.monitor.is_terminal(self._q)
        return spec_observation(observation, self._q, self.observation_kind), reward, terminated, bool(truncated), info
