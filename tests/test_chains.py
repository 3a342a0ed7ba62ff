"""Flat ``&``/``|`` chains: one node and one level however long, with nothing recursing per operand."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import formulas, traces
from tlkit import Always, And, Not, Or, Prop, is_cosafe, nnf, parse, robustness, satisfies, to_spot, to_text
from tlkit.formula import FrozenInstanceError, children, conjoin, conjuncts, disjoin, rebuild, size, subformulas

a, b, c, d = Prop("a"), Prop("b"), Prop("c"), Prop("d")
N = 10_000


def test_a_chain_is_flat_whatever_grouping_built_it():
    assert And(And(a, b), c) == And(a, And(b, c)) == And(a, b, c) == conjoin([a, b, c])
    assert And(a, b, c).operands == (a, b, c) and hash(And(And(a, b), c)) == hash(And(a, b, c))
    assert And(a, Or(b, c)).operands == (a, Or(b, c))  # another connective stays a node
    assert And(a, b) != Or(a, b) and And(a, b) != And(b, a)
    assert repr(And(a, Not(b))) == "And(Prop(name='a'), Not(arg=Prop(name='b')))"


def test_left_and_right_read_a_chain_as_the_left_nested_tree_it_abbreviates():
    chain = And(a, b, c, d)
    assert chain.right == d and chain.left == And(a, b, c) and chain.left.left == And(a, b)
    assert And(a, b).left == a


def test_chains_are_immutable_picklable_values():
    chain = And(a, Or(b, c), d)
    with pytest.raises(FrozenInstanceError):
        chain.operands = (a, b)  # type: ignore[misc]
    with pytest.raises(FrozenInstanceError):
        del chain.operands
    assert pickle.loads(pickle.dumps(chain)) == chain
    assert {chain: 1}[parse("a & (b | c) & d")] == 1


@pytest.mark.parametrize(
    ("build", "message"),
    [(lambda: And(a), "at least two formulas, found 1"), (lambda: Or(), "found 0"),
     (lambda: And(a, "b"), "takes formulas, found 'b'"), (lambda: Or(a, None), "takes formulas")],
)
def test_chains_validate_on_construction(build, message):
    with pytest.raises(TypeError, match=message):
        build()


def test_children_and_rebuild_walk_every_node():
    f = parse("a & (b U !c) & F(x <= 1)")
    assert children(f) == (a, parse("b U !c"), parse("F(x <= 1)"))
    assert children(parse("b U c")) == (b, c) and children(parse("!a")) == (a,) and children(a) == ()
    assert rebuild(f, (d, d, d)) == And(d, d, d) and rebuild(a, ()) is a
    assert [type(n).__name__ for n in subformulas(f)][-1] == "And" and size(f) == 8


def test_conjoin_and_disjoin_build_one_chain():
    assert conjoin([]) == parse("true") and conjoin([a]) == a and conjoin(iter([a, b])) == And(a, b)
    assert disjoin([]) == parse("false") and disjoin((a, b, c)).operands == (a, b, c)
    assert conjuncts(conjoin([And(a, b), c])) == (a, b, c)


# ---------------------------------------------------------------------------------------
# 10,000 operands: every function over formulas, at a recursion limit far below the length


@pytest.fixture
def low_recursion_limit():
    """Well below the operand count: anything recursing per operand fails loudly."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(1_000)
    yield
    sys.setrecursionlimit(old)


def test_ten_thousand_operands_parse_print_and_translate(low_recursion_limit):
    clauses = " & ".join(f"(c{i} | !c{i + 1})" for i in range(N))
    text = f"G ({clauses}) & F ({' | '.join(f'x{i} >= {i}' for i in range(100))})"
    f = parse(text)
    always, eventually = f.operands
    assert len(always.arg.operands) == N and always.arg.operands[-1] == parse(f"c{N - 1} | !c{N}")
    assert to_text(f) == text and parse(to_text(f)) == f
    spot = to_spot(f)
    assert spot.text.startswith('(G (("c0" | !"c1") & ("c1" | !"c2") & ') and spot.text.count(" & ") == N
    assert len(spot.atoms) == N + 1 + 100
    assert not is_cosafe(f) and is_cosafe(eventually)
    negated = nnf(Not(f))  # !G(...) | !F(...) = F(... | ...) | G(... & ...)
    assert isinstance(negated, Or) and len(negated.operands[0].arg.operands) == N
    assert negated.operands[0].arg.operands[0] == parse("!c0 & c1")


def test_ten_thousand_operands_evaluate_as_min_and_max(low_recursion_limit):
    rng = np.random.default_rng(7)
    stacked = rng.normal(size=(N, 3, 20))
    trace = {f"c{i}": stacked[i] for i in range(N)}
    conjunction, disjunction = parse(" & ".join(f"c{i}" for i in range(N))), parse(" | ".join(f"c{i}" for i in range(N)))
    np.testing.assert_array_equal(robustness(conjunction, trace, every_step=True), stacked.min(axis=0))
    np.testing.assert_array_equal(robustness(Always(disjunction), trace), stacked.max(axis=0).min(axis=1))
    np.testing.assert_array_equal(satisfies(conjunction, trace), (stacked[:, :, 0] > 0).all(axis=0))


@settings(max_examples=50, deadline=None)
@given(st.lists(formulas(with_predicates=True, max_leaves=4), min_size=2, max_size=6), traces(), st.data())
def test_any_grouping_of_a_chain_is_one_value_evaluating_as_min_and_max(parts, trace, data):
    split = data.draw(st.integers(1, len(parts) - 1))
    for chain, reduce in ((conjoin, np.minimum), (disjoin, np.maximum)):
        grouped = type(chain(parts))(chain(parts[:split]), chain(parts[split:]))
        assert grouped == chain(parts) and parse(to_text(grouped)) == grouped
        expected = reduce.reduce([np.asarray(robustness(p, trace, every_step=True)) for p in parts])
        np.testing.assert_array_equal(robustness(grouped, trace, every_step=True), expected)
