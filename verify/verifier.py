"""Verification of a policy in a model, or of traces from a file: the evidence a report shows.

:func:`verify_policy` rolls a policy out (batch by batch, seeded), checks every trace
(:mod:`verify.checks`), runs Wald's test when a probability is requested and, on
request, the exact analysis of the induced chain; :func:`verify_traces` does the same
checks on traces read from a file; :func:`make_report` decides.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from tlkit.errors import AutomatonTooLargeError, SettingsError
from tlkit.semantics import DEFAULT_RHO_MAX, robustness
from verify.chain import induced_chain
from verify.checks import TraceChecks, check, run_automaton, spec_robustness
from verify.consistency import disagreement_cause
from verify.counterexample import violation_of
from verify.model import check_automaton, sink_states, state_names
from verify.optimal import optimal_probability
from verify.reach import bounded_reachability
from verify.results import Report, TraceRecord, Verdict, decide
from verify.rollout import Labels, Rollouts, simulate
from verify.spec import Valuations, over_propositions, proposition_signals
from verify.stats import DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_CONFIDENCE, DEFAULT_INDIFFERENCE, clopper_pearson, sprt

__all__ = ["Settings", "verify_policy", "verify_rollouts", "verify_traces", "exact_analysis", "exact_fields", "optimum_of",
           "aggregate", "make_report"]


@dataclass(frozen=True, slots=True)
class Settings:
    """How to verify.

    Attributes:
        episodes: episodes to roll out first.
        confidence: level of the Clopper–Pearson interval.
        min_probability: the requested probability ``P`` (None: the spec must hold on every trace).
        indifference: SPRT's δ; alpha, beta: its error bounds.
        max_episodes: with ``min_probability``, keep rolling out (in batches) while Wald's
            test is undecided, up to this many episodes in all.
        exact: also build the induced chain and compute exact and optimal probabilities.
        batch: episodes simulated at once (bounds memory).
        keep: failing traces recorded per verdict (disagreements are always recorded first).
        max_states: limit of the induced chain's states (None: the memory budget decides).
        max_transitions: limit of its transitions (checked before each breadth-first layer is expanded;
            None: the memory budget decides).
        memory_budget: bytes the induced chain may hold when no count is given (None:
            :data:`verify.budget.DEFAULT_EXACT_MEMORY`; :func:`verify.budget.chain_bytes`).
        max_steps: limit of simulated agent-steps (:mod:`verify.budget`; None: its default,
            10^10 for a run's rollouts, 10^8 in a user's environment).

    Raises:
        SettingsError: a value out of its range (the message names the field), on construction.
    """

    episodes: int = 10_000
    confidence: float = DEFAULT_CONFIDENCE
    min_probability: float | None = None
    indifference: float = DEFAULT_INDIFFERENCE
    alpha: float = DEFAULT_ALPHA
    beta: float = DEFAULT_BETA
    max_episodes: int | None = None
    exact: bool = False
    batch: int = 16_384
    keep: int = 20
    max_states: int | None = None
    max_transitions: int | None = None
    max_steps: int | None = None
    memory_budget: int | None = None

    def __post_init__(self) -> None:
        counts = {"episodes": 1, "batch": 1, "keep": 0}
        optional = {"max_states": 1, "max_transitions": 1, "max_episodes": 1, "max_steps": 1, "memory_budget": 1}
        for name, low in list(counts.items()) + list(optional.items()):
            value = getattr(self, name)
            if value is None and name in optional:
                continue
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise SettingsError(f"Settings.{name} must be an integer >= {low}, found {value!r}")
        for name in ("confidence", "alpha", "beta", "indifference"):
            _unit(name, getattr(self, name), open_low=True, open_high=True)
        if self.min_probability is not None:
            _unit("min_probability", self.min_probability, open_low=False, open_high=False)
        if not self.alpha + self.beta < 1.0:
            raise SettingsError(f"Settings.alpha + beta must be below 1, found {self.alpha:g} + {self.beta:g}")


def _unit(name: str, value: object, *, open_low: bool, open_high: bool) -> None:
    """``value`` a real number in the unit interval (open or closed at each end), or a :class:`SettingsError`."""
    ok = isinstance(value, int | float | np.floating) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (0.0 < v if open_low else 0.0 <= v) and (v < 1.0 if open_high else v <= 1.0)
    if not ok:
        interval = ("(" if open_low else "[") + "0, 1" + (")" if open_high else "]")
        raise SettingsError(f"Settings.{name} must be a number in {interval}, found {value!r}")


class _Collector:
    """Accumulates per-trace checks batch by batch and keeps the traces worth showing."""

    def __init__(self, keep: int) -> None:
        self.keep = keep
        self.parts: list[TraceChecks] = []
        self.records: list[TraceRecord] = []
        self.worst: TraceRecord | None = None
        self.offset = 0
        self.seeds: list[np.ndarray] | None = []

    def add(self, checks: TraceChecks, record: Callable[[int, str, int], TraceRecord],
            seeds: np.ndarray | None = None) -> None:
        self.parts.append(checks)
        if seeds is None:
            self.seeds = None
        elif self.seeds is not None:
            self.seeds.append(np.asarray(seeds, dtype=np.int64))
        disagree = np.flatnonzero(checks.disagreements)
        rejected = np.flatnonzero(~checks.accepted & ~checks.disagreements)
        for local in disagree[: self.keep]:
            self.records.append(record(int(local), "disagreement", self.offset))
        room = max(0, self.keep - len(self.records))
        for local in rejected[:room]:
            self.records.append(record(int(local), "rejected", self.offset))
        pool = np.flatnonzero(~checks.accepted) if (~checks.accepted).any() else np.arange(checks.accepted.size)
        local = int(pool[np.argmin(checks.robustness[pool])])
        if self._worse(checks, local):
            self.worst = record(local, "rejected" if not checks.accepted[local] else "accepted", self.offset)
        self.offset += checks.accepted.size

    def _worse(self, checks: TraceChecks, local: int) -> bool:
        if self.worst is None:
            return True
        if self.worst.accepted != bool(checks.accepted[local]):
            return self.worst.accepted
        return bool(checks.robustness[local] < self.worst.robustness)

    def merged(self) -> TraceChecks:
        cat = [np.concatenate([getattr(p, name) for p in self.parts]) for name in TraceChecks.__slots__]
        return TraceChecks(*cat)

    def merged_seeds(self) -> np.ndarray | None:
        return np.concatenate(self.seeds) if self.seeds else None


def _saturated(values: np.ndarray) -> np.ndarray:
    """Proposition robustness clipped to ``[-rho_max, rho_max]``: an infinite one (no agent can make
    the proposition true: ``-inf``) counts as ``-rho_max``, the robustness of ``false``; signs are kept."""
    return np.clip(values, -DEFAULT_RHO_MAX, DEFAULT_RHO_MAX)


def _signals(props: tuple[str, ...], rob: np.ndarray) -> dict[str, np.ndarray]:
    """Proposition name -> its saturated robustness (last axis of ``rob``); a spec without
    propositions (``true``) gets one all-zero signal that it never reads, for the trace's length."""
    if not props:
        return {"_length": np.zeros(rob.shape[:-1])}
    return {name: _saturated(rob[..., i]) for i, name in enumerate(props)}


def _record(fsa, spec, rollouts: Rollouts, checks: TraceChecks, names: tuple[str, ...]):
    props = tuple(fsa.proposition_names)

    def build(local: int, kind: str, offset: int) -> TraceRecord:
        length = int(checks.lengths[local])
        rob = rollouts.robustness[local, :length]
        suffix = robustness(spec, _signals(props, rob), every_step=True)
        valuations = tuple(tuple(n for i, n in enumerate(props) if v >> i & 1) for v in rollouts.valuations[local, :length])
        cells = None if rollouts.cells is None else rollouts.cells[local, :length].copy()
        ids = tuple(int(q) for q in rollouts.automaton[local, :length])
        seed = None if rollouts.seeds is None else int(rollouts.seeds[local])
        return TraceRecord(offset + local, kind, bool(checks.accepted[local]), float(checks.robustness[local]),
                           int(checks.first_accept[local]), cells, valuations, tuple(names[q] for q in ids), rob.copy(),
                           np.asarray(suffix, dtype=np.float64), props, seed=seed,
                           actions=_moves(rollouts.actions, local, length), automaton_ids=ids)

    return build


def _moves(actions: np.ndarray | None, local: int, length: int) -> tuple | None:
    """The recorded joint actions of one trace's moves (see :class:`TraceRecord`), or None."""
    if actions is None:
        return None
    moves = []
    for row in actions[local, :max(0, length - 1)]:
        if actions.dtype == object:
            entries = tuple(row)
            moves.append(entries if any(a is not None for a in entries) else None)
        else:
            moves.append(tuple(int(a) if a >= 0 else None for a in row) if (row >= 0).any() else None)
    return tuple(moves)


def _check_rollouts(fsa, spec, rollouts: Rollouts, table: np.ndarray) -> TraceChecks:
    props = tuple(fsa.proposition_names)
    rho = spec_robustness(spec, _signals(props, rollouts.robustness), rollouts.lengths)
    return check(table, fsa.accepting, rollouts.automaton, rollouts.lengths, rho)


def _summarize(label: str, checks: TraceChecks, collector: _Collector, horizon: int, settings: Settings, test) -> Verdict:
    n, k = int(checks.accepted.size), int(checks.accepted.sum())
    firsts = checks.first_accept[checks.first_accept >= 0]  # the traces accepted for good, and when
    records = sorted(collector.records, key=lambda r: (r.kind != "disagreement", r.index))
    return Verdict(
        label, n, k, clopper_pearson(k, n, settings.confidence), float(checks.robustness.mean()),
        float(checks.robustness.min()), int(checks.disagreements.sum()), int(horizon),
        float(firsts.mean()) if firsts.size else None, test, failures=tuple(records), worst=collector.worst, traces=checks,
        seeds=collector.merged_seeds(),
    )


def verify_rollouts(batch: Callable[[int, np.random.Generator], Rollouts], fsa, spec, horizon: int,
                    rng: np.random.Generator, settings: Settings = Settings(), *, label: str = "policy",
                    progress=None) -> Verdict:
    """Check the episodes ``batch(count, rng)`` rolls out, batch by batch, as :func:`verify_policy` does.

    Anything that produces :class:`verify.rollout.Rollouts` (the model's vectorized rollouts,
    a user's environment stepped in a loop) is judged here the same way: the automaton's verdict,
    the spec's robustness on the proposition signals, Wald's test and the kept traces. A
    proposition's robustness of ``±inf`` (a team's ``-inf`` where no agent can make it true) is
    saturated at ``±rho_max`` (``tlkit.semantics.DEFAULT_RHO_MAX``, the robustness of ``true``)
    for the spec's robustness, so every trace's robustness is a number with the right sign.

    Args:
        batch: rolls out ``count`` episodes with the randomness given.
        fsa: the automaton of the spec; spec: the spec over its propositions.
        horizon: the moves per episode (reported).
    """
    table = check_automaton(fsa)
    names = state_names(fsa)
    collector = _Collector(settings.keep)
    cap = settings.max_episodes or 10 * settings.episodes
    done, test = 0, None
    while done < settings.episodes or (test is not None and test.decision == "undecided" and done < cap):
        count = min(settings.batch, (settings.episodes if done < settings.episodes else cap) - done)
        rollouts = batch(count, rng)
        checks = _check_rollouts(fsa, spec, rollouts, table)
        collector.add(checks, _record(fsa, spec, rollouts, checks, names), rollouts.seeds)
        done += count
        if progress is not None:
            progress.advance(count)
        if settings.min_probability is not None and done >= settings.episodes:
            test = sprt(collector.merged().accepted, settings.min_probability, indifference=settings.indifference,
                        alpha=settings.alpha, beta=settings.beta)
    return _summarize(label, collector.merged(), collector, horizon, settings, test)


def verify_policy(model, policy, rng: np.random.Generator, settings: Settings = Settings(), *, label: str = "policy",
                  progress=None, optimum: tuple[float | None, str | None] | None = None,
                  keep_chain: bool = False) -> Verdict:
    """Roll out ``policy`` in ``model`` and check every trace (and the exact chain on request).

    With ``settings.min_probability`` Wald's test runs over the episodes in order; while it
    is undecided more batches are rolled out, up to ``settings.max_episodes``
    (default ten times ``settings.episodes``). With ``settings.exact`` the induced chain is
    built first, so a chain over the limits is refused before any episode is rolled out.

    Args:
        model: a :class:`verify.model.Model`.
        policy: a :class:`verify.model.Policy`.
        rng: the randomness of the rollouts.
        settings: see :class:`Settings`.
        label: the verdict's name.
        progress: an object with ``advance(n)`` (e.g. :class:`tlkit.progress.Progress`), or None.
        optimum: the model's ``(optimal probability, note)`` when already computed (:func:`optimum_of`).
        keep_chain: keep the induced chain on the verdict (``verdict.chain``), built also without ``exact``.

    Raises:
        AutomatonTooLargeError: with ``exact`` or ``keep_chain``, an induced chain over the limits.
    """
    fields = exact_fields(model, policy, settings, optimum=optimum, keep_chain=keep_chain) \
        if settings.exact or keep_chain else {}
    labels = Labels(model.team)

    def batch(count: int, generator: np.random.Generator) -> Rollouts:
        return simulate(model, policy, count, generator, labels=labels)

    verdict = verify_rollouts(batch, model.fsa, model.spec, model.horizon, rng, settings, label=label, progress=progress)
    return replace(verdict, **fields)


def optimum_of(model) -> tuple[float | None, str | None]:
    """The model's best achievable probability and None, or None and why it was skipped (too large).

    It depends on the model only: compute it once for all the policies verified in one model.
    """
    try:
        return optimal_probability(model), None
    except AutomatonTooLargeError as error:
        return None, f"optimal probability skipped: {error}"


def exact_fields(model, policy, settings: Settings = Settings(), *, optimal: bool = True,
                 optimum: tuple[float | None, str | None] | None = None, keep_chain: bool = False) -> dict:
    """The verdict's exact fields: exact and optimal probabilities, chain size (and the chain with ``keep_chain``).

    Without ``settings.exact`` only the chain (``keep_chain``). ``optimum``: the model's
    :func:`optimum` when already computed; else computed here (unless ``optimal`` is false).

    Raises:
        AutomatonTooLargeError: the induced chain is over the memory budget, ``settings.max_states`` or
            ``settings.max_transitions``.
    """
    chain = induced_chain(model, policy, max_states=settings.max_states, max_transitions=settings.max_transitions,
                          memory_budget=settings.memory_budget)
    kept = {"chain": chain} if keep_chain else {}
    if not settings.exact:
        return kept
    table = check_automaton(model.fsa)
    accepting = np.zeros(table.shape[0], dtype=bool)
    accepting[list(model.fsa.accepting)] = True
    terminal = bool((sink_states(table) | ~accepting).all())
    if terminal:
        exact = bounded_reachability(chain.matrix, chain.accepting, int(model.horizon), initial=chain.initial).probability
    else:  # accepting states that can be left: P(the state after H moves is accepting)
        x = chain.accepting.astype(np.float64)
        for _ in range(int(model.horizon)):
            x = chain.matrix @ x
        exact = float(x[chain.initial])
    best, note = optimum if optimum is not None else (optimum_of(model) if optimal else (None, None))
    return dict(kept, exact_probability=exact, optimal_probability=best, exact_note=note,
                chain_states=chain.n_states, chain_transitions=chain.n_transitions,
                violation=violation_of(chain, int(model.horizon), state_names(model.fsa), model, policy))


def exact_analysis(model, policy, verdict: Verdict, settings: Settings = Settings(), *, optimal: bool = True) -> Verdict:
    """``verdict`` with the exact and optimal probabilities (or a note saying why not; ``optimal=False``: exact only)."""
    try:
        fields = exact_fields(model, policy, replace(settings, exact=True), optimal=optimal)
    except AutomatonTooLargeError as error:
        return replace(verdict, exact_note=f"exact analysis skipped: {error}")
    return replace(verdict, **fields)


def verify_traces(trace: Mapping[str, object], spec, fsa, settings: Settings = Settings(), *, label: str = "traces") -> Verdict:
    """Check traces from anywhere: one trace ``(T,)`` or a batch ``(B, T)`` per signal.

    The automaton reads, at each step, the valuation where a proposition holds iff its
    robustness is > 0 (>= 0 for a non-strict predicate such as ``x <= 3``:
    :class:`verify.spec.Valuations`); the spec's robustness comes from :func:`tlkit.robustness`
    on the signals themselves.

    Raises:
        TraceError: a signal is missing, ragged, empty or not finite.
    """
    table = check_automaton(fsa)
    props = proposition_signals(fsa, trace)
    batch, steps = props.shape[:2]
    valuations = Valuations(fsa)(props)
    states = run_automaton(table, int(fsa.initial), valuations)
    lengths = np.full(batch, steps, dtype=np.int64)
    rho = np.atleast_1d(np.asarray(robustness(spec, trace), dtype=np.float64))
    checks = check(table, fsa.accepting, states, lengths, rho)
    rollouts = Rollouts(None, states, valuations, props, lengths)
    collector = _Collector(settings.keep)
    collector.add(checks, _record(fsa, _over(spec, fsa), rollouts, checks, state_names(fsa)))
    test = None
    if settings.min_probability is not None:
        test = sprt(checks.accepted, settings.min_probability, indifference=settings.indifference,
                    alpha=settings.alpha, beta=settings.beta)
    return _summarize(label, checks, collector, steps - 1, settings, test)


def _over(spec, fsa):
    return over_propositions(spec, fsa)


def aggregate(verdicts: tuple[Verdict, ...], confidence: float) -> Verdict:
    """Pooled counts over several policies (seeds): the chance that a seed's episode satisfies."""
    if len(verdicts) == 1:
        return verdicts[0]
    n = sum(v.episodes for v in verdicts)
    k = sum(v.satisfied for v in verdicts)
    mean = sum(v.mean_robustness * v.episodes for v in verdicts) / n
    exact = [v.exact_probability for v in verdicts]
    optimal = [v.optimal_probability for v in verdicts]
    firsts = [(v.mean_first_accept, v.satisfied if v.traces is None else int((v.traces.first_accept >= 0).sum()))
              for v in verdicts if v.mean_first_accept is not None]
    first = sum(m * w for m, w in firsts) / sum(w for _, w in firsts) if firsts else None  # over settled traces
    return Verdict(
        "aggregate", n, k, clopper_pearson(k, n, confidence), mean, min(v.min_robustness for v in verdicts),
        sum(v.disagreements for v in verdicts), max(v.horizon for v in verdicts), first,
        exact_probability=None if None in exact else float(np.mean([e for e in exact if e is not None])),
        optimal_probability=None if None in optimal else float(np.max([o for o in optimal if o is not None])),
        exact_note="aggregate exact probability: the mean over seeds" if None not in exact else None,
        violation=max((v.violation for v in verdicts if v.violation is not None), key=lambda r: r.log_probability,
                      default=None),
        worst=min((v.worst for v in verdicts if v.worst is not None), key=_severity, default=None),
    )


def _severity(record: TraceRecord) -> tuple[bool, float]:
    return (record.accepted, record.robustness)


def make_report(spec: str, source: str, verdicts: tuple[Verdict, ...], settings: Settings, extra: dict, *,
                fsa=None, origin: str | None = None) -> Report:
    """Decide and wrap: the spec holds only when it holds for every verdict.

    With ``fsa`` (and ``origin``, the file it was read from), a disagreement is explained
    (:func:`verify.consistency.disagreement_cause`): the automaton is inconsistent with its
    formula, or it is not and tlkit erred.
    """
    decisions = [decide(v, settings.min_probability) for v in verdicts]
    failing = [(v.label, why) for v, (ok, why) in zip(verdicts, decisions, strict=True) if not ok]
    holds = not failing
    if holds:
        reason = decisions[0][1] if len(verdicts) == 1 else f"holds for all {len(verdicts)} seeds"
    else:
        reason = failing[0][1] if len(verdicts) == 1 else f"{failing[0][0]}: {failing[0][1]}"
    recorded = dict(extra)
    recorded.update({"confidence": settings.confidence, "indifference": settings.indifference,
                     "alpha": settings.alpha, "beta": settings.beta})
    total = aggregate(tuple(verdicts), settings.confidence)
    cause = None
    if total.disagreements and fsa is not None:
        cause = disagreement_cause(fsa, origin)
    return Report(spec, source, tuple(verdicts), total, settings.min_probability, holds, reason, recorded,
                  disagreement_cause=cause)
