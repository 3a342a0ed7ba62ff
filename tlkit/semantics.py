"""Finite-trace semantics of TLTL: robustness degree (paper eq. 2.5) and Boolean truth.

Robustness, at every step ``t`` of a trace of length ``T`` (``[t, T)`` is the rest of it):

=================  ============================================================
formula            robustness at ``t``
=================  ============================================================
``true``           ``rho_max``
``a`` (bare)       the signal's value (true iff > 0)
``f <= c``         ``c - f`` (``<`` alike); ``f >= c``: ``f - c`` (``>`` alike)
``!p``             ``-p``
``p & q``          ``min(p, q)``; ``p | q``: ``max(p, q)``; ``p -> q``: ``max(-p, q)``
``p <-> q``        ``max(min(p, q), min(-p, -q))``
``X p``            ``p`` at ``t+1``; ``-rho_max`` at the last step (strong next)
``WX p``           ``p`` at ``t+1``; ``+rho_max`` at the last step (weak next)
``F p``, ``G p``   max, min of ``p`` over ``[t, T)``
``p U q``          max over ``t' >= t`` of ``min(q(t'), min of p over [t, t'))``
``p R q``          ``-((!p) U (!q))``
``p T q``          as ``U`` with the inner min replaced by max: p strictly before q
=================  ============================================================

An empty min is ``+rho_max`` and an empty max ``-rho_max`` (in U and T only at ``t' = t``).
While every signal stays within ``[-rho_max, rho_max]`` the textbook identities hold
exactly (``F p = true U p``, the negation normal form of ``!(p T q)``); beyond it the
rho_max rules make them approximate. Boolean truth is the standard LTLf semantics with strong next (a predicate holds when its comparison does; a
bare proposition when its value is > 0), so ``rho > 0`` implies truth and ``rho < 0``
falsity. Every operator costs O(batch × T) array work: X, F, G, T through shifts and
cumulative max/min; U through a blocked scan whose Python loops run O(sqrt(T)) times.
Where only t = 0 is asked for, temporal operators reduce rather than scan. Intermediate
arrays are overwritten in place once their last reader is done with them, and recycled
within the evaluation (:class:`tlkit.kernels.Workspace`): fresh allocations, not
arithmetic, dominate the cost of mid-sized batches.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import cast

import numpy as np

from tlkit.errors import PredicateOverflowError
from tlkit.formula import (
    Always,
    And,
    Const,
    Eventually,
    Formula,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Predicate,
    Prop,
    Release,
    Then,
    Until,
    WeakNext,
    children,
    signals,
    subformulas,
)
from tlkit.kernels import Workspace, clamp_scan, first_index, first_witness, next_index, shift, suffix
from tlkit.printer import predicate_text
from tlkit.trace import Signals, as_signals

__all__ = ["DEFAULT_RHO_MAX", "atom_holds", "robustness", "satisfies"]

#: Robustness of ``true``; large enough to dominate any physical signal, finite so that
#: sums and differences of robustness values stay finite.
DEFAULT_RHO_MAX = 1e9


def atom_holds(rho, inclusive):
    """Whether an atom holds, from its robustness: ``rho > 0``, or ``rho >= 0`` when ``inclusive``.

    A bare proposition and a strict predicate (``x < 3``) hold where their robustness is
    positive; a non-strict predicate (``x <= 3``, robustness ``3 - x``) holds at its boundary
    too, as :func:`satisfies` reads it. Works on Python floats and on arrays alike.

    Example:
        >>> atom_holds(0.0, False), atom_holds(0.0, True), atom_holds(-0.5, True)
        (False, True, False)
    """
    return (rho > 0) | (inclusive & (rho == 0))


def robustness(
    formula: Formula,
    trace: Mapping[str, object],
    *,
    every_step: bool = False,
    rho_max: float = DEFAULT_RHO_MAX,
) -> np.ndarray | float:
    """Robustness degree of ``formula`` on ``trace`` (paper eq. 2.5, finite traces).

    Args:
        formula: a parsed formula (:func:`tlkit.parse`).
        trace: signal name -> array ``(T,)`` or ``(batch, T)``.
        every_step: return the whole robustness signal instead of its value at t=0.
        rho_max: robustness of ``true`` (finite, > 0).

    Returns:
        A float (one trace), an array ``(batch,)``; with ``every_step`` an array ``(T,)``
        or ``(batch, T)``.

    Raises:
        TraceError: a needed signal is missing, shapes differ, values are not finite, or
            the trace is empty.
        PredicateOverflowError: (a TraceError) a predicate's left side overflows float64 on
            this trace (``1e308*x + 1e308*x``), so it has no robustness; see docs/language.md.
        TypeError: ``formula`` is not a parsed formula.

    Example:
        >>> import numpy as np
        >>> from tlkit import parse
        >>> robustness(parse("!b U a"), {"a": np.array([-1.0, 2.0]), "b": np.array([-3.0, 5.0])})
        2.0
    """
    _check_formula(formula, "robustness")
    if isinstance(rho_max, bool) or not (isinstance(rho_max, int | float) and math.isfinite(rho_max) and rho_max > 0):
        raise ValueError(f"rho_max must be a finite number > 0, found {rho_max!r}")
    data = as_signals(trace, signals(formula))
    values, owned = _evaluate(formula, data, _RobustnessRules(float(rho_max)), every_step)
    return _shape_result(values, owned, data, every_step)


def satisfies(formula: Formula, trace: Mapping[str, object], *, every_step: bool = False) -> np.ndarray | bool:
    """Boolean finite-trace truth of ``formula`` on ``trace`` (LTLf, strong next).

    Same arguments and shapes as :func:`robustness`; values are bools.

    Example:
        >>> import numpy as np
        >>> from tlkit import parse
        >>> satisfies(parse("X a"), {"a": np.array([1.0])})  # no next step
        False
    """
    _check_formula(formula, "satisfies")
    data = as_signals(trace, signals(formula))
    values, owned = _evaluate(formula, data, _BooleanRules(), every_step)
    result = _shape_result(values, owned, data, every_step)
    return result if isinstance(result, np.ndarray) else bool(result)


def _check_finite(f: Predicate, what: str, values: np.ndarray, batched: bool) -> np.ndarray:
    """``values``, unless the predicate's left side or robustness left float64 somewhere.

    Signals are finite, so only a predicate's arithmetic (``1e308*x + 1e308*x``, or
    ``c - lhs``) can overflow, to ``inf`` or to NaN (``inf - inf``); min, max and negation
    never do. A finite sum proves every value finite in one pass.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(values.sum()) or np.isfinite(values).all():
            return values

    trace, step = np.argwhere(~np.isfinite(values))[0]
    where = f"step {step}" + (f" of trace {trace}" if batched else "")
    raise PredicateOverflowError(
        f"predicate {predicate_text(f)!r} has no robustness at {where}: its {what} is {values[trace, step]} "
        "in float64 (signals times coefficients, summed, minus the bound, overflow); rescale the signals or coefficients"
    )


def _check_formula(formula: object, caller: str) -> None:
    if not isinstance(formula, _NODES):
        hint = "; parse the text first with tlkit.parse" if isinstance(formula, str) else ""
        raise TypeError(f"{caller} takes a Formula, found {type(formula).__name__}{hint}")


def _shape_result(values: np.ndarray, owned: bool, data: Signals, every_step: bool) -> np.ndarray | float | bool:
    if not every_step:
        first = values[:, 0].copy()
        return first if data.batched else first[0].item()
    if not owned:  # an input signal itself: never hand the caller's (read-only) array back
        values = values.copy()
    return values if data.batched else values[0]


def _evaluate(formula: Formula, data: Signals, rules: _Rules, every_step: bool) -> tuple[np.ndarray, bool]:
    """Evaluate bottom-up, each distinct subformula once.

    Returns the root's array and whether it was allocated here (not an input signal).
    A node needed only at t = 0 (the default result, and anything under Boolean
    connectives only up to such a node) is computed as a ``(batch, 1)`` array; a temporal
    operator then reduces its operands instead of scanning them. A child's array becomes
    its parent's output buffer when that parent is its last reader; a dead array is
    recycled for later allocations.
    """
    nodes, kids = _plan(formula)
    full = _steps_needed(nodes, kids, every_step)
    readers = [0] * len(nodes)
    for below in kids:
        for child in below:
            readers[child] += 1
    done: list[np.ndarray | None] = [None] * len(nodes)
    owned = [not isinstance(node, Prop) for node in nodes]
    for i, (node, below) in enumerate(zip(nodes, kids, strict=True)):
        # nodes are in post-order: every child's array is done before its parent reads it
        args = cast(list[np.ndarray], [done[c] for c in below])
        if not full[i] and isinstance(node, _TEMPORAL):
            result = getattr(rules, _METHOD[type(node)] + "_first")(*args)
        elif not full[i]:
            result = rules.node(node, data, [arg[:, :1] for arg in args], None, first=True)
        else:
            distinct = len(set(below)) == len(below)  # a child read twice here cannot be overwritten
            spare = next((done[c] for c in below if owned[c] and readers[c] == 1 and
                          (distinct or below.count(c) == 1)), None)
            result = rules.node(node, data, args, spare, first=False)
        done[i] = result
        for c in below:
            readers[c] -= 1
            if readers[c] == 0:
                dead, done[c] = done[c], None
                assert dead is not None
                if owned[c] and not np.may_share_memory(dead, result):
                    rules.ws.recycle(dead)
    root = done[-1]
    assert root is not None
    return root, owned[-1]


def _plan(formula: Formula) -> tuple[list[Formula], list[tuple[int, ...]]]:
    """The distinct subformulas in post-order (the root last) and their children's indices.

    Formulas hash structurally (recursively), so they are looked up once here and by
    index afterwards.
    """
    index: dict[Formula, int] = {}
    for node in subformulas(formula):
        index.setdefault(node, len(index))
    nodes = list(index)
    return nodes, [tuple(index[child] for child in children(node)) for node in nodes]


def _steps_needed(nodes: list[Formula], kids: list[tuple[int, ...]], every_step: bool) -> list[bool]:
    """For each node: is it needed at every step (True) or only at t = 0 (False)?"""
    full = [False] * len(nodes)
    full[-1] = every_step
    for i in range(len(nodes) - 1, -1, -1):  # every parent before its children
        want = full[i] or isinstance(nodes[i], _TEMPORAL)
        for child in kids[i]:
            full[child] = full[child] or want
    return full


_METHOD = {
    Not: "negation", Next: "next", WeakNext: "weak_next", Eventually: "eventually", Always: "always",
    And: "conjunction", Or: "disjunction", Implies: "implication", Iff: "equivalence",
    Until: "until", Release: "release", Then: "then",
}
_UNARY = (Not, Next, WeakNext, Eventually, Always)
_TEMPORAL = (Next, WeakNext, Eventually, Always, Until, Release, Then)
_NODES = (Const, Prop, Predicate, *_UNARY, And, Or, Implies, Iff, Until, Release, Then)

Out = np.ndarray | None


class _Rules:
    """One semantics: how each node combines its children's arrays ``(batch, T)``.

    Every handler may write its result into ``out`` (which may be one of its inputs, read
    before it is overwritten) or, when ``out`` is None, into a new array from ``ws``. The
    ``*_first`` handlers take whole operands and return the value at t = 0, ``(batch, 1)``.
    """

    # Each semantics defines these (some as static methods); ``node`` dispatches to them.
    constant: Callable[[bool, tuple[int, int]], np.ndarray]
    prop: Callable[[np.ndarray], np.ndarray]
    predicate: Callable[[Predicate, np.ndarray], np.ndarray]
    negation: Callable[..., np.ndarray]  # (p, out=None)
    until: Callable[..., np.ndarray]  # (p, q, out=None)
    until_first: Callable[[np.ndarray, np.ndarray], np.ndarray]

    def __init__(self) -> None:
        self.ws = Workspace()

    def fresh(self, out: Out, like: np.ndarray) -> np.ndarray:
        return self.ws.like(like) if out is None else out

    def node(self, f: Formula, data: Signals, args: list[np.ndarray], out: Out, first: bool) -> np.ndarray:
        """``f``'s array from its children's; ``first``: at t = 0 only, shape ``(batch, 1)``."""
        if isinstance(f, Const):
            return self.constant(f.value, (data.shape[0], 1) if first else data.shape)
        if isinstance(f, Prop):
            values = data.values[f.name]
            return self.prop(values[:, :1] if first else values)
        if isinstance(f, Predicate):
            lhs = _check_finite(f, "left side", self.lhs(f, data, first), data.batched)
            with np.errstate(over="ignore"):
                result = self.predicate(f, lhs)
            return _check_finite(f, "robustness", result, data.batched) if result.dtype.kind == "f" else result
        handler: Callable[..., np.ndarray] = getattr(self, _METHOD[type(f)])
        return handler(*args, out=out)

    def lhs(self, f: Predicate, data: Signals, first: bool) -> np.ndarray:
        """``sum(coef * signal)``, left to right as written (at t = 0 only if ``first``)."""
        steps = slice(0, 1) if first else slice(None)
        (coef, name), *rest = f.terms
        signal = data.values[name][:, steps]
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported by _check_finite
            total = np.multiply(signal, coef, out=self.ws.like(signal))
            for coef, name in rest:
                total += coef * data.values[name][:, steps]
        return total

    def fold(self, ufunc: np.ufunc, args: tuple[np.ndarray, ...], out: Out) -> np.ndarray:
        """``ufunc`` over a chain's operands, pairwise into one buffer (min, max, and, or
        are associative and commutative, so the operand ``out`` may be taken first)."""
        if out is not None and any(arg is out for arg in args):
            args = (out, *(arg for arg in args if arg is not out))
        result = ufunc(args[0], args[1], out=self.fresh(out, args[0]))
        for arg in args[2:]:
            ufunc(result, arg, out=result)
        return result

    def release(self, p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        not_p = self.negation(p)
        not_q = self.negation(q, out=out)
        result = self.until(not_p, not_q, out=not_q)
        self.ws.recycle(not_p)
        return self.negation(result, out=result)

    def release_first(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        not_p, not_q = self.negation(p), self.negation(q)
        result = self.until_first(not_p, not_q)
        self.ws.recycle(not_p)
        self.ws.recycle(not_q)
        return self.negation(result, out=result)


class _RobustnessRules(_Rules):
    def __init__(self, rho_max: float) -> None:
        super().__init__()
        self.rho_max = rho_max

    def constant(self, value: bool, shape: tuple[int, int]) -> np.ndarray:
        out = self.ws.empty(shape)
        out.fill(self.rho_max if value else -self.rho_max)
        return out

    def prop(self, values: np.ndarray) -> np.ndarray:
        return values

    @staticmethod
    def predicate(f: Predicate, lhs: np.ndarray) -> np.ndarray:
        if f.upper:
            return np.subtract(f.bound, lhs, out=lhs)
        return np.subtract(lhs, f.bound, out=lhs)

    def negation(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return np.negative(p, out=self.fresh(out, p))

    def conjunction(self, *args: np.ndarray, out: Out = None) -> np.ndarray:
        return self.fold(np.minimum, args, out)

    def disjunction(self, *args: np.ndarray, out: Out = None) -> np.ndarray:
        return self.fold(np.maximum, args, out)

    def implication(self, p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        not_p = np.negative(p, out=self.fresh(None if out is q else out, p))
        return np.maximum(not_p, q, out=not_p)

    def equivalence(self, p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        # max(min(p, q), min(-p, -q)), with min(-p, -q) = -max(p, q) exactly
        both = np.minimum(p, q, out=self.ws.like(p))
        neither = np.maximum(p, q, out=self.fresh(out, p))
        np.negative(neither, out=neither)
        np.maximum(both, neither, out=neither)
        self.ws.recycle(both)
        return neither

    def next(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return shift(p, -self.rho_max, self.fresh(out, p))

    def weak_next(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return shift(p, self.rho_max, self.fresh(out, p))

    def eventually(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return suffix(np.maximum, p, self.fresh(out, p))

    def always(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return suffix(np.minimum, p, self.fresh(out, p))

    def until(self, p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        # w(t) = max over t' >= t of min(q(t'), min of p over [t, t')) without the empty-min
        # rule satisfies w(t) = max(q(t), min(p(t), w(t+1))), w(T) = -inf: a clamp scan.
        # The definition differs only at t' = t, where the empty min clips q at rho_max;
        # that matters only where q exceeds rho_max, so the fix-up is paid only then.
        if not q.max() > self.rho_max:
            return clamp_scan(q, p, self.fresh(out, p), self.ws)
        later = clamp_scan(q, p, self.ws.like(p), self.ws)
        shift(later, -np.inf, later)
        np.minimum(later, p, out=later)
        clipped = np.minimum(q, self.rho_max, out=self.fresh(out, p))
        np.maximum(clipped, later, out=clipped)
        self.ws.recycle(later)
        return clipped

    def then(self, p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        # v(t) = max over t' >= t of min(q(t'), max of p over [t, t')). At t' = t the inner
        # max is empty (-rho_max); for t' > t the pairs t <= t'' < t' give
        # max over t'' >= t of min(p(t''), max of q over (t'', T)), with no pair at T-1.
        pairs = suffix(np.maximum, q, self.ws.like(q))
        shift(pairs, -np.inf, pairs)
        np.minimum(p, pairs, out=pairs)
        suffix(np.maximum, pairs, pairs)
        first = np.minimum(q, -self.rho_max, out=self.fresh(out, q))
        np.maximum(first, pairs, out=first)
        self.ws.recycle(pairs)
        return first

    def next_first(self, p: np.ndarray) -> np.ndarray:
        return p[:, 1:2].copy() if p.shape[1] > 1 else np.full((p.shape[0], 1), -self.rho_max)

    def weak_next_first(self, p: np.ndarray) -> np.ndarray:
        return p[:, 1:2].copy() if p.shape[1] > 1 else np.full((p.shape[0], 1), self.rho_max)

    @staticmethod
    def eventually_first(p: np.ndarray) -> np.ndarray:
        return p.max(axis=1, keepdims=True)

    @staticmethod
    def always_first(p: np.ndarray) -> np.ndarray:
        return p.min(axis=1, keepdims=True)

    def until_first(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # max(min(q(0), rho_max), max over t' >= 1 of min(q(t'), min of p over [0, t')))
        return first_witness(np.minimum, p, q, np.minimum(q[:, :1], self.rho_max), self.ws)

    def then_first(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # max(min(q(0), -rho_max), max over t' >= 1 of min(q(t'), max of p over [0, t')))
        return first_witness(np.maximum, p, q, np.minimum(q[:, :1], -self.rho_max), self.ws)


class _BooleanRules(_Rules):
    def constant(self, value: bool, shape: tuple[int, int]) -> np.ndarray:
        return np.full(shape, value)

    @staticmethod
    def prop(values: np.ndarray) -> np.ndarray:
        return values > 0

    def predicate(self, f: Predicate, lhs: np.ndarray) -> np.ndarray:
        compare = {"<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater}[f.op]
        result = compare(lhs, f.bound)
        self.ws.recycle(lhs)
        return result

    @staticmethod
    def negation(p: np.ndarray, out: Out = None) -> np.ndarray:
        return np.logical_not(p, out=out)

    def conjunction(self, *args: np.ndarray, out: Out = None) -> np.ndarray:
        return self.fold(np.logical_and, args, out)

    def disjunction(self, *args: np.ndarray, out: Out = None) -> np.ndarray:
        return self.fold(np.logical_or, args, out)

    @staticmethod
    def implication(p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        return np.logical_or(np.logical_not(p), q, out=out)

    @staticmethod
    def equivalence(p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        return np.equal(p, q, out=out)

    def next(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return shift(p, False, self.fresh(out, p))

    def weak_next(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return shift(p, True, self.fresh(out, p))

    def eventually(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return suffix(np.logical_or, p, self.fresh(out, p))

    def always(self, p: np.ndarray, out: Out = None) -> np.ndarray:
        return suffix(np.logical_and, p, self.fresh(out, p))

    @staticmethod
    def until(p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        # Holds at t iff the first q at or after t comes no later than the first !p.
        first_q = next_index(q)
        holds = np.less_equal(first_q, next_index(~p), out=out)
        return np.logical_and(holds, first_q < q.shape[1], out=holds)

    @staticmethod
    def then(p: np.ndarray, q: np.ndarray, out: Out = None) -> np.ndarray:
        # Holds at t iff some q comes strictly after the first p at or after t.
        steps = np.arange(q.shape[1])
        last_q = np.where(q, steps, -1).max(axis=1, keepdims=True)
        return np.less(next_index(p), last_q, out=out)

    @staticmethod
    def next_first(p: np.ndarray) -> np.ndarray:
        return p[:, 1:2].copy() if p.shape[1] > 1 else np.zeros((p.shape[0], 1), dtype=bool)

    @staticmethod
    def weak_next_first(p: np.ndarray) -> np.ndarray:
        return p[:, 1:2].copy() if p.shape[1] > 1 else np.ones((p.shape[0], 1), dtype=bool)

    @staticmethod
    def eventually_first(p: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, p.any(axis=1, keepdims=True))

    @staticmethod
    def always_first(p: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, p.all(axis=1, keepdims=True))

    @staticmethod
    def until_first(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # some q, and no !p before the first one
        return q.any(axis=1, keepdims=True) & (first_index(q) <= first_index(~p))

    @staticmethod
    def then_first(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # the first p comes before the last q
        last_q = q.shape[1] - 1 - first_index(q[:, ::-1])
        return q.any(axis=1, keepdims=True) & (first_index(p) < last_q)
