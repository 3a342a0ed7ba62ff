"""What a verification found, as immutable values with a JSON form.

A :class:`Verdict` summarizes the traces of one policy (one seed) or one trace file; a
:class:`Report` gathers the verdicts of a run, their aggregate and the final decision.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tlkit import jsonfile
from tlkit.jsonfile import jsonable
from verify.stats import Interval, SprtResult

__all__ = ["TraceRecord", "ViolationRecord", "Verdict", "Report", "decide", "jsonable", "dumps", "REPORT_FORMAT", "REPORT_VERSION"]

#: ``report.json``'s ``format`` and ``version`` (docs/formats.md states the schema).
REPORT_FORMAT = "tlkit-verify-report"
REPORT_VERSION = 1


def _num(value: float | None) -> float | None:
    return None if value is None else jsonable(float(value))


def dumps(value: Any, **options: Any) -> str:
    """Strict JSON of ``value``, keys sorted (:func:`tlkit.jsonfile.dumps`: a non-finite number is ``null``).

    JSON has no infinities: a robustness of ``+inf`` (a proposition no agent can make true, under
    ``G !p``) is reported as ``null`` ("no finite value"), never as the non-JSON ``Infinity``.
    """
    return jsonfile.dumps(value, sort_keys=True, **options)


@dataclass(frozen=True, slots=True)
class TraceRecord:
    """One trace, step by step, as the report shows a failure.

    Attributes:
        index: the episode (or trace) number.
        kind: ``"rejected"`` or ``"disagreement"``.
        accepted: the automaton's verdict.
        robustness: the spec's robustness on the whole trace.
        first_accept: the position from which the trace is accepted whatever follows (its
            automaton entered an accepting sink), or -1 (JSON ``null``): rejected, or a spec
            whose accepting states can be left.
        positions: ``(L, n_agents)`` cells, or None for traces read from a file.
        valuations: per step, the propositions that hold.
        states: per step, the automaton state's name after reading it.
        proposition_robustness: ``(L, n_props)``.
        spec_robustness: ``(L,)`` the spec's robustness on the suffix from each step.
        proposition_names: column names of ``proposition_robustness``.
        seed: the seed its environment was reset with, for an episode stepped in a user's
            environment (:mod:`verify.env.blackbox`), else None.
        actions: per move ``t`` (from step ``t`` to ``t + 1``), the joint action as one entry
            per agent in the environment's order (``report.settings["agents"]``), None for an
            agent that made no move; None at a move nobody made (the environment had
            terminated and the trace holds its last position). None when not recorded.
        automaton_ids: per step, the automaton state's number (as :func:`automata.translate`
            numbers it; ``states`` holds its name); empty when not recorded.

    In ``failures.json`` (:meth:`to_dict`) a trace has ``seed`` (when recorded) and each step
    ``automaton_id`` and, when a move was made from it, ``action``: the list of the agents' actions
    (an integer for a ``Discrete`` space, a list for an array action).
    """

    index: int
    kind: str
    accepted: bool
    robustness: float
    first_accept: int
    positions: np.ndarray | None
    valuations: tuple[tuple[str, ...], ...]
    states: tuple[str, ...]
    proposition_robustness: np.ndarray
    spec_robustness: np.ndarray
    proposition_names: tuple[str, ...]
    seed: int | None = None
    actions: tuple[tuple[Any, ...] | None, ...] | None = None
    automaton_ids: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        steps = []
        for t in range(len(self.states)):
            step = {
                "step": t,
                "valuation": list(self.valuations[t]),
                "automaton_state": self.states[t],
                "robustness": {n: _num(v) for n, v in zip(self.proposition_names, self.proposition_robustness[t], strict=True)},
                "spec_robustness": _num(self.spec_robustness[t]),
            }
            if self.positions is not None:
                step["position"] = [int(c) for c in self.positions[t]]
            if self.automaton_ids:
                step["automaton_id"] = int(self.automaton_ids[t])
            move = self.actions[t] if self.actions is not None and t < len(self.actions) else None
            if move is not None:
                step["action"] = [_action(a) for a in move]
            steps.append(step)
        out = {
            "index": self.index, "kind": self.kind, "accepted": self.accepted,
            "robustness": _num(self.robustness), "first_accept": self.first_accept if self.first_accept >= 0 else None,
            "length": len(self.states), "steps": steps,
        }
        if self.seed is not None:
            out["seed"] = int(self.seed)
        return out


def _action(value: Any) -> Any:
    """An action as JSON: an integer, a number, or a (nested) list of them; None stays None."""
    if value is None:
        return None
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return [_action(v) for v in value]
    if isinstance(value, float):
        return jsonable(value)
    return value


@dataclass(frozen=True, slots=True)
class ViolationRecord:
    """The most probable violating path of the induced chain (:mod:`verify.counterexample`).

    Attributes:
        log_probability: natural logarithm of its probability (including, in an environment with a
            random start, the probability of its start state).
        positions: ``(L, n_agents)`` cells (a user's environment: observations); in a collapsed
            ``trap`` at the end, the most probable cell whose entry led there; -1 in a collapsed
            ``accept`` state, and where that cell is not known.
        states: per step, the automaton state's name.
        step_probabilities: ``(L,)`` the probability of each move (the first entry: of the start).
    """

    log_probability: float
    positions: np.ndarray
    states: tuple[str, ...]
    step_probabilities: np.ndarray

    @property
    def probability(self) -> float:
        return float(np.exp(self.log_probability))

    def to_dict(self) -> dict:
        steps = [{"step": t, "position": [int(c) for c in self.positions[t]] if (self.positions[t] >= 0).all() else None,
                  "automaton_state": self.states[t], "probability": float(self.step_probabilities[t])}
                 for t in range(len(self.states))]
        return {"probability": self.probability, "log_probability": _num(self.log_probability),
                "length": len(self.states), "steps": steps}


@dataclass(frozen=True, slots=True)
class Verdict:
    """The evidence about one policy (or trace file).

    Attributes:
        label: e.g. ``"seed 0"`` or the trace file's name.
        episodes: traces checked.
        satisfied: traces the automaton accepted.
        ci: Clopper–Pearson interval for the satisfaction probability.
        mean_robustness: mean of the spec's robustness over the traces.
        min_robustness: its minimum.
        disagreements: traces where robustness sign and automaton disagree.
        horizon: moves per episode (the longest trace's length minus one for files).
        mean_first_accept: mean of ``first_accept`` over the traces accepted for good, or None
            (none was, or the spec's accepting states can be left).
        sprt: the sequential test's outcome when a probability was requested.
        exact_probability: exact ``P(accepted within horizon)`` when computed.
        optimal_probability: the best achievable one, when computed.
        exact_note: why the exact values are missing, or details of how they were computed.
        chain_states: states of the induced chain, when built.
        chain_transitions: its transitions.
        violation: with the exact analysis, the most probable path of the induced chain that
            violates the spec within the horizon, or None (none does, or no exact analysis).
        failures: the recorded failing traces (disagreements first).
        worst: the trace with the lowest robustness (a rejected one when any).
        traces: every trace's checks (:class:`verify.checks.TraceChecks`: verdict, robustness,
            length), or None (an aggregate).
        chain: the induced chain (:class:`verify.ProductChain`) when it was kept, else None.
        seeds: ``(episodes,)`` int64, each trace's environment seed (in the order of
            ``traces``) when the episodes ran in a user's environment, else None.
    """

    label: str
    episodes: int
    satisfied: int
    ci: Interval
    mean_robustness: float
    min_robustness: float
    disagreements: int
    horizon: int
    mean_first_accept: float | None = None
    sprt: SprtResult | None = None
    exact_probability: float | None = None
    optimal_probability: float | None = None
    exact_note: str | None = None
    chain_states: int | None = None
    chain_transitions: int | None = None
    violation: ViolationRecord | None = None
    failures: tuple[TraceRecord, ...] = field(default=(), repr=False)
    worst: TraceRecord | None = field(default=None, repr=False)
    traces: Any = field(default=None, repr=False, compare=False)
    chain: Any = field(default=None, repr=False, compare=False)
    seeds: Any = field(default=None, repr=False, compare=False)

    @property
    def probability(self) -> float:
        return self.satisfied / self.episodes

    def decision(self, min_probability: float | None) -> tuple[bool, str]:
        """Whether the spec holds as requested, and why (see :func:`decide`)."""
        return decide(self, min_probability)

    def to_dict(self) -> dict:
        out = {
            "label": self.label, "episodes": self.episodes, "satisfied": self.satisfied,
            "probability": self.probability, "ci": [self.ci.low, self.ci.high], "confidence": self.ci.confidence,
            "disagreements": self.disagreements, "mean_robustness": _num(self.mean_robustness),
            "min_robustness": _num(self.min_robustness), "horizon": self.horizon,
            "mean_first_accept": _num(self.mean_first_accept),
            "exact_probability": _num(self.exact_probability), "optimal_probability": _num(self.optimal_probability),
        }
        if self.optimal_probability is not None and self.exact_probability is not None:
            out["optimality_gap"] = self.optimal_probability - self.exact_probability
        if self.exact_note:
            out["exact_note"] = self.exact_note
        if self.chain_states is not None:
            out["chain"] = {"states": self.chain_states, "transitions": self.chain_transitions}
        if self.exact_probability is not None:
            out["most_probable_violation"] = None if self.violation is None else self.violation.to_dict()
        if self.sprt is not None:
            s = self.sprt
            out["sprt"] = {"decision": s.decision, "samples": s.samples, "successes": s.successes,
                           "threshold": s.threshold, "indifference": s.indifference, "alpha": s.alpha, "beta": s.beta}
        return out


def decide(verdict: Verdict, min_probability: float | None) -> tuple[bool, str]:
    """The decision behind the exit code.

    A disagreement always fails (the evidence is unsound). Without a requested
    probability the spec must hold on every trace. With one, the exact probability
    decides when computed; else Wald's test; when it is undecided, the confidence
    interval decides if it lies wholly on one side of the threshold.
    """
    if verdict.disagreements:
        return False, f"{verdict.disagreements} trace(s) where robustness and automaton disagree"
    if min_probability is None:
        if verdict.satisfied == verdict.episodes:
            return True, f"the spec holds on all {verdict.episodes} traces"
        return False, f"the spec fails on {verdict.episodes - verdict.satisfied} of {verdict.episodes} traces"
    p = min_probability
    if verdict.exact_probability is not None:
        ok = verdict.exact_probability >= p
        return ok, f"exact probability {verdict.exact_probability:.6g} {'>=' if ok else '<'} {p:g}"
    if verdict.sprt is not None and verdict.sprt.decision != "undecided":
        ok = verdict.sprt.decision == "holds"
        return ok, f"SPRT: p {'>=' if ok else '<'} {p:g} after {verdict.sprt.samples} episodes"
    if verdict.ci.low >= p:
        return True, f"SPRT undecided; the {verdict.ci.confidence:.0%} interval lies above {p:g}"
    if verdict.ci.high < p:
        return False, f"SPRT undecided; the {verdict.ci.confidence:.0%} interval lies below {p:g}"
    return False, f"undecided: p is within the indifference region around {p:g}; run more episodes"


@dataclass(frozen=True, slots=True)
class Report:
    """A whole verification.

    Attributes:
        spec: the formula text.
        source: what was verified (run directory, policy file, trace file).
        verdicts: one per seed (or trace file).
        aggregate: pooled over the verdicts when there are several, else the only one.
        min_probability: the requested probability, or None.
        holds: the decision (every verdict must hold).
        reason: one line saying why.
        settings: seed, confidence, SPRT parameters, versions, automaton hash, ...
        model: the model the policies were verified in (for the report's figure), or None.
        disagreement_cause: when robustness and automaton disagree, why: the automaton is
            inconsistent with its formula (a file edited by hand), or an internal error.
    """

    spec: str
    source: str
    verdicts: tuple[Verdict, ...]
    aggregate: Verdict
    min_probability: float | None
    holds: bool
    reason: str
    settings: dict = field(default_factory=dict)
    model: Any = field(default=None, repr=False, compare=False)
    disagreement_cause: str | None = None

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"format": REPORT_FORMAT, "version": REPORT_VERSION}
        out.update(self.aggregate.to_dict())
        out.pop("label")
        if self.disagreement_cause is not None:
            out["disagreement_cause"] = self.disagreement_cause
        out.update({
            "spec": self.spec, "source": self.source, "min_probability": self.min_probability,
            "holds": self.holds, "reason": self.reason, "settings": self.settings,
            "seeds": [v.to_dict() for v in self.verdicts],
        })
        return out
