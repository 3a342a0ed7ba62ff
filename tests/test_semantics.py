"""Robustness and truth of every operator on small traces, with values worked out by hand.

R is rho_max (1e9 unless a test says otherwise). Each case lists the robustness signal
(every step) and the truth signal; the comments show the arithmetic.
"""

from __future__ import annotations

import numpy as np
import pytest

from tlkit import DEFAULT_RHO_MAX, PredicateOverflowError, TraceError, parse, robustness, satisfies

R = 1e9


def arr(*values: float) -> np.ndarray:
    return np.array(values, dtype=float)


def check(text: str, trace: dict[str, np.ndarray], rho: list[float], holds: list[bool], rho_max: float = R) -> None:
    f = parse(text)
    np.testing.assert_array_equal(robustness(f, trace, every_step=True, rho_max=rho_max), rho)
    np.testing.assert_array_equal(satisfies(f, trace, every_step=True), holds)
    first = robustness(f, trace, rho_max=rho_max)
    assert type(first) is float and first == rho[0]
    assert satisfies(f, trace) is holds[0]


def test_default_rho_max():
    assert DEFAULT_RHO_MAX == R


# ---------------------------------------------------------------------------------------
# Atoms


@pytest.mark.parametrize(("text", "value"), [("true", R), ("false", -R), ("1", R), ("0", -R)])
def test_constants(text, value):
    check(text, {"a": arr(1, 2)}, [value, value], [value > 0] * 2)
    check(text, {"a": arr(1, 2)}, [value / R * 5] * 2, [value > 0] * 2, rho_max=5.0)


def test_bare_proposition_is_its_signal_and_zero_is_false():
    check("a", {"a": arr(0.5, -1, 0)}, [0.5, -1, 0], [True, False, False])


@pytest.mark.parametrize(
    ("text", "rho", "holds"),
    [
        ("x <= 3", [2, 0, -2], [True, True, False]),  # 3 - x; x = 3 is on the boundary and holds
        ("x < 3", [2, 0, -2], [True, False, False]),  # same robustness, strict truth
        ("x >= 3", [-2, 0, 2], [False, True, True]),  # x - 3
        ("x > 3", [-2, 0, 2], [False, False, True]),
        ("2*x - y <= 1", [-0.5, -1, 1], [False, False, True]),  # lhs = 1.5, 2, 0
        ("-x + 0.5*y > -2", [1.25, 1, 2], [True, True, True]),  # lhs = -0.75, -1, 0
        ("x - x >= 0", [0, 0, 0], [True, True, True]),
    ],
)
def test_predicates(text, rho, holds):
    check(text, {"x": arr(1, 3, 5), "y": arr(0.5, 4, 10)}, rho, holds)


# ---------------------------------------------------------------------------------------
# Boolean connectives: a = [1, -2, 3], b = [2, 0.5, -1]

AB = {"a": arr(1, -2, 3), "b": arr(2, 0.5, -1)}


@pytest.mark.parametrize(
    ("text", "rho", "holds"),
    [
        ("!a", [-1, 2, -3], [False, True, False]),
        ("!!a", [1, -2, 3], [True, False, True]),
        ("a & b", [1, -2, -1], [True, False, False]),  # min
        ("a | b", [2, 0.5, 3], [True, True, True]),  # max
        ("a -> b", [2, 2, -1], [True, True, False]),  # max(-a, b)
        ("a <-> b", [1, -0.5, -1], [True, False, False]),  # max(min(a, b), min(-a, -b))
        ("!(a & b) <-> !a | !b", [1, 2, 1], [True, True, True]),
    ],
)
def test_boolean_connectives(text, rho, holds):
    check(text, AB, rho, holds)


# ---------------------------------------------------------------------------------------
# Next


def test_strong_next_is_minus_rho_max_at_the_last_step():
    check("X a", {"a": arr(1, -2, 3)}, [-2, 3, -R], [False, True, False])


def test_weak_next_is_plus_rho_max_at_the_last_step():
    check("WX a", {"a": arr(1, -2, 3)}, [-2, 3, R], [False, True, True])


def test_next_next_and_negated_next():
    check("X X a", {"a": arr(1, -2, 3)}, [3, -R, -R], [True, False, False])
    check("!X a", {"a": arr(1, -2, 3)}, [2, -3, R], [True, False, True])  # = WX !a


def test_next_respects_rho_max():
    check("X a", {"a": arr(5)}, [-2], [False], rho_max=2.0)
    check("WX a", {"a": arr(5)}, [2], [True], rho_max=2.0)


# ---------------------------------------------------------------------------------------
# Eventually, always


def test_eventually_is_the_max_over_the_rest():
    check("F a", {"a": arr(-1, 2, -3, 0.5)}, [2, 2, 0.5, 0.5], [True, True, True, True])


def test_always_is_the_min_over_the_rest():
    check("G a", {"a": arr(-1, 2, -3, 0.5)}, [-3, -3, -3, 0.5], [False, False, False, True])


def test_eventually_always_and_always_eventually():
    check("F G a", {"a": arr(-1, 2, -3, 0.5)}, [0.5, 0.5, 0.5, 0.5], [True] * 4)
    check("G F a", {"a": arr(3, -1, -2)}, [-2, -2, -2], [False] * 3)


# ---------------------------------------------------------------------------------------
# Until: max over t' >= t of min(q(t'), min of p over [t, t')), the empty min being R


def test_until():
    # t=3: min(-3, R) = -3
    # t=2: max(min(0.5, R), min(-3, p2=-1)) = 0.5
    # t=1: max(-2, min(0.5, p1=1), min(-3, -1)) = 0.5
    # t=0: max(-1, min(-2, 2), min(0.5, min(2, 1)), ...) = 0.5
    check("p U q", {"p": arr(2, 1, -1, 3), "q": arr(-1, -2, 0.5, -3)}, [0.5, 0.5, 0.5, -3], [True, True, True, False])


def test_until_satisfied_at_t0_needs_nothing_of_p():
    # t=0: t'=0 gives min(q0, R) = 1 (the empty min); t'=1 gives min(-1, p0) = -5
    check("p U q", {"p": arr(-5, -5), "q": arr(1, -1)}, [1, -1], [True, False])


def test_until_blocked_by_p_before_q():
    # q only at t=3; p fails at t=1, so from t <= 1 every witness is capped by p1 = -1
    check("p U q", {"p": arr(2, -1, 3, 3), "q": arr(-1, -1, -1, 4)}, [-1, -1, 3, 4], [False, False, True, True])


def test_until_never_satisfied():
    # q never positive: the best witness is q itself at t' = t (p is high everywhere)
    check("p U q", {"p": arr(5, 5, 5), "q": arr(-1, -2, -3)}, [-1, -2, -3], [False, False, False])


def test_until_empty_min_clips_q_at_rho_max_only_at_t_prime_equal_t():
    # R = 2. t=1: min(5, R) = 2. t=0: max(min(-1, R), min(5, p0=10)) = 5: the later
    # witness has a non-empty min and is not clipped.
    check("p U q", {"p": arr(10, 10), "q": arr(-1, 5)}, [5, 2], [True, True], rho_max=2.0)
    # t=0: max(min(5, R), min(-1, p0=1)) = 2
    check("p U q", {"p": arr(1, 1), "q": arr(5, -1)}, [2, -1], [True, False], rho_max=2.0)
    # One step, q far below -R: only t' = 0 exists, min(-3, R) = -3 (no phantom step after the end)
    check("p U q", {"p": arr(-2), "q": arr(-3)}, [-3], [False], rho_max=1.0)


def test_until_with_true_is_eventually_clipped_at_rho_max():
    check("true U a", {"a": arr(-1, 3, 0.5)}, [3, 3, 0.5], [True, True, True])
    check("true U a", {"a": arr(-1, 3, 0.5)}, [2, 2, 0.5], [True, True, True], rho_max=2.0)


def test_release_is_the_dual_of_until():
    # !p = [1, -3, 2], !q = [-2, -1, 1]; (!p U !q) = [-1, -1, 1]; negated:
    check("p R q", {"p": arr(-1, 3, -2), "q": arr(2, 1, -1)}, [1, 1, -1], [True, True, False])


# ---------------------------------------------------------------------------------------
# Then: max over t' >= t of min(q(t'), max of p over [t, t')), the empty max being -R


def test_then_needs_p_strictly_before_q():
    # p and q at the same single step: the only t' is t, whose inner max is empty (-R)
    check("p T q", {"p": arr(1), "q": arr(1)}, [-R], [False])
    # both hold at step 1 only; p at 0 is false: t=0 gives max(-R, min(q1, p0)) = -1
    check("p T q", {"p": arr(-1, 1), "q": arr(-1, 1)}, [-1, -R], [False, False])


def test_then_p_then_q():
    # t=0: max(min(q0, -R), min(q1=2, max(p0)=1)) = 1; t=1: min(2, -R) = -R
    check("p T q", {"p": arr(1, -1), "q": arr(-1, 2)}, [1, -R], [True, False])


def test_then_q_before_p_fails():
    check("p T q", {"p": arr(-1, 2), "q": arr(3, -1)}, [-1, -R], [False, False])


def test_then_takes_the_best_p_before_each_q():
    # q at t'=3 sees max(p0..p2) = 2; q at t'=1 sees p0 = 0.5
    check("p T q", {"p": arr(0.5, 2, -1, -1), "q": arr(-1, 1, -1, 3)}, [2, 2, -1, -R], [True, True, False, False])


def test_then_below_minus_rho_max():
    # R = 1. t=1: min(-4, -R) = -4. t=0: max(min(-3, -R), min(-4, p0=5)) = -3
    check("p T q", {"p": arr(5, -5), "q": arr(-3, -4)}, [-3, -4], [False, False], rho_max=1.0)
    # t=0: max(min(-5, -R), min(-1, p0=-10)) = -5; a later step's own empty max does not count
    check("p T q", {"p": arr(-10, -10), "q": arr(-5, -1)}, [-5, -1], [False, False], rho_max=1.0)
    # t=1: min(-5, -R) = -5 only: there is no pair (p at 1, q after 1) to fall back on
    check("p T q", {"p": arr(-10, 5), "q": arr(-7, -5)}, [-7, -5], [False, False], rho_max=1.0)


# ---------------------------------------------------------------------------------------
# One-sample traces, a = [3], b = [-2] and [2]


@pytest.mark.parametrize(
    ("text", "low", "high"),
    [
        ("a", 3, 3), ("!a", -3, -3), ("X a", -R, -R), ("WX a", R, R), ("F a", 3, 3), ("G a", 3, 3),
        ("a U b", -2, 2), ("a R b", -2, 2), ("a T b", -R, -R), ("b U a", 3, 3), ("a & b", -2, 2),
        ("X true", -R, -R), ("WX false", R, R), ("F X a", -R, -R), ("G WX b", R, R),
    ],
)
def test_one_sample_traces(text, low, high):
    for b, expected in ((-2.0, low), (2.0, high)):
        trace = {"a": arr(3), "b": arr(b)}
        assert robustness(parse(text), trace) == expected
        assert satisfies(parse(text), trace) is (expected > 0)


# ---------------------------------------------------------------------------------------
# The paper-style specification, end to end


def test_sequencing_specification_by_hand():
    f = parse("(!c U a) & F(a & X F b) & G(c -> b)")
    trace = {"a": arr(-1, 2, -1), "b": arr(-1, -1, 3), "c": arr(-2, 1, -2)}
    # !c U a: witness a1 = 2 with !c0 = 2 before it -> 2
    # F(a & X F b): at t=1, min(a1 = 2, X F b = 3) = 2 -> 2
    # G(c -> b) = min of max(-c, b) = min(2, -1, 3) = -1  (c holds at 1 without b)
    assert robustness(f, trace) == -1.0
    assert satisfies(f, trace) is False
    trace["b"] = arr(-1, 0.5, 3)  # now b at 1 too: G(c -> b) = min(2, 0.5, 3)
    assert robustness(f, trace) == 0.5
    assert satisfies(f, trace) is True


# ---------------------------------------------------------------------------------------
# Shapes and arguments


def test_shapes_of_one_trace():
    trace = {"a": arr(1, -1, 2)}
    assert isinstance(robustness(parse("F a"), trace), float)
    assert isinstance(satisfies(parse("F a"), trace), bool)
    rho, holds = robustness(parse("a"), trace, every_step=True), satisfies(parse("a"), trace, every_step=True)
    assert rho.shape == holds.shape == (3,) and rho.dtype == np.float64 and holds.dtype == np.bool_


def test_shapes_of_a_batch():
    trace = {"a": np.array([[1.0, -1.0], [-1.0, 2.0], [-3.0, -4.0]])}
    f = parse("F a")
    np.testing.assert_array_equal(robustness(f, trace), [1, 2, -3])
    np.testing.assert_array_equal(satisfies(f, trace), [True, True, False])
    np.testing.assert_array_equal(robustness(f, trace, every_step=True), [[1, -1], [2, 2], [-3, -4]])
    np.testing.assert_array_equal(satisfies(f, trace, every_step=True), [[True, False], [True, True], [False, False]])
    assert robustness(f, trace).shape == (3,) and robustness(f, trace, every_step=True).shape == (3, 2)


def test_a_batch_of_one_keeps_its_axis():
    trace = {"a": np.array([[1.0, -1.0]])}
    assert robustness(parse("X a"), trace).shape == (1,)
    assert satisfies(parse("X a"), trace, every_step=True).shape == (1, 2)


def test_lists_are_traces_too():
    assert robustness(parse("F a"), {"a": [1, 5, 2]}) == 5.0


@pytest.mark.parametrize("rho_max", [0, -1.0, float("inf"), float("nan"), True, "1e9", None])
def test_rho_max_must_be_a_finite_positive_number(rho_max):
    with pytest.raises(ValueError, match="rho_max must be a finite number > 0"):
        robustness(parse("a"), {"a": arr(1)}, rho_max=rho_max)


def test_formula_must_be_parsed_first():
    with pytest.raises(TypeError, match="robustness takes a Formula, found str; parse the text first"):
        robustness("F a", {"a": arr(1)})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="satisfies takes a Formula, found int"):
        satisfies(3, {"a": arr(1)})  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------
# Predicates whose arithmetic leaves float64: refused, naming the predicate as written


@pytest.mark.parametrize(
    ("text", "trace", "message"),
    [
        # 1e308 + 1e308 = inf: the left side overflows
        ("F(1e308*x + 1e308*x >= 0)", {"x": arr(0.0, 1.0)}, r"'1e\+308\*x \+ 1e\+308\*x >= 0' .* at step 1: its left side is inf"),
        # 2e308 - 2e308 = inf - inf = NaN
        ("G(1e308*x - 1e308*y >= 0)", {"x": arr(2.0), "y": arr(2.0)}, r"at step 0: its left side is nan"),
        # the left side is finite, but the bound minus it is not
        ("x <= -1.5e308", {"x": arr(1e308)}, r"'x <= -1.5e\+308' .* at step 0: its robustness is -inf"),
        ("a & X(1e300*x > 0)", {"a": np.ones((2, 2)), "x": np.array([[1.0, 1.0], [1.0, 1e10]])},
         r"at step 1 of trace 1: its left side is inf"),
    ],
)
def test_overflowing_predicates_are_refused_by_both_semantics(text, trace, message):
    f = parse(text)
    for evaluate in (robustness, lambda f, trace: robustness(f, trace, every_step=True)):
        with pytest.raises(PredicateOverflowError, match=message):
            evaluate(f, trace)
    if "robustness is" not in message:  # the comparison itself is well defined on a finite left side
        with pytest.raises(PredicateOverflowError, match=message):
            satisfies(f, trace)


def test_an_overflow_error_is_a_trace_error_and_large_finite_values_still_evaluate():
    assert issubclass(PredicateOverflowError, TraceError)
    # 1e308 + 0.7e308 = 1.7e308 < max float: finite, so fine
    assert robustness(parse("x + y >= 0"), {"x": arr(1e308), "y": arr(0.7e308)}) == 1.7e308


def test_iff_is_the_robustness_of_its_definition_not_rtamts_distance():
    # (p & q) | (!p & !q): max(min(2, 3), min(-2, -3)) = 2 where both hold; rtamt's -|p - q| would give -1
    trace = {"p": arr(2.0, 2.0, -1.0), "q": arr(3.0, -1.0, -4.0)}
    check("p <-> q", trace, [2.0, -1.0, 1.0], [True, False, True])
    np.testing.assert_array_equal(robustness(parse("p <-> q"), trace, every_step=True),
                                  robustness(parse("(p & q) | (!p & !q)"), trace, every_step=True))
