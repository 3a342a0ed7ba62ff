"""Properties of the semantics, each against an oracle that does not share tlkit's code.

The oracles are written here straight from the definitions in the semantics table of docs/language.md
(paper eq. 2.5): one Python float per time step, plain loops, the empty-min/empty-max rules spelled
out. They are slow on purpose; tlkit's vectorized evaluation must agree with them exactly.
"""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.strategies import PROP_NAMES, formulas, traces
from tlkit import parse, robustness, satisfies
from tlkit.errors import ParseError
from tlkit.formula import (
    Always,
    And,
    Const,
    Eventually,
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
)
from tlkit.kernels import Workspace
from tlkit.semantics import DEFAULT_RHO_MAX

# ---------------------------------------------------------------------------------------
# The oracles


def _lhs(f: Predicate, trace: dict[str, list[float]], t: int) -> float:
    """sum(coef * signal) at t, left to right as written."""
    (coef, name), *rest = f.terms
    total = coef * trace[name][t]
    for coef, name in rest:
        total += coef * trace[name][t]
    return total


class NaiveRobustness:
    """rho(f, t) on one trace, memoized per (node, t); every rule is the textbook one."""

    def __init__(self, trace: dict[str, np.ndarray], rho_max: float) -> None:
        self.trace = {name: [float(v) for v in values] for name, values in trace.items()}
        self.length = len(next(iter(self.trace.values())))
        self.rho_max = rho_max
        self.memo: dict[tuple[object, int], float] = {}

    def __call__(self, f, t: int) -> float:
        key = (f, t)
        if key not in self.memo:
            self.memo[key] = self._rho(f, t)
        return self.memo[key]

    def _rho(self, f, t: int) -> float:  # noqa: C901 - one branch per operator, on purpose
        R, end = self.rho_max, self.length
        if isinstance(f, Const):
            return R if f.value else -R
        if isinstance(f, Prop):
            return self.trace[f.name][t]
        if isinstance(f, Predicate):
            lhs = _lhs(f, self.trace, t)
            return f.bound - lhs if f.op in ("<=", "<") else lhs - f.bound
        if isinstance(f, Not):
            return -self(f.arg, t)
        if isinstance(f, And):
            return min(self(f.left, t), self(f.right, t))
        if isinstance(f, Or):
            return max(self(f.left, t), self(f.right, t))
        if isinstance(f, Implies):
            return max(-self(f.left, t), self(f.right, t))
        if isinstance(f, Iff):
            p, q = self(f.left, t), self(f.right, t)
            return max(min(p, q), min(-p, -q))
        if isinstance(f, Next):
            return self(f.arg, t + 1) if t + 1 < end else -R
        if isinstance(f, WeakNext):
            return self(f.arg, t + 1) if t + 1 < end else R
        if isinstance(f, Eventually):
            return max(self(f.arg, k) for k in range(t, end))
        if isinstance(f, Always):
            return min(self(f.arg, k) for k in range(t, end))
        if isinstance(f, Until):
            # max over t' >= t of min(q(t'), min of p over [t, t')); the empty min is +R
            return self._outer(max, min, f.left, f.right, t, inner=min, empty=R)
        if isinstance(f, Release):
            # the dual: min over t' >= t of max(q(t'), max of p over [t, t')); the empty max is -R
            return self._outer(min, max, f.left, f.right, t, inner=max, empty=-R)
        if isinstance(f, Then):
            # as until with the inner min replaced by max; the empty max is -R
            return self._outer(max, min, f.left, f.right, t, inner=max, empty=-R)
        raise AssertionError(f"no rule for {f!r}")

    def _outer(self, outer, combine, p, q, t: int, *, inner, empty: float) -> float:
        """outer over t' in [t, T) of combine(q(t'), inner of p over [t, t')).

        ``before`` is the inner min/max over [t, t'), grown one step at a time; it is
        ``empty`` only while that range is empty (at t' = t).
        """
        result = None
        before = empty
        for t2 in range(t, self.length):
            value = combine(self(q, t2), before)
            result = value if result is None else outer(result, value)
            before = self(p, t2) if t2 == t else inner(before, self(p, t2))
        return result

    def signal(self, f) -> np.ndarray:
        return np.array([self(f, t) for t in range(self.length)])


class NaiveTruth:
    """LTLf truth at step t with strong next, memoized per (node, t)."""

    def __init__(self, trace: dict[str, np.ndarray]) -> None:
        self.trace = {name: [float(v) for v in values] for name, values in trace.items()}
        self.length = len(next(iter(self.trace.values())))
        self.memo: dict[tuple[object, int], bool] = {}

    def __call__(self, f, t: int) -> bool:
        key = (f, t)
        if key not in self.memo:
            self.memo[key] = self._holds(f, t)
        return self.memo[key]

    def _holds(self, f, t: int) -> bool:  # noqa: C901
        end = self.length
        if isinstance(f, Const):
            return f.value
        if isinstance(f, Prop):
            return self.trace[f.name][t] > 0
        if isinstance(f, Predicate):
            lhs = _lhs(f, self.trace, t)
            return {"<=": lhs <= f.bound, "<": lhs < f.bound, ">=": lhs >= f.bound, ">": lhs > f.bound}[f.op]
        if isinstance(f, Not):
            return not self(f.arg, t)
        if isinstance(f, And):
            return self(f.left, t) and self(f.right, t)
        if isinstance(f, Or):
            return self(f.left, t) or self(f.right, t)
        if isinstance(f, Implies):
            return (not self(f.left, t)) or self(f.right, t)
        if isinstance(f, Iff):
            return self(f.left, t) == self(f.right, t)
        if isinstance(f, Next):
            return t + 1 < end and self(f.arg, t + 1)
        if isinstance(f, WeakNext):
            return t + 1 >= end or self(f.arg, t + 1)
        if isinstance(f, Eventually):
            return any(self(f.arg, k) for k in range(t, end))
        if isinstance(f, Always):
            return all(self(f.arg, k) for k in range(t, end))
        if isinstance(f, Until):  # q at some t' >= t, p at every step of [t, t')
            for t2 in range(t, end):
                if self(f.right, t2):
                    return True
                if not self(f.left, t2):
                    return False
            return False
        if isinstance(f, Release):  # q at every t' >= t up to and including the first p
            for t2 in range(t, end):
                if not self(f.right, t2):
                    return False
                if self(f.left, t2):
                    return True
            return True
        if isinstance(f, Then):  # p at some step, q at a strictly later one
            seen_p = False
            for t2 in range(t, end):
                if seen_p and self(f.right, t2):
                    return True
                seen_p = seen_p or self(f.left, t2)
            return False
        raise AssertionError(f"no rule for {f!r}")

    def signal(self, f) -> np.ndarray:
        return np.array([self(f, t) for t in range(self.length)])


# ---------------------------------------------------------------------------------------
# Strategies local to these properties

#: Small values of rho_max make signals exceed it, which exercises the clipping rules.
RHO_MAX = st.sampled_from([DEFAULT_RHO_MAX, 0.5, 1.0, 1.5, 3.0])
#: Lengths around the block sizes of the vectorized until scan, and the classic corner cases.
SPECIAL_LENGTHS = (1, 2, 3, 4, 5, 15, 16, 17, 24, 25, 26, 35, 36, 37, 48, 49, 50, 63, 64, 65, 99, 100, 101,
                   143, 144, 145, 168, 169, 170, 199, 200)
TEMPORAL_UNARY = (Not, Next, WeakNext, Eventually, Always)
TEMPORAL_BINARY = (And, Or, Until, Release, Then)


def long_traces(names=PROP_NAMES) -> st.SearchStrategy[dict[str, np.ndarray]]:
    """Traces of the special lengths with values from a small set (ties and zeros)."""

    def build(length: int) -> st.SearchStrategy[dict[str, np.ndarray]]:
        seeds = st.integers(0, 2**32 - 1)
        return seeds.map(
            lambda seed: {
                name: np.random.default_rng([seed, i]).choice([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0], length)
                for i, name in enumerate(names)
            }
        )

    return st.sampled_from(SPECIAL_LENGTHS).flatmap(build)


def per_trace(trace: dict[str, np.ndarray], row: int) -> dict[str, np.ndarray]:
    return {name: values[row] for name, values in trace.items()}


# ---------------------------------------------------------------------------------------
# Vectorized robustness == the naive evaluator


@given(formulas(with_predicates=True, max_leaves=8), traces(), RHO_MAX)
@settings(max_examples=200)
def test_robustness_equals_naive_evaluator(f, trace, rho_max):
    expected = NaiveRobustness(trace, rho_max).signal(f)
    got = robustness(f, trace, every_step=True, rho_max=rho_max)
    np.testing.assert_array_equal(got, expected)
    assert robustness(f, trace, rho_max=rho_max) == expected[0]


@given(formulas(unary=TEMPORAL_UNARY, binary=TEMPORAL_BINARY, with_constants=False, max_leaves=5), long_traces(),
       RHO_MAX)
@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
def test_robustness_equals_naive_evaluator_on_long_traces(f, trace, rho_max):
    expected = NaiveRobustness(trace, rho_max).signal(f)
    np.testing.assert_array_equal(robustness(f, trace, every_step=True, rho_max=rho_max), expected)
    assert robustness(f, trace, rho_max=rho_max) == expected[0]  # the t = 0 path reduces instead of scanning


@pytest.mark.parametrize("text", ["a U b", "a T b", "a R b", "(a U b) U c", "a U (b T c)", "!(a U !b) T (c R a)"])
@pytest.mark.parametrize("length", SPECIAL_LENGTHS)
def test_until_then_release_at_every_special_length(text, length):
    rng = np.random.default_rng(length)
    trace = {name: rng.choice([-2.0, -1.0, 0.0, 1.0, 2.0], length) for name in PROP_NAMES}
    f = parse(text)
    for rho_max in (DEFAULT_RHO_MAX, 1.0):
        expected = NaiveRobustness(trace, rho_max).signal(f)
        np.testing.assert_array_equal(robustness(f, trace, every_step=True, rho_max=rho_max), expected)
        assert robustness(f, trace, rho_max=rho_max) == expected[0]
    truth = NaiveTruth(trace).signal(f)
    np.testing.assert_array_equal(satisfies(f, trace, every_step=True), truth)
    assert satisfies(f, trace) is bool(truth[0])


@pytest.mark.parametrize("length", [17, 26, 37, 101, 170, 1000, 4099])
def test_until_then_release_on_long_batches_equal_the_oracle_per_trace(length):
    rng = np.random.default_rng(length)
    trace = {name: rng.choice([-2.0, -1.0, 0.0, 1.0, 2.0], (3, length)) for name in PROP_NAMES}
    f = parse("(a U b) & (b T c) & (c R !a) & (X a U G b)")
    rho = robustness(f, trace, every_step=True)
    np.testing.assert_array_equal(robustness(f, trace), rho[:, 0])
    for row in range(3):
        one = per_trace(trace, row)
        if length <= 200:
            expected = NaiveRobustness(one, DEFAULT_RHO_MAX).signal(f)
        else:  # too long for the quadratic oracle: the one-trace evaluation, itself checked above
            expected = robustness(f, one, every_step=True)
        np.testing.assert_array_equal(rho[row], expected)


def test_until_on_a_very_long_trace_matches_the_backward_recursion():
    # Too long for the quadratic oracle: a plain Python loop over the recursion
    # w(t) = max(q(t), min(p(t), w(t+1))), w(T) = -R, which unrolls to the definition
    # except at t' = t, where the definition clips q at R (the empty min).
    length, rho_max = 123_457, 1.5
    rng = np.random.default_rng(7)
    p, q = rng.normal(0, 1, length), rng.normal(0, 1, length)
    w = [0.0] * (length + 1)
    w[length] = -rho_max
    for t in range(length - 1, -1, -1):
        w[t] = max(q[t], min(p[t], w[t + 1]))
    expected = [max(min(q[t], rho_max), min(p[t], w[t + 1])) for t in range(length)]
    got = robustness(parse("p U q"), {"p": p, "q": q}, every_step=True, rho_max=rho_max)
    np.testing.assert_array_equal(got, expected)


# ---------------------------------------------------------------------------------------
# Buffer reuse: tlkit overwrites and recycles intermediate arrays within one evaluation


@given(formulas(with_predicates=True, max_leaves=10), traces(), RHO_MAX)
@settings(max_examples=200)
def test_recycling_every_intermediate_array_changes_nothing(f, trace, rho_max):
    # Normally only arrays of 4096+ elements are recycled; recycle all of them here, so
    # that any aliasing mistake shows up on traces small enough for the oracle.
    with mock.patch.object(Workspace, "MIN_SIZE", 1):
        rho = robustness(f, trace, every_step=True, rho_max=rho_max)
        first = robustness(f, trace, rho_max=rho_max)
        holds = satisfies(f, trace, every_step=True)
    expected = NaiveRobustness(trace, rho_max).signal(f)
    np.testing.assert_array_equal(rho, expected)
    assert first == expected[0]
    np.testing.assert_array_equal(holds, NaiveTruth(trace).signal(f))


@given(formulas(with_predicates=True, max_leaves=10), st.integers(0, 2**32 - 1))
@settings(max_examples=60)
def test_large_batches_equal_their_rows(f, seed):
    # 60 x 120 = 7200 elements per signal: the real recycling threshold is crossed, while
    # each row alone (120 elements) is not.
    rng = np.random.default_rng(seed)
    trace = {name: rng.choice([-2.0, -1.0, 0.0, 0.5, 2.0], (60, 120)) for name in PROP_NAMES + ("x", "y")}
    rho, first = robustness(f, trace, every_step=True), robustness(f, trace)
    holds = satisfies(f, trace, every_step=True)
    for row in (0, 31, 59):
        one = per_trace(trace, row)
        np.testing.assert_array_equal(rho[row], robustness(f, one, every_step=True))
        assert first[row] == robustness(f, one)
        np.testing.assert_array_equal(holds[row], satisfies(f, one, every_step=True))


# ---------------------------------------------------------------------------------------
# Boolean truth == the naive evaluator; the sign theorem


@given(formulas(with_predicates=True, max_leaves=8), traces())
@settings(max_examples=200)
def test_satisfies_equals_naive_evaluator(f, trace):
    expected = NaiveTruth(trace).signal(f)
    got = satisfies(f, trace, every_step=True)
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, expected)
    assert satisfies(f, trace) is bool(expected[0])


@given(formulas(unary=TEMPORAL_UNARY, binary=TEMPORAL_BINARY, with_constants=False, max_leaves=5), long_traces())
@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
def test_satisfies_equals_naive_evaluator_on_long_traces(f, trace):
    truth = NaiveTruth(trace).signal(f)
    np.testing.assert_array_equal(satisfies(f, trace, every_step=True), truth)
    assert satisfies(f, trace) is bool(truth[0])


@given(formulas(with_predicates=True, max_leaves=10), traces(), RHO_MAX)
@settings(max_examples=200)
def test_sign_theorem(f, trace, rho_max):
    rho = robustness(f, trace, every_step=True, rho_max=rho_max)
    holds = satisfies(f, trace, every_step=True)
    assert not np.any((rho > 0) & ~holds), "positive robustness on a violating step"
    assert not np.any((rho < 0) & holds), "negative robustness on a satisfying step"


def test_sign_theorem_says_nothing_at_zero():
    # Robustness 0 happens both on satisfied and on violated steps: the boundary.
    assert robustness(parse("x <= 3"), {"x": np.array([3.0])}) == 0.0
    assert satisfies(parse("x <= 3"), {"x": np.array([3.0])}) is True
    assert robustness(parse("x < 3"), {"x": np.array([3.0])}) == 0.0
    assert satisfies(parse("x < 3"), {"x": np.array([3.0])}) is False


# ---------------------------------------------------------------------------------------
# Batches


@given(formulas(with_predicates=True, max_leaves=8), st.integers(1, 4).flatmap(lambda b: traces(batch=b)),
       RHO_MAX)
@settings(max_examples=150)
def test_batch_equals_per_trace(f, trace, rho_max):
    rows = next(iter(trace.values())).shape[0]
    rho = robustness(f, trace, every_step=True, rho_max=rho_max)
    first = robustness(f, trace, rho_max=rho_max)
    holds = satisfies(f, trace, every_step=True)
    assert rho.shape == holds.shape == next(iter(trace.values())).shape
    assert first.shape == satisfies(f, trace).shape == (rows,)
    for row in range(rows):
        one = per_trace(trace, row)
        np.testing.assert_array_equal(rho[row], robustness(f, one, every_step=True, rho_max=rho_max))
        assert first[row] == robustness(f, one, rho_max=rho_max)
        np.testing.assert_array_equal(holds[row], satisfies(f, one, every_step=True))


# ---------------------------------------------------------------------------------------
# The parser on arbitrary text

SYNTAX_ALPHABET = st.sampled_from(list("()!&|-<>=[]~/\\\"*+.eE ab_xXFGURTW01239\t\r\n") + ["X[!]", "<->", "->"])


@given(st.text())
@settings(max_examples=300)
def test_random_text_raises_only_parse_error(text):
    try:
        parse(text)
    except ParseError:
        pass


@given(st.lists(SYNTAX_ALPHABET, max_size=40).map("".join))
@settings(max_examples=500)
def test_random_near_formulas_raise_only_parse_error(text):
    try:
        f = parse(text)
    except ParseError:
        return
    from tlkit.printer import to_text

    assert parse(to_text(f)) == f


# ---------------------------------------------------------------------------------------
# A real peer: rtamt's discrete-time offline monitor, with its strong next sX

RTAMT_UNARY = (Not, Next, Eventually, Always)
RTAMT_BINARY = (And, Or, Until)


def to_rtamt(f) -> str:
    if isinstance(f, Prop):
        return f.name
    if isinstance(f, Not):
        return f"not({to_rtamt(f.arg)})"
    if isinstance(f, Next):
        return f"sX({to_rtamt(f.arg)})"
    if isinstance(f, Eventually):
        return f"eventually({to_rtamt(f.arg)})"
    if isinstance(f, Always):
        return f"always({to_rtamt(f.arg)})"
    word = {And: "and", Or: "or", Until: "until"}[type(f)]
    return f"({to_rtamt(f.left)}) {word} ({to_rtamt(f.right)})"


def rtamt_robustness(f, trace: dict[str, np.ndarray]) -> np.ndarray:
    rtamt = pytest.importorskip("rtamt")
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in trace:
        spec.declare_var(name, "float")
    spec.spec = to_rtamt(f)
    spec.parse()
    length = len(next(iter(trace.values())))
    dataset = {"time": list(range(length)), **{name: [float(v) for v in values] for name, values in trace.items()}}
    return np.array([value for _, value in spec.evaluate(dataset)])


@given(formulas(unary=RTAMT_UNARY, binary=RTAMT_BINARY, with_constants=False, max_leaves=6),
       traces(PROP_NAMES, min_length=2, max_length=10))
@settings(max_examples=80, suppress_health_check=[HealthCheck.too_slow])
def test_robustness_equals_rtamt_with_strong_next(f, trace):
    # rtamt has no rho_max: its strong next is -inf at the last step. With signals far
    # inside [-rho_max, rho_max], tlkit's value is rtamt's with +-inf read as +-rho_max.
    ours = robustness(f, trace, every_step=True)
    theirs = np.clip(rtamt_robustness(f, trace), -DEFAULT_RHO_MAX, DEFAULT_RHO_MAX)
    np.testing.assert_array_equal(ours, theirs)


def test_rtamt_cross_check_can_fail():
    # The comparison is sharp: weak next (+inf at the end in rtamt's X) would not pass.
    f, trace = parse("X a"), {"a": np.array([1.0, 2.0])}
    assert robustness(f, trace, every_step=True)[-1] == -DEFAULT_RHO_MAX
    assert rtamt_robustness(f, trace)[-1] == -math.inf
