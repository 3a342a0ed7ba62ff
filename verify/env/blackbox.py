"""Rollouts of a user's policy in a user's environment, stepped as a black box.

Episodes run in lockstep over copies of the environment (as many as
:attr:`EnvRunner.copies`, when the environment can be made again): at each step every live
episode's policy is asked for its action, its environment steps, and the labelling of the whole
batch gives the propositions' robustness in one call, from which the automaton advances
(:mod:`verify.model` states the trace conventions). The result is a
:class:`verify.rollout.Rollouts`, judged by :func:`verify.verifier.verify_rollouts` exactly as the
model's own rollouts are.

Episode ends, matching the explicit model of :mod:`learners.model.toytext`:

* the automaton reaches a sink (accepting or trap): nothing can change the verdict; the trace
  ends there, as in :func:`verify.rollout.simulate`;
* the environment *terminates*: its last state is absorbing; the trace holds that position
  (its labels repeat, the automaton keeps reading them) up to the horizon;
* the environment *truncates* (a time limit): the trace ends at that position;
* ``horizon`` moves were made.

Each episode's environment is reset with a seed drawn from the rollouts' generator, so an
episode's trace depends only on that seed (and the policy), not on the batch it ran in.

What is recorded, to replay an episode (:class:`verify.rollout.Rollouts`): ``seeds`` (the seed of
each episode's ``env.reset(seed=...)``), ``actions`` (the joint action of every move, agents in
:attr:`EnvRunner.agents` order) and ``automaton`` (the automaton state after each position). The
kept traces carry them into ``failures.json`` (``seed``; per step ``automaton_id`` and ``action``,
:class:`verify.results.TraceRecord`), and ``traces.csv`` has every trace's ``seed``. Re-running
an episode is: make the environment as the report's settings say (``env``, ``env_args``), reset
it with the seed, and step it with the recorded actions; the same policy gives the same actions.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

import automata
from tlkit.errors import EnvError
from tlkit.parser import parse
from tlkit.printer import to_text
from verify.budget import check_step_budget
from verify.env.environment import (
    EnvSource,
    Labelling,
    Stepper,
    _call,
    env_source,
    labelling_of,
    source_of,
    step_limit,
    stepper,
    with_args,
)
from verify.env.policies import DEFAULT_TIMEOUT, BoundPolicy, as_policy, bind
from verify.model import check_automaton, sink_states
from verify.rollout import Rollouts
from verify.spec import Valuations, over_propositions

__all__ = ["EnvRunner", "DEFAULT_COPIES", "verify_env"]

#: Environment copies stepped in lockstep (when the environment can be made again).
DEFAULT_COPIES = 32


@dataclass(eq=False)
class EnvRunner:
    """Rolls out ``policy`` in copies of ``source`` with ``labelling`` and the automaton ``fsa``.

    Attributes:
        truncated: episodes the environment truncated before the horizon (so far).
        terminated: episodes the environment terminated before the horizon.
    """

    source: EnvSource
    policy: BoundPolicy
    labelling: Labelling
    fsa: Any
    horizon: int
    copies: int = DEFAULT_COPIES
    truncated: int = 0
    terminated: int = 0
    steps: int = 0
    progress: Any = None  # advanced as episodes end
    _envs: list[Stepper] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.table = check_automaton(self.fsa)
        self._valuation = Valuations(self.fsa)
        self.sink = sink_states(self.table)
        self.initial = int(self.fsa.initial)
        self._envs = [stepper(self.source, 0)]
        self.agents = self._envs[0].agents
        from gymnasium import spaces

        self.discrete = all(isinstance(s, spaces.Discrete) for s in self._envs[0].observation_spaces.values())
        self.discrete_actions = all(isinstance(s, spaces.Discrete) for s in self._envs[0].action_spaces.values())
        self._column = {a: i for i, a in enumerate(self.agents)}

    def _copies(self, wanted: int) -> list[Stepper]:
        given = 1 + len(self.source.copies)
        limit = max(1, int(self.copies)) if self.source.make is not None else min(given, max(1, int(self.copies)))
        while len(self._envs) < min(wanted, limit):
            self._envs.append(stepper(self.source, len(self._envs)))
        return self._envs[:min(wanted, limit)]

    def __call__(self, count: int, rng: np.random.Generator) -> Rollouts:
        """``count`` episodes (see the module docstring)."""
        seeds = rng.integers(0, 2**31 - 1, size=int(count)).astype(np.int64)
        return self._run(self._copies(count), seeds)

    def _run(self, envs: list[Stepper], seeds: np.ndarray) -> Rollouts:
        """Episode ``e`` is reset with ``seeds[e]``; a copy whose episode ends starts the next one at once,
        so every step asks the policy for all the copies' agents together."""
        n, horizon, width = int(seeds.size), int(self.horizon), len(self.agents)
        rho = np.empty((n, horizon + 1, len(self.fsa.proposition_names)))
        q = np.empty((n, horizon + 1), dtype=np.int64)
        valuations = np.empty((n, horizon + 1), dtype=np.int64)
        cells = np.zeros((n, horizon + 1, width), dtype=np.int64) if self.discrete else None
        actions = np.full((n, horizon, width), -1, dtype=np.int64) if self.discrete_actions else \
            np.full((n, horizon, width), None, dtype=object)
        lengths = np.full(n, horizon + 1, dtype=np.int64)
        episode = [-1] * len(envs)  # the episode each copy runs, -1 when free
        clock = [0] * len(envs)  # its position
        observations: list[Any] = [None] * len(envs)
        infos: list[Any] = [None] * len(envs)
        arrays = (rho, q, valuations) + ((cells,) if cells is not None else ())

        def finish(e: int, t: int) -> None:
            lengths[e] = t + 1
            for array in arrays:
                array[e, t + 1:] = array[e, t]  # nobody moves after position t: the trace holds it

        def hold(e: int, t: int) -> None:
            """The environment terminated at position t: its last state is absorbing, the automaton reads it on."""
            for array in arrays:
                array[e, t + 1:] = array[e, t]
            for u in range(t + 1, horizon + 1):
                q[e, u] = self.table[q[e, u - 1], valuations[e, t]]
                if self.sink[q[e, u]]:
                    lengths[e] = u + 1
                    q[e, u + 1:] = q[e, u]
                    return
                if q[e, u] == q[e, u - 1]:  # the same letter again: the automaton stays for good
                    q[e, u + 1:] = q[e, u]
                    break
            lengths[e] = horizon + 1

        def label(copies: list[int], t: list[int]) -> None:
            es = [episode[c] for c in copies]
            rows = self.labelling.robustness([observations[c] for c in copies], [infos[c] for c in copies],
                                             [envs[c].env for c in copies])
            rho[es, t] = rows
            valuations[es, t] = self._valuation(rows)
            if cells is not None:
                cells[es, t] = self._cells([observations[c] for c in copies])

        started = 0
        while True:
            free = [c for c in range(len(envs)) if episode[c] < 0]
            while free and started < n:
                fresh = free[:n - started]
                for c in fresh:
                    episode[c], clock[c] = started, 0
                    observations[c], infos[c] = envs[c].reset(int(seeds[started]))
                    started += 1
                label(fresh, [0] * len(fresh))
                es = [episode[c] for c in fresh]
                q[es, 0] = self.table[self.initial, valuations[es, 0]]
                free = []
                for c in fresh:
                    if self.sink[q[episode[c], 0]]:
                        finish(episode[c], 0)
                        episode[c] = -1
                        free.append(c)
                        self._ended(1)
            active = [c for c in range(len(envs)) if episode[c] >= 0]
            if not active:
                break
            asked = [(c, a) for c in active for a in envs[c].live]  # every live agent of every copy: one batch
            chosen = self.policy.act_many([a for _, a in asked], [observations[c][a] for c, a in asked],
                                          np.array([q[episode[c], clock[c]] for c, _ in asked], dtype=np.int64))
            joints: dict[int, dict[str, Any]] = {c: {} for c in active}
            for (c, agent), action in zip(asked, chosen, strict=True):
                joints[c][agent] = action
                actions[episode[c], clock[c], self._column[agent]] = action
            ends = {}
            for c in active:
                observations[c], infos[c], terminated, truncated = envs[c].step(joints[c])
                self.steps += 1
                ends[c] = "terminated" if terminated else "truncated" if truncated else None
            label(active, [clock[c] + 1 for c in active])
            for c in active:
                e, t = episode[c], clock[c] + 1
                q[e, t] = self.table[q[e, t - 1], valuations[e, t]]
                clock[c] = t
                if self.sink[q[e, t]]:
                    finish(e, t)
                elif ends[c] == "truncated":
                    self.truncated += t < horizon
                    finish(e, t)
                elif ends[c] == "terminated":
                    self.terminated += t < horizon
                    hold(e, t)
                elif t == horizon:
                    finish(e, t)
                else:
                    continue
                episode[c] = -1
                self._ended(1)
        return Rollouts(cells, q, valuations, rho, lengths, seeds=seeds, actions=actions)

    def _ended(self, count: int) -> None:
        if self.progress is not None:  # advanced as episodes end: a long batch is not silent
            self.progress.advance(count)

    def _cells(self, observations: list[dict]) -> np.ndarray:
        """Discrete observations ``(B, n_agents)``; -1 for an agent the environment no longer shows."""
        return np.array([[int(obs[a]) if a in obs else -1 for a in self.agents] for obs in observations],
                        dtype=np.int64)



def _source(env: Any, env_args: dict | None) -> EnvSource:
    if isinstance(env, str):
        return env_source(env, env_args)
    if hasattr(env, "step") or hasattr(env, "possible_agents"):
        if env_args:
            raise EnvError("env_args need an environment name or a function that makes the environment")
        return source_of(type(getattr(env, "unwrapped", env)).__name__, None, {}, env)
    if callable(env):
        name = getattr(env, "__name__", type(env).__name__)
        return source_of(name, env, dict(env_args or {}), _call(env, dict(env_args or {}), name))
    raise EnvError(f"an environment, a function making one, or a name is expected, found {type(env).__name__}")


def _spec(spec: Any) -> tuple[Any, Any]:
    """``(formula, automaton)`` from a formula text, a formula or an automaton."""
    return automata.load_spec(parse(spec) if isinstance(spec, str) else spec)  # text: a formula, never a file


def _horizon(source: EnvSource, horizon: int | None) -> tuple[EnvSource, int]:
    """The horizon (default: the environment's step limit, :func:`step_limit`), and a source whose
    limit is no shorter (made again with the limit raised to the horizon, when it can be)."""
    limit, argument = step_limit(source.instance, source.kind)
    if horizon is None:
        if limit is None:
            raise EnvError(f"{source.name} states no step limit (no TimeLimit, max_cycles or max_steps): give the "
                           "horizon (moves per episode, --horizon H)")
        return source, int(limit)
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise EnvError(f"the horizon must be a positive integer, found {horizon!r}")
    if limit is not None and argument is not None and limit < horizon:
        # the environment's own limit would truncate first: make it with one as long as the horizon
        try:
            longer = with_args(source, **{argument: int(horizon)})
        except EnvError:  # it takes no such argument: its episodes are cut at its limit (counted as truncated)
            longer = None
        if longer is not None:
            return longer, int(horizon)
    return source, int(horizon)


def verify_env(env: Any, policy: Any, spec: Any, labelling: Any, *, episodes: int = 1000, seed: int = 0,
               horizon: int | None = None, exact: bool = False, settings: Any = None, env_args: dict | None = None,
               copies: int = DEFAULT_COPIES, label: str = "policy", progress: Any = None,
               policy_timeout: float | None = DEFAULT_TIMEOUT) -> Any:
    """Verify a policy in a Gymnasium or PettingZoo environment against a spec.

    Args:
        env: an environment object (a vector environment's copies are stepped side by side; an AEC
            environment is converted), a function (or class) making one, or a name
            (``"gymnasium:FrozenLake-v1"``, ``"pettingzoo:mpe2.simple_spread_v4"``; see :mod:`verify.env.environment`).
        policy: see :mod:`verify.env.policies` (a callable, a batched callable, per-agent callables, a
            Stable-Baselines3 model or :class:`~verify.env.policies.SB3Policy`, an
            :class:`~verify.env.policies.OnnxPolicy`, an action table).
        spec: a formula text, a :class:`tlkit.Formula` or an automaton.
        labelling: a labels table (file, ``[labels]`` mapping or LabelTable) or a labelling function
            (``(observation, info)``, per agent ``(agent, observation, info)``, and an ``env`` parameter
            to read the environment; :mod:`verify.env.environment`).
        episodes: episodes to roll out (``settings.episodes`` when ``settings`` is given).
        seed: the seed of the episodes' environment seeds.
        horizon: moves per episode (default: the environment's step limit).
        exact: also the exact and optimal probability on the explicit model (``env.unwrapped.P``).
        settings: a :class:`verify.Settings` (confidence, SPRT, ...); its ``exact`` is or'ed with ``exact``.
        env_args: keyword arguments for making the environment.
        copies: environment copies stepped in lockstep.
        label: the verdict's name.
        progress: an object with ``advance(n)`` (e.g. :class:`tlkit.progress.Progress`), or None.
        policy_timeout: seconds one call of the policy may take (None: no limit).

    Returns:
        A :class:`verify.Report` (``report.holds``, ``report.aggregate.probability``, ``.ci``,
        ``.exact_probability``, ``.traces.robustness`` per episode).

    Raises:
        EnvError, PolicyError, LabellingError, SpaceError, ImportTargetError: bad input, one line each
            (the user's code failing, calling ``sys.exit`` or, for the policy, not returning in time included).
        WorkBudgetError: the episodes would take more than ``settings.max_steps`` agent-steps
            (default 10^8, :mod:`verify.budget`), checked before any step.
        AutomatonTooLargeError: with ``exact``, an induced chain over the limits (before any episode).
    """
    from verify.env.exact import exact_setup, exact_values
    from verify.verifier import Settings, make_report, verify_rollouts

    settings = settings if settings is not None else Settings(episodes=episodes, batch=1024)
    settings = replace(settings, exact=bool(exact or settings.exact))
    formula, fsa = _spec(spec)
    source, horizon = _horizon(_source(env, env_args), horizon)
    first = stepper(source, 0)
    bound = bind(as_policy(policy), first.observation_spaces, first.action_spaces, int(fsa.n_states),
                 timeout=policy_timeout)
    labels = labelling_of(labelling, fsa, first)
    over = over_propositions(formula, fsa)
    check_step_budget(settings, seeds=1, horizon=horizon, agents=len(first.agents), env=True)
    setup = exact_setup(source, bound, labels, fsa, over, horizon) if settings.exact else None
    fields = exact_values(setup, settings) if setup is not None else {}  # a chain over the limits: refused now
    runner = EnvRunner(source, bound, labels, fsa, horizon, copies, progress=progress)
    verdict = verify_rollouts(runner, fsa, over, horizon, np.random.default_rng(seed), settings, label=label)
    verdict = replace(verdict, **fields)
    extra = {"env": source.name, "env_args": {k: v for k, v in source.args.items()}, "env_kind": source.kind,
             "agents": list(runner.agents), "seed": int(seed), "horizon": horizon,
             "episodes_requested": settings.episodes, "env_steps": runner.steps,
             "terminated_early": runner.terminated, "truncated_early": runner.truncated,
             "automaton_hash": getattr(fsa, "content_hash", None), "automaton_states": int(fsa.n_states),
             "propositions": dict(getattr(fsa, "propositions", {}) or {})}
    return make_report(to_text(formula), source.name, (verdict,), settings, extra, fsa=fsa)
