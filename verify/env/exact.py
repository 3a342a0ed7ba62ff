"""Exact analysis of a user's policy in an environment that exposes its model (``env.unwrapped.P``).

The environment becomes a :class:`learners.model.team.Team` through :mod:`learners.model.toytext` (terminal
states absorbing, exactly as the black-box rollouts hold them), the labelling becomes the team's
robustness table (a labels table as it is; a labelling function asked once per observation,
with an empty ``info``), and the policy becomes ``act(states, q)`` by looking up the action of
each model state's observation (``team.layout.observation``). Then verify's induced chain,
bounded reachability and optimal probability run as for tlkit's own policies
(:func:`verify.verifier.exact_analysis`). An environment whose initial state is random (Taxi)
is analysed from each start state and the results weighted by its initial distribution (the
optimum of every start comes out of one value iteration).

Only single-agent Gymnasium environments have such a model; anything else is refused with an
:class:`~tlkit.errors.EnvError` that says why, before any episode is rolled out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from learners.model.labelling import LabelTable
from learners.model.toytext import has_model, team_from_env
from tlkit.errors import AutomatonTooLargeError, EnvError, ScenarioError
from verify.env.environment import EnvSource, FunctionLabelling, Labelling, TableLabelling
from verify.env.policies import BoundPolicy, discrete_size
from verify.model import TeamModel

__all__ = ["ExactSetup", "exact_setup", "exact_values", "exact_verdict"]

@dataclass(frozen=True, slots=True, eq=False)
class ObservationTablePolicy:
    """``act(states, q)`` on model states: the action table of each state's observation."""

    actions: np.ndarray  # (n_obs, n_q)
    observation: np.ndarray  # (n_states,)

    def act(self, cells: np.ndarray, q: np.ndarray) -> np.ndarray:
        return self.actions[self.observation[cells[:, 0]], q][:, None]


@dataclass(frozen=True, slots=True, eq=False)
class ExactSetup:
    """What the exact analysis needs, checked before the rollouts.

    Attributes:
        models: one model per start state (with its weight in ``weights``).
        policy: the policy on model states.
    """

    models: tuple[TeamModel, ...]
    weights: np.ndarray
    policy: ObservationTablePolicy


def _label_table(labelling: Labelling, n_obs: int) -> Any:
    if labelling.reads_env:
        raise EnvError("--exact asks the labelling once per observation of the model; a labelling that reads the "
                       "environment (an env parameter) cannot be asked without one: verify it statistically")
    if isinstance(labelling, FunctionLabelling) and labelling.form != "single":
        raise EnvError(f"--exact cannot tabulate a labelling of the {labelling.form} form")
    if isinstance(labelling, TableLabelling):
        values = labelling.per_observation("agent")
    elif isinstance(labelling, FunctionLabelling):  # a function of the observation; info is not part of a model
        values = labelling.robustness([{"agent": o} for o in range(n_obs)], [{"agent": {}} for _ in range(n_obs)]).T
    else:
        raise EnvError(f"--exact cannot tabulate a {type(labelling).__name__}")
    return LabelTable(labelling.names, values, (None,) * len(labelling.names))


def _starts(inner: Any, n_obs: int) -> tuple[np.ndarray, np.ndarray]:
    distribution = np.asarray(getattr(inner, "initial_state_distrib", np.zeros(0)), dtype=np.float64).ravel()
    if distribution.size != n_obs or distribution.sum() <= 0:
        raise EnvError(f"--exact needs the initial state: {type(inner).__name__} states no initial_state_distrib "
                       f"over its {n_obs} states")
    support = np.flatnonzero(distribution > 0)
    return support, distribution[support] / distribution[support].sum()


def _restarted(team: Any, start: int) -> Any:
    agent = team.agents[0]
    if agent.start == start:
        return team
    return team.replace(agents=(agent.replace(start=start),))


def exact_setup(source: EnvSource, policy: BoundPolicy, labelling: Labelling, fsa: Any, spec: Any,
                horizon: int) -> ExactSetup:
    """The models and the policy for :func:`exact_verdict`.

    Raises:
        EnvError: no explicit model (a PettingZoo environment, or no ``env.unwrapped.P``).
    """
    if source.kind != "gymnasium":
        raise EnvError(f"--exact needs an explicit model: {source.name} is a PettingZoo environment, which exposes "
                       "none; verify it statistically (without --exact)")
    env = source.instance
    inner = getattr(env, "unwrapped", env)
    if not has_model(env):
        raise EnvError(f"--exact needs an explicit model: {type(inner).__name__} ({source.name}) exposes no "
                       "env.unwrapped.P (the transition lists of Gymnasium's toy_text environments); verify it "
                       "statistically (without --exact)")
    n_obs = discrete_size(env.observation_space, "--exact needs discrete observations; the observation space")
    table = _label_table(labelling, n_obs)
    starts, weights = _starts(inner, n_obs)
    try:
        team = team_from_env(env, table, starts=[int(starts[0])])
    except ScenarioError as error:
        raise EnvError(f"--exact: {error}") from None
    # the start is the only difference: one team, restarted (absorbing copies keep their numbers)
    models = tuple(TeamModel(_restarted(team, int(s)), int(horizon), fsa, spec) for s in starts)
    actions = policy.table("agent", n_obs)
    return ExactSetup(models, weights, ObservationTablePolicy(actions, team.layout.observation))


def exact_values(setup: ExactSetup, settings: Any) -> dict:
    """The exact fields of the verdict (weighted over the start states), computed before any rollout.

    One induced chain per start state; the optimum of every start from one value iteration.

    Raises:
        AutomatonTooLargeError: an induced chain over the limits of ``settings``.
    """
    from verify.optimal import optimal_probabilities
    from verify.verifier import exact_fields

    if len(setup.models) == 1:
        return _observed(exact_fields(setup.models[0], setup.policy, settings), setup, 0.0)
    note = f"averaged over the {len(setup.models)} start states of the environment's initial distribution"
    try:
        starts = np.array([np.asarray(model.team.start) for model in setup.models])
        optimal: float | None = float(np.dot(setup.weights, optimal_probabilities(setup.models[0], starts)))
    except AutomatonTooLargeError as error:
        optimal, note = None, f"{note}; optimal probability skipped: {error}"
    parts = [_observed(exact_fields(model, setup.policy, settings, optimum=(None, None)), setup, float(np.log(w)))
             for model, w in zip(setup.models, setup.weights, strict=True)]
    violations = [p["violation"] for p in parts if p["violation"] is not None]
    return {"violation": max(violations, key=lambda r: r.log_probability, default=None),
            "exact_probability": float(np.dot(setup.weights, [p["exact_probability"] for p in parts])),
            "optimal_probability": optimal, "exact_note": note,
            "chain_states": sum(p["chain_states"] for p in parts),
            "chain_transitions": sum(p["chain_transitions"] for p in parts)}


def _observed(fields: dict, setup: ExactSetup, log_weight: float) -> dict:
    """``fields`` with the violating path in the environment's observations, its probability times its start's."""
    found = fields.get("violation")
    if found is not None:
        cells = np.asarray(found.positions)
        observed = np.where(cells >= 0, setup.policy.observation[np.maximum(cells, 0)], -1)
        first = found.step_probabilities.copy()
        first[0] = float(np.exp(log_weight))
        fields = dict(fields, violation=replace(found, log_probability=found.log_probability + log_weight,
                                                positions=observed, step_probabilities=first))
    return fields


def exact_verdict(setup: ExactSetup, verdict: Any, settings: Any) -> Any:
    """``verdict`` with the exact and optimal probabilities (weighted over the start states)."""
    return replace(verdict, **exact_values(setup, settings))
