"""The concrete syntax: spellings, aliases, precedence (checked against Spot's parser),
names, predicates, and the AST nodes the parser builds."""

from __future__ import annotations

import math

import pytest
import spot
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import formulas
from tlkit import ParseError, parse, to_text
from tlkit.formula import (
    FALSE,
    TRUE,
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
    atoms,
    conjoin,
    conjuncts,
    disjoin,
    disjuncts,
    signals,
    size,
    subformulas,
)
from tlkit.syntax import KEYWORDS

a, b, c, d = Prop("a"), Prop("b"), Prop("c"), Prop("d")


def le(name: str, bound: float) -> Predicate:
    return Predicate(((1.0, name),), "<=", bound)


# ---------------------------------------------------------------------------------------
# Spellings and aliases


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("true", TRUE), ("false", FALSE), ("1", TRUE), ("0", FALSE), ("(1)", TRUE),
        ("a", a), ("!a", Not(a)), ("~a", Not(a)),
        ("X a", Next(a)), ("X[!] a", Next(a)), ("X[!]a", Next(a)), ("Xa", Prop("Xa")), ("X(a)", Next(a)),
        ("WX a", WeakNext(a)),
        ("F a", Eventually(a)), ("<> a", Eventually(a)), ("<>a", Eventually(a)),
        ("G a", Always(a)), ("[] a", Always(a)), ("[]a", Always(a)),
        ("a & b", And(a, b)), ("a && b", And(a, b)), ("a /\\ b", And(a, b)), ("a&b", And(a, b)),
        ("a | b", Or(a, b)), ("a || b", Or(a, b)), ("a \\/ b", Or(a, b)),
        ("a -> b", Implies(a, b)), ("a => b", Implies(a, b)),
        ("a <-> b", Iff(a, b)), ("a <=> b", Iff(a, b)),
        ("a U b", Until(a, b)), ("a R b", Release(a, b)), ("a T b", Then(a, b)),
        ("1 U 0", Until(TRUE, FALSE)), ("X 1", Next(TRUE)),
        ("  a\t&\nb  ", And(a, b)),
    ],
)
def test_every_spelling(text, expected):
    assert parse(text) == expected


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ('"Goal"', "Goal"), ("Goal", "Goal"), ('"robot 1 at goal"', "robot 1 at goal"),
        ('"F"', "F"), ('"X"', "X"), ('"true"', "true"), ('"U"', "U"), ('"WX"', "WX"),
        ('"a&b"', "a&b"), ('"x <= 3"', "x <= 3"), ('"1"', "1"), ("goal_2.left", "goal_2.left"), ("_", "_"),
    ],
)
def test_proposition_names_bare_and_quoted(text, name):
    assert parse(text) == Prop(name)


def test_quoted_names_are_atoms_inside_formulas():
    assert parse('F "Goal" & !"F"') == And(Eventually(Prop("Goal")), Not(Prop("F")))


def test_every_keyword_is_refused_bare_and_accepted_quoted():
    for word in sorted(KEYWORDS - {"true", "false"}):
        assert parse(f'"{word}"') == Prop(word)
        with pytest.raises(ParseError):  # the messages are checked in test_parser_errors
            parse(f"{word} & a")
    assert {"true", "false", "X", "WX", "F", "G", "U", "R", "T"} == KEYWORDS


@pytest.mark.parametrize(
    ("text", "terms", "op", "bound"),
    [
        ("x <= 3", ((1.0, "x"),), "<=", 3.0),
        ("x<3", ((1.0, "x"),), "<", 3.0),
        ("x >= -1.5", ((1.0, "x"),), ">=", -1.5),
        ("x > +2", ((1.0, "x"),), ">", 2.0),
        ("x<-3", ((1.0, "x"),), "<", -3.0),
        ("-x <= .5", ((-1.0, "x"),), "<=", 0.5),
        ("2*x - y > -1.5", ((2.0, "x"), (-1.0, "y")), ">", -1.5),
        ("0.5*x + 2.5e1*y - -3*z <= 1e-3", ((0.5, "x"), (25.0, "y"), (3.0, "z")), "<=", 0.001),
        ('"speed of r1" - "speed of r2" >= 0', ((1.0, "speed of r1"), (-1.0, "speed of r2")), ">=", 0.0),
        ('2*"F" <= 1', ((2.0, "F"),), "<=", 1.0),
        ("1*x <= 3", ((1.0, "x"),), "<=", 3.0),
        ("x + x <= 3", ((1.0, "x"), (1.0, "x")), "<=", 3.0),
    ],
)
def test_linear_predicates(text, terms, op, bound):
    assert parse(text) == Predicate(terms, op, bound)


def test_predicates_inside_formulas():
    assert parse("F(x >= 2) & G(y <= 1)") == And(
        Eventually(Predicate(((1.0, "x"),), ">=", 2.0)), Always(le("y", 1.0))
    )
    assert parse("!(x <= 3) U x + y > 0") == Until(
        Not(le("x", 3.0)), Predicate(((1.0, "x"), (1.0, "y")), ">", 0.0)
    )


# ---------------------------------------------------------------------------------------
# Precedence and associativity


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("a -> b -> c", Implies(a, Implies(b, c))),
        ("a <-> b <-> c", Iff(a, Iff(b, c))),
        ("a -> b <-> c", Implies(a, Iff(b, c))),
        ("a <-> b -> c", Iff(a, Implies(b, c))),
        ("a | b -> c", Implies(Or(a, b), c)),
        ("a -> b | c", Implies(a, Or(b, c))),
        ("a | b | c", Or(Or(a, b), c)),
        ("a & b & c", And(And(a, b), c)),
        ("a & b | c & d", Or(And(a, b), And(c, d))),
        ("a | b & c", Or(a, And(b, c))),
        ("a & b U c", And(a, Until(b, c))),
        ("a U b & c", And(Until(a, b), c)),
        ("a U b U c", Until(a, Until(b, c))),
        ("a U b R c", Until(a, Release(b, c))),
        ("a R b T c", Release(a, Then(b, c))),
        ("a T b U c", Then(a, Until(b, c))),
        ("!a U b", Until(Not(a), b)),
        ("F a U b", Until(Eventually(a), b)),
        ("X a U G b", Until(Next(a), Always(b))),
        ("!a & b", And(Not(a), b)),
        ("!(a & b)", Not(And(a, b))),
        ("G F a", Always(Eventually(a))),
        ("!X WX F G a", Not(Next(WeakNext(Eventually(Always(a)))))),
        ("(a -> b) -> c", Implies(Implies(a, b), c)),
        ("a & (b | c)", And(a, Or(b, c))),
        ("((a))", a),
        ("x <= 1 U b", Until(le("x", 1.0), b)),
        ("x <= 1 & y <= 2", And(le("x", 1.0), le("y", 2.0))),
        ("!x <= 1", Not(le("x", 1.0))),
    ],
)
def test_precedence_table_examples(text, expected):
    assert parse(text) == expected


# ---------------------------------------------------------------------------------------
# The overlapping operators parse as Spot parses them

SPOT_BINARY = {And: "&", Or: "|", Implies: "->", Iff: "<->", Until: "U", Release: "R"}
SPOT_UNARY = {Not: "!", Next: "X", Eventually: "F", Always: "G"}
#: Names that are no trouble for either parser (Spot reads a bare `Goal` as G(oal), so quote it).
SPOT_ATOMS = ["a", "b", "c", "d", "p1", '"Goal"', '"robot 2"']


def fully_parenthesized(f) -> str:
    """Spot text with a parenthesis around every operator: structure beyond doubt."""
    if isinstance(f, Prop):
        return f'"{f.name}"'
    if type(f) in SPOT_UNARY:
        return f"{SPOT_UNARY[type(f)]}({fully_parenthesized(f.arg)})"
    return f"({fully_parenthesized(f.left)}) {SPOT_BINARY[type(f)]} ({fully_parenthesized(f.right)})"


def spot_same_structure(text: str, f) -> bool:
    return spot.formula(text) == spot.formula(fully_parenthesized(f))


BINARY_SPELLINGS = st.sampled_from(["&", "&&", "/\\", "|", "||", "\\/", "->", "=>", "<->", "<=>", "U", "R"])
UNARY_SPELLINGS = st.sampled_from(["!", "~", "X", "F", "<>", "G", "[]"])


@st.composite
def flat_texts(draw) -> str:
    """Formula text with no parentheses at all: precedence and associativity decide everything."""
    pieces = []
    for i in range(draw(st.integers(1, 7))):
        if i:
            pieces.append(draw(BINARY_SPELLINGS))
        pieces.extend(draw(st.lists(UNARY_SPELLINGS, max_size=2)))
        pieces.append(draw(st.sampled_from(SPOT_ATOMS)))
    return " ".join(pieces)


@given(flat_texts())
@settings(max_examples=300)
def test_unparenthesized_text_parses_as_spot_parses_it(text):
    assert spot_same_structure(text, parse(text)), (text, to_text(parse(text)))


@given(formulas(prop_names=("a", "b", "c", "x y"), with_constants=False,
                unary=tuple(SPOT_UNARY), binary=tuple(SPOT_BINARY), max_leaves=10))
@settings(max_examples=200)
def test_printed_text_reads_the_same_in_spot(f):
    # to_text drops every parenthesis the precedence table makes redundant; Spot, reading
    # the same text with its own table, must rebuild the same tree.
    text = to_text(f)
    assert spot_same_structure(text, f), text


def test_spot_comparison_can_fail():
    # Sharpness check: with & and | at one level the comparison notices.
    assert not spot_same_structure("a | b & c", Or(Or(a, b), c))
    assert spot_same_structure("a | b & c", Or(a, And(b, c)))


# ---------------------------------------------------------------------------------------
# The AST


def test_nodes_are_immutable_values():
    f = parse("F a & (x <= 2 U b)")
    assert f == parse("F a & (x <= 2 U b)") and hash(f) == hash(parse("(F a) & ((x <= 2) U b)"))
    with pytest.raises(AttributeError):
        f.left = a  # type: ignore[misc]
    assert {f: 1}[parse("F a & (x <= 2 U b)")] == 1
    assert Until(a, b) != Release(a, b) and Next(a) != WeakNext(a)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Prop(""), "non-empty string"),
        (lambda: Prop('a"b'), "double quote"),
        (lambda: Prop("a\nb"), "line break"),
        (lambda: Prop(3), "non-empty string"),
        (lambda: Const(1), "takes a bool"),
        (lambda: Predicate((), "<=", 1.0), "non-empty tuple"),
        (lambda: Predicate(((1.0, "x"),), "==", 1.0), "must be one of"),
        (lambda: Predicate(((math.inf, "x"),), "<=", 1.0), "finite number"),
        (lambda: Predicate(((True, "x"),), "<=", 1.0), "finite number"),
        (lambda: Predicate(((1.0, "x"),), "<=", math.nan), "finite number"),
        (lambda: Predicate(((1.0, ""),), "<=", 1.0), "non-empty string"),
        (lambda: Predicate(((1.0,),), "<=", 1.0), "(coefficient, signal)"),
        (lambda: Not("a"), "takes a formula"),
        (lambda: And(a, None), "takes formulas"),
    ],
)
def test_nodes_validate_on_construction(build, message):
    with pytest.raises((ValueError, TypeError), match=message):
        build()


def test_predicate_normalizes_numbers_and_knows_its_direction():
    p = Predicate(((2, "x"), (-1, "y")), ">", 3)
    assert p.terms == ((2.0, "x"), (-1.0, "y")) and isinstance(p.bound, float)
    assert not p.upper and p.strict and p.signals == ("x", "y")
    assert le("x", 1).upper and not le("x", 1).strict
    assert Predicate(((1.0, "x"), (2.0, "x")), "<", 0).signals == ("x",)


def test_structure_helpers():
    f = parse("a & (b | c) & F(x + y <= 2) & a")
    assert conjuncts(f) == (a, Or(b, c), Eventually(Predicate(((1.0, "x"), (1.0, "y")), "<=", 2.0)), a)
    assert disjuncts(parse("a | b & c | d")) == (a, And(b, c), d)
    assert conjoin([]) == TRUE and disjoin([]) == FALSE
    assert conjoin([a, b, c]) == parse("a & b & c") and disjoin([a, b]) == parse("a | b")
    assert atoms(f) == (a, b, c, Predicate(((1.0, "x"), (1.0, "y")), "<=", 2.0))
    assert signals(f) == ("a", "b", "c", "x", "y")
    assert signals(parse("true U X false")) == ()
    assert size(f) == 8  # the chain is one node: a, b, c, b | c, the predicate, F, a, the chain
    assert list(subformulas(parse("!a U b"))) == [a, Not(a), b, Until(Not(a), b)]
