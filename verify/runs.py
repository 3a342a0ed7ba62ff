"""Verifying a whole run directory of ``tlkit train``: every seed's policy in one model.

What depends only on the model is computed once for all seeds: the best achievable
probability (a value iteration over the product MDP) and the rollout tables; what depends on
a policy is computed once per seed: its induced chain serves the exact probability and the
PRISM/DRN export alike (:attr:`verify.Verdict.chain`). The work is checked against the
budgets of :class:`verify.Settings` before any of it starts (:mod:`verify.budget`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from verify.budget import check_step_budget
from verify.results import Report
from verify.sources import load_run
from verify.verifier import Settings, exact_fields, make_report, optimum_of, verify_policy

__all__ = ["verify_run"]


def verify_run(path: str | Path, *, scenario: str | None = None, horizon: int | None = None,
               settings: Settings | None = None, seed: int = 0, exact: bool = False, chains: bool = False,
               progress: Any = None) -> Report:
    """Verify every seed's policy of a run directory (or policy file) from ``tlkit train``, as ``tlkit verify RUN``.

    Each seed is rolled out with its own stream of :class:`numpy.random.SeedSequence` ``(seed)``
    (spawned once per seed), so a seed's result does not depend on the others.

    Args:
        path: a run directory or a ``policy.npz``.
        scenario: verify in this scenario (built-in name or TOML file) instead of the policy's own.
        horizon: moves per episode instead of the scenario's step cap.
        settings: episodes, confidence, SPRT, limits (:class:`verify.Settings`; default ``Settings()``).
        seed: the root seed of the rollouts.
        exact: the exact probability of each seed's induced chain and the optimum (also when
            ``settings.exact``).
        chains: keep each seed's induced chain on its verdict (``report.verdicts[i].chain``, for
            :func:`verify.export_prism`), built once whether or not ``exact`` is asked for.
        progress: an object with ``advance(n)`` (e.g. :class:`tlkit.progress.Progress`; its ``total``,
            when it has one, is set to the episodes of all seeds), or None.

    Returns:
        A :class:`verify.Report`: one verdict per seed, their aggregate, the decision;
        ``report.model`` is the model the seeds were verified in.

    Raises:
        PolicyError: no run there, an unreadable policy, or one that does not fit the scenario.
        WorkBudgetError: the rollouts would exceed ``settings.max_steps`` simulated agent-steps.
        AutomatonTooLargeError: an induced chain over ``settings.max_states`` states or
            ``settings.max_transitions`` transitions (before the rollouts).

    Example (a short run of two seeds, trained here, verified exactly):
        >>> import tempfile, learners, verify
        >>> from learners.runs.rundir import train_run
        >>> scratch = tempfile.TemporaryDirectory()
        >>> folder = scratch.name + "/run"
        >>> paper = learners.load_scenario("paper")
        >>> _ = train_run(paper, "centralized", folder, seeds=[0, 1], episodes=1500, interruptible=False)
        >>> report = verify.verify_run(folder, settings=verify.Settings(episodes=200), exact=True)
        >>> [(v.label, v.episodes, v.exact_probability) for v in report.verdicts]
        [('seed 0', 200, 1.0), ('seed 1', 200, 1.0)]
        >>> scratch.cleanup()
    """
    settings = Settings() if settings is None else settings
    settings = replace(settings, exact=bool(exact or settings.exact))
    run = load_run(path, scenario=scenario, horizon=horizon)
    model = run.model
    check_step_budget(settings, seeds=len(run.policies), horizon=model.horizon, agents=len(model.team.state_shape))
    if progress is not None and hasattr(progress, "total"):
        progress.total = max(1, settings.episodes * len(run.policies))
    best = optimum_of(model) if settings.exact else None  # the model's: once for every seed
    # every seed's chain before any rollout: a chain over the limits is refused before the long part
    prepared = [exact_fields(model, policy, settings, optimum=best, keep_chain=chains) if settings.exact or chains
             else {} for _, policy in run.policies]
    rollouts = replace(settings, exact=False)
    verdicts = []
    for (label, policy), child, fields in zip(run.policies, np.random.SeedSequence(seed).spawn(len(run.policies)),
                                              prepared, strict=True):
        verdict = verify_policy(model, policy, np.random.default_rng(child), rollouts, label=label, progress=progress)
        verdicts.append(replace(verdict, **fields))
    extra = dict(run.info, seed=seed, episodes_requested=settings.episodes,
                 propositions=dict(getattr(model.fsa, "propositions", {}) or {}))
    report = make_report(run.spec_text, str(path), tuple(verdicts), settings, extra, fsa=model.fsa,
                         origin=run.info.get("automaton_file"))
    return replace(report, model=model)
