"""Where the policies and the model of ``tlkit verify RUNDIR|POLICY`` come from: the learners package.

The policies and the model come from :mod:`learners.model` (``load_policy``, ``load_scenario``,
``make_game`` and the team of :mod:`learners.model.team`), the one subpackage of learners verify
imports; everything else in verify sees the :class:`~verify.model.Model`
and :class:`~verify.model.Policy` protocols. The model is a
:class:`~verify.model.TeamModel` over the scenario's team.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from learners.model.game import make_game
from learners.model.policy import load_policy
from learners.model.scenario import load_scenario
from tlkit.errors import InvalidAutomatonError, PolicyError
from tlkit.formula import Formula
from tlkit.parser import parse
from tlkit.printer import to_text
from verify.model import TeamModel
from verify.spec import over_propositions, spec_of

__all__ = ["Run", "load_run", "scenario_model"]


@dataclass(frozen=True, slots=True)
class Run:
    """What to verify: one model and one policy per seed.

    Attributes:
        model: the model every policy runs in.
        policies: ``(label, policy)`` per seed.
        spec_text: the spec as text.
        info: facts recorded in the report (scenario, automaton hash, algorithm, ...).
    """

    model: TeamModel
    policies: tuple[tuple[str, Any], ...]
    spec_text: str
    info: dict


def _spec(scenario, fsa) -> Formula:
    """The spec over the automaton's propositions: the formula the automaton was compiled from."""
    try:
        spec = spec_of(fsa)
    except InvalidAutomatonError:
        text = getattr(scenario, "spec", None)
        if not isinstance(text, str):
            raise PolicyError("neither the scenario nor its automaton gives the spec as a formula") from None
        spec = parse(text)
    return over_propositions(spec, fsa)


def scenario_model(scenario, horizon: int | None = None) -> TeamModel:
    """The model of a learners scenario (grid or env): its team, its step cap (or ``horizon``), its automaton and spec.

    The team's ``layout`` (a grid's geometry and sites) goes to the figures and reports.
    """
    game = make_game(scenario)
    return TeamModel(game.team, int(scenario.horizon if horizon is None else horizon), game.fsa,
                     _spec(scenario, game.fsa))


def _check_match(policy, model: TeamModel, where: str) -> None:
    expected = getattr(model.fsa, "content_hash", None)
    found = getattr(policy, "fsa_hash", None)
    if expected is not None and found is not None and found != expected:
        raise PolicyError(f"{where} was trained for automaton {str(found)[:12]}, but the scenario's is {str(expected)[:12]}")
    # Every state (all agents in their k-th at once) in every automaton state: a policy made for
    # a smaller grid or automaton fails here, with a message, rather than halfway through.
    shape, n_q = np.asarray(model.team.state_shape, dtype=np.int64), int(model.fsa.n_states)
    n_agents = shape.size
    k = np.repeat(np.arange(int(shape.max()), dtype=np.int64), n_q)
    cells = np.minimum(k[:, None], shape[None, :] - 1)
    q = np.tile(np.arange(n_q, dtype=np.int64), int(shape.max()))
    try:
        actions = np.asarray(policy.act(cells, q))
    except (IndexError, ValueError) as error:  # the policy's own complaint about a cell or state it lacks
        raise PolicyError(f"{where} does not fit the scenario: {error}") from error
    if actions.ndim != 2 or actions.shape[1] != n_agents:
        raise PolicyError(f"{where} acts for {actions.shape[-1] if actions.ndim else 0} agents, the scenario has {n_agents}")


def _seed_count(policy) -> int:
    for attribute in ("n_seeds", "seeds"):
        value = getattr(policy, attribute, None)
        if value is not None:
            return int(value) if isinstance(value, int | np.integer) else len(value)
    return 1


def load_run(target: str | Path, *, scenario: str | None = None, horizon: int | None = None) -> Run:
    """Load every seed's policy of ``target`` and the model to verify them in.

    Args:
        target: a run directory or policy file from ``tlkit train``.
        scenario: verify in this scenario (name or TOML file) instead of the policy's own.
        horizon: moves per episode instead of the scenario's step cap.

    Raises:
        PolicyError: unreadable policy, or one that does not match the scenario.
    """
    target = Path(target)
    if not target.exists():
        raise PolicyError(f"no run directory or policy file at {str(target)!r}")
    first = load_policy(target, seed_index=0)
    chosen = load_scenario(scenario) if scenario is not None else first.scenario
    model = scenario_model(chosen, horizon)
    policies = [first] + [load_policy(target, seed_index=i) for i in range(1, _seed_count(first))]
    seeds = getattr(first, "seeds", None)
    labels = [f"seed {s}" for s in seeds] if isinstance(seeds, list | tuple) and len(seeds) == len(policies) else \
        [f"seed {i}" for i in range(len(policies))]
    for label, policy in zip(labels, policies, strict=True):
        _check_match(policy, model, f"the policy ({label})")
    info = {"scenario": getattr(chosen, "name", scenario), "algo": getattr(first, "algo", None),
            "automaton_hash": getattr(model.fsa, "content_hash", None), "horizon": model.horizon,
            "slip": getattr(chosen, "slip", None), "automaton_file": getattr(chosen, "spec_file", None)}
    return Run(model, tuple(zip(labels, policies, strict=True)), to_text(model.spec), info)
