"""verify: evidence that a policy (or a set of traces) satisfies a specification.

:func:`verify_run` verifies a run directory of ``tlkit train`` with all its seeds, as
``tlkit verify RUN`` does (the command calls it).
Rollouts and trace checks (automaton verdict, robustness, their agreement), the
satisfaction probability with a Clopper–Pearson interval, Wald's sequential test, the
exact probability on the induced product chain and the best achievable one, exports for
PRISM and Storm, and reports — for tlkit's own policies and for any policy in a user's
Gymnasium or PettingZoo environment (:func:`verify_env`). Names load on first use, so ``tlkit verify --help`` stays
fast.

A model is a team (:class:`learners.model.team.Team`: per-agent sparse MDPs and the robustness
of each proposition), a horizon, the automaton and the spec: :class:`TeamModel`.

Example:
    >>> import numpy as np, automata, verify
    >>> from learners.model.team import AgentMDP, Team
    >>> from tlkit import parse
    >>> moves = np.array([[0, 0, 0, 1], [1, 1, 0, 2], [2, 2, 1, 2]])  # up, down, left, right on a 3-cell row
    >>> effect = np.eye(3)[moves]  # (cell, action, next cell)
    >>> row = AgentMDP.from_dense("A", 0.8 * effect + 0.2 * effect.mean(axis=1, keepdims=True), start=0)  # slip 0.2
    >>> team = Team((row,), ("a",), (np.array([[-1.5, -0.5, 0.5]]),))  # a holds on cell 2
    >>> model = verify.TeamModel(team, 4, automata.translate("F a"), parse("F a"))
    >>> class Right:
    ...     def act(self, cells, q):
    ...         return np.full_like(cells, 3)  # action 3 moves right
    >>> v = verify.verify_policy(model, Right(), np.random.default_rng(0), verify.Settings(episodes=2000, exact=True))
    >>> round(v.exact_probability, 12), v.disagreements, v.exact_probability in v.ci  # 0.85 right per move
    (0.96815, 0, True)
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    # protocols
    "Policy", "Model", "Automaton", "TeamModel",
    # verification
    "Settings", "verify_run", "verify_policy", "verify_traces", "verify_rollouts", "verify_env", "make_report", "Verdict",
    "Report",
    "TraceRecord",
    # pieces
    "simulate", "Rollouts", "TraceChecks", "induced_chain", "ProductChain", "bounded_reachability",
    "optimal_probability", "over_propositions",
    # statistics
    "clopper_pearson", "okamoto_sample_size", "sprt", "Interval", "SprtResult",
    # files
    "export_prism", "export_drn", "read_prism", "read_drn", "write_report", "format_table",
]

_HOME = {
    "Policy": "verify.model", "Model": "verify.model", "Automaton": "verify.model", "TeamModel": "verify.model",
    "Settings": "verify.verifier", "verify_policy": "verify.verifier", "verify_traces": "verify.verifier",
    "make_report": "verify.verifier", "verify_rollouts": "verify.verifier", "verify_env": "verify.env.blackbox",
    "verify_run": "verify.runs",
    "Verdict": "verify.results", "Report": "verify.results", "TraceRecord": "verify.results",
    "simulate": "verify.rollout", "Rollouts": "verify.rollout", "TraceChecks": "verify.checks",
    "induced_chain": "verify.chain", "ProductChain": "verify.chain", "bounded_reachability": "verify.reach",
    "optimal_probability": "verify.optimal", "over_propositions": "verify.spec",
    "clopper_pearson": "verify.stats", "okamoto_sample_size": "verify.stats", "sprt": "verify.stats",
    "Interval": "verify.stats", "SprtResult": "verify.stats",
    "export_prism": "verify.export", "export_drn": "verify.export", "read_prism": "verify.export",
    "read_drn": "verify.export", "write_report": "verify.report", "format_table": "verify.report",
}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'verify' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
