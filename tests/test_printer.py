"""Printing: tlkit's own syntax (round trip), and Spot's LTLf syntax (checked by Spot)."""

from __future__ import annotations

import numpy as np
import pytest
import spot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.strategies import ALL_BINARY, ALL_UNARY, formulas, words
from tlkit import parse, satisfies, to_spot, to_text
from tlkit.formula import FALSE, TRUE, Next, Predicate, Prop
from tlkit.printer import format_number, predicate_text

# ---------------------------------------------------------------------------------------
# to_text


@pytest.mark.parametrize(
    ("text", "printed"),
    [
        ("(F a) & ((b)) U c", "F a & (b U c)"),  # redundant, but reads better
        ("a & (b U c)", "a & (b U c)"),
        ("(a & b) U c", "(a & b) U c"),
        ("a U (b U c)", "a U b U c"),
        ("(a U b) U c", "(a U b) U c"),
        ("(a -> b) -> c", "(a -> b) -> c"),
        ("a -> (b -> c)", "a -> b -> c"),
        ("(a & b) & c", "a & b & c"),
        ("a & (b & c)", "a & b & c"),  # one flat chain: the grouping of an associative chain is no part of it
        ("(a | b) | (c | d & e)", "a | b | c | d & e"),
        ("a | b & c", "a | b & c"),
        ("(a | b) & c", "(a | b) & c"),
        ("!(a & b)", "!(a & b)"),
        ("! ! a", "!!a"),
        ("X[!] a", "X a"),
        ("[](<> a)", "G F a"),
        ("F(a U b)", "F (a U b)"),
        ("x<=3", "x <= 3"),
        ("!(x <= 3)", "!(x <= 3)"),
        ("(x <= 1) U b", "(x <= 1) U b"),
        ("2*x - y > -1.5", "2*x - y > -1.5"),
        ("-2*x + -y <= 0.1", "-2*x - y <= 0.1"),
        ("1*x + 1.0*y >= 3.0", "x + y >= 3"),
        ("1 & 0", "true & false"),
        ('"Goal" | Goal', "Goal | Goal"),
        ('"F" & "a b" & "true"', '"F" & "a b" & "true"'),
        ('"speed 1" - 2*"F" < 1e20', '"speed 1" - 2*"F" < 1e+20'),
    ],
)
def test_to_text_examples(text, printed):
    assert to_text(parse(text)) == printed
    assert parse(printed) == parse(text)


@pytest.mark.parametrize(
    ("value", "text"),
    [(3.0, "3"), (-3.0, "-3"), (0.0, "0"), (-0.0, "0"), (0.1, "0.1"), (1 / 3, "0.3333333333333333"),
     (1e15, "1000000000000000.0"), (1e16, "1e+16"), (123456789012345.0, "123456789012345"), (2.5e-7, "2.5e-07"), (5e-324, "5e-324")],
)
def test_format_number_reads_back_as_the_same_float(value, text):
    assert format_number(value) == text
    assert float(text) == value


def test_predicate_text():
    assert predicate_text(Predicate(((-1.0, "x"), (0.5, "y"), (-2.0, "a b")), ">=", -1.0)) == '-x + 0.5*y - 2*"a b" >= -1'


NAMES = st.one_of(
    st.sampled_from(["a", "b", "Goal", "F", "X", "WX", "true", "false", "U", "x y", "1", "X[!]", "a.b_2", "é", " "]),
    st.text(st.characters(blacklist_characters='"\n\r', blacklist_categories=("Cs",)), min_size=1, max_size=5),
)
FLOATS = st.floats(allow_nan=False, allow_infinity=False)


def any_predicates() -> st.SearchStrategy[Predicate]:
    terms = st.lists(st.tuples(FLOATS, NAMES), min_size=1, max_size=3).map(tuple)
    return st.builds(Predicate, terms, st.sampled_from(["<=", "<", ">=", ">"]), FLOATS)


def any_formulas(max_leaves: int = 10) -> st.SearchStrategy:
    leaf = st.one_of(NAMES.map(Prop), any_predicates(), st.sampled_from([TRUE, FALSE]))

    def extend(children):
        ones = st.builds(lambda op, f: op(f), st.sampled_from(ALL_UNARY), children)
        twos = st.builds(lambda op, f, g: op(f, g), st.sampled_from(ALL_BINARY), children, children)
        return ones | twos

    return st.recursive(leaf, extend, max_leaves=max_leaves)


@given(any_formulas())
@settings(max_examples=300)
def test_print_then_parse_is_the_identity(f):
    text = to_text(f)
    assert parse(text) == f, text
    assert to_text(parse(text)) == text


@given(formulas(with_predicates=True))
@settings(max_examples=200)
def test_print_then_parse_is_the_identity_on_the_shared_strategy(f):
    assert parse(to_text(f)) == f


# ---------------------------------------------------------------------------------------
# to_spot


def test_to_spot_strong_next_then_rewrite_and_negation():
    assert to_spot(parse("X a")).text == 'X[!] "a"'
    assert to_spot(parse("WX a")).text == 'X "a"'
    assert to_spot(parse("!X a")).text == 'X !"a"'  # negation of strong next is weak next
    assert to_spot(parse("!WX a")).text == 'X[!] !"a"'
    assert to_spot(parse("a T b")).text == 'F ("a" & X[!] F "b")'
    assert to_spot(parse("(a | b) T c")).text == 'F (("a" | "b") & X[!] F "c")'  # not a | (b & ...)
    assert to_spot(parse("!(a U b)")).text == '!"a" R !"b"'
    assert to_spot(parse("!F a -> b")).text == '(F "a") | "b"'
    assert to_spot(parse("true U !false")).text == "1 U 1"


def spot_names(text: str) -> list[str]:
    return sorted(ap.ap_name() for ap in spot.atomic_prop_collect(spot.formula(text)))


def test_to_spot_names_predicates_and_keeps_the_table():
    s = to_spot(parse("F(x <= 2) & G(x <= 2 | p0) & \"p1\" U 2*y > 1"))
    assert dict(s.atoms) == {
        "p2": Predicate(((1.0, "x"),), "<=", 2.0),
        "p0": Prop("p0"),
        "p1": Prop("p1"),
        "p3": Predicate(((2.0, "y"),), ">", 1.0),
    }
    assert s.text == '(F "p2") & (G ("p2" | "p0")) & ("p1" U "p3")'
    assert spot_names(s.text) == ["p0", "p1", "p2", "p3"]
    with pytest.raises(TypeError):
        s.atoms["p9"] = Prop("z")  # type: ignore[index]


def test_to_spot_quotes_every_name_so_spot_reads_it_whole():
    s = to_spot(parse('F Goal & "robot 1" U Fa'))
    assert spot_names(s.text) == ["Fa", "Goal", "robot 1"]
    assert spot_names('F Goal & Fa') == ["a", "oal"]  # what Spot would make of them unquoted


ALIVE = "alive__"


def spot_accepts(formula_text: str, word: list[frozenset[str]], names: tuple[str, ...]) -> bool:
    """Whether Spot's LTLf reading of the text holds on the finite word (spot-notes' oracle)."""
    automaton = spot.translate(spot.from_ltlf(formula_text, ALIVE), "Buchi", "SBAcc", "Deterministic")

    def letter(true: frozenset[str]) -> str:
        return " & ".join([f'"{ALIVE}"'] + [(f'"{n}"' if n in true else f'!"{n}"') for n in names])

    text = "; ".join(letter(step) for step in word) + f'; cycle{{!"{ALIVE}"}}'
    return automaton.intersects(spot.parse_word(text, automaton.get_dict()).as_automaton())


@given(formulas(prop_names=("a", "b"), max_leaves=6), st.lists(words(("a", "b"), max_length=5), min_size=3, max_size=3))
@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow], deadline=None)
def test_spot_text_has_the_finite_trace_meaning_of_satisfies(f, some_words):
    # The whole point of to_spot: Spot's LTLf semantics of the emitted text is tlkit's.
    text = to_spot(f).text
    for word in some_words:
        trace = {name: np.array([1.0 if name in letter else -1.0 for letter in word]) for name in ("a", "b")}
        assert spot_accepts(text, word, ("a", "b")) == satisfies(f, trace), (to_text(f), text, word)


def test_spot_oracle_is_sharp():
    # Weak next where strong is meant would be caught: X a fails on a one-letter word.
    assert spot_accepts(to_spot(Next(Prop("a"))).text, [frozenset({"a"})], ("a",)) is False
    assert spot_accepts('X "a"', [frozenset({"a"})], ("a",)) is True
