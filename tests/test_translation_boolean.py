"""Compositional translation over shared propositions: Boolean combinations of sub-formulas
built bottom-up from their minimal DFAs give Spot's minimal DFA of the whole, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from automata import translate, translation
from automata.product import LetterDFA, boolean_product, letter_dfa, rejecting_empty_word
from tests.strategies import formulas
from tlkit import And, AutomatonTooLargeError, Iff, Implies, Not, Or, parse

#: Temporal sub-formulas over three shared propositions: the leaves of the Boolean structure.
_PARTS = formulas(prop_names=("a", "b", "c"), max_leaves=4)


def _boolean(parts: st.SearchStrategy) -> st.SearchStrategy:
    """Random Boolean structures (&, |, !, ->, <->, nested) over ``parts``."""

    def extend(children):
        return (st.builds(Not, children)
                | st.builds(lambda op, f, g: op(f, g), st.sampled_from([And, Or, Implies, Iff]), children, children))

    return st.recursive(parts, extend, max_leaves=5)


@settings(max_examples=120, deadline=None)
@given(_boolean(_PARTS))
def test_boolean_combinations_give_the_monolithic_automaton(formula):
    direct = translate(formula, method="monolithic", isolate="never")
    built = translate(formula, method="compositional", isolate="never")
    assert built.n_states == direct.n_states
    assert built.to_json() == direct.to_json()


@settings(max_examples=40, deadline=None)
@given(_boolean(formulas(prop_names=("a", "b", "c", "d", "e"), max_leaves=3)))
def test_wider_combinations_give_the_monolithic_automaton(formula):
    assert translate(formula, method="compositional", isolate="never").to_json() \
        == translate(formula, method="monolithic", isolate="never").to_json()


@pytest.mark.parametrize("text", [
    "(F a & F b) -> G (c | X d)",  # the implication's initial state is final: the empty word is cut off
    "!(F a & F b) <-> G (c | X d)",
    "(G (r1 -> F g1) & G (r2 -> F g2)) -> (G !(g1 & g2) & (F a | G b))",
    "G a | !G a",
    "F a & !F a",
])
def test_known_combinations_give_the_monolithic_automaton(text):
    assert translate(text, method="compositional").to_json() == translate(text, method="monolithic").to_json()


def test_an_assume_guarantee_spec_is_built_from_its_parts(monkeypatch):
    calls = []
    real = translation.spot_backend.translate_block
    monkeypatch.setattr(translation.spot_backend, "translate_block",
                        lambda text, *a, **k: calls.append(text) or real(text, *a, **k))
    text = "(G (a -> X b) & F c) -> (G (b -> F d) & G !(c & d) & (a U d))"
    fsa = translate(text, isolate="never")
    # one Spot call per leaf, none on the whole: G (a -> X b) and G (b -> F d) are built from theirs
    assert calls == ['"a"', 'X[!] "b"', 'F "c"', '"b"', 'F "d"', 'G (!"c" | !"d")', '"a" U "d"']
    monkeypatch.setattr(translation.spot_backend, "translate_block", real)
    assert fsa.to_json() == translate(text, method="monolithic", isolate="never").to_json()


def test_leaves_are_the_maximal_sub_formulas_under_the_boolean_structure():
    f = parse("!(G a & F b) -> (a U b <-> X c) | c")
    assert [str(leaf) for leaf in translation._leaves(f)] == [
        str(parse(t)) for t in ("G a", "F b", "a U b", "X c", "c")
    ]


def test_auto_composes_from_two_leaves_and_three_propositions():
    rename = {parse(n): n for n in ("a", "b", "c")}
    assert translation._worth_composing(translation._groups(parse("G a -> F (b & c)"), rename), 3)
    assert not translation._worth_composing(translation._groups(parse("G (a | b | c)"), rename), 3)
    two = {parse(n): n for n in ("a", "b")}
    assert not translation._worth_composing(translation._groups(parse("G a -> F b"), two), 2)


def _counter(n: int) -> LetterDFA:
    """A DFA over one proposition whose states count its steps modulo ``n``, final after
    ``n - 1`` of them: states told apart only by long words (Moore needs ``n`` rounds)."""
    table = np.stack([np.roll(np.arange(n), -1)] * 2, axis=1)
    return letter_dfa((0,), table, np.array([0, 1]), np.arange(n) == n - 1, 0)


def test_products_are_minimized():
    both = boolean_product(_counter(8), _counter(4), "and", max_states=1000)
    # lengths = 0 mod 8 (its last state final after 7 steps) and = 0 mod 4: the 8-counter alone
    assert both.n_states == 8 and both.bits == ()  # the proposition read by neither side is dropped
    either = boolean_product(_counter(4), _counter(8).complement(), "or", max_states=1000)
    assert either.n_states == 1 and either.accepting.all()  # 3 mod 4, or not 7 mod 8: every length


def test_the_empty_word_is_rejected_with_a_fresh_initial_state():
    everything = LetterDFA((), np.zeros((1, 1), dtype=np.int64), np.zeros(1, dtype=np.int64), np.array([True]), 0)
    fixed = rejecting_empty_word(everything)
    assert fixed.n_states == 2 and not fixed.accepting[fixed.initial]
    assert fixed.accepting[fixed.table[fixed.initial, 0]]


def test_a_product_over_the_state_limit_is_refused_naming_it():
    with pytest.raises(AutomatonTooLargeError, match=r"more than 40 reachable states .*8 x max_states"):
        boolean_product(_counter(7), _counter(9), "iff", max_states=5)


def test_a_product_over_the_memory_limit_is_refused_naming_it():
    with pytest.raises(AutomatonTooLargeError, match=r"over the memory limit of .*\(memory_limit\)"):
        boolean_product(_counter(7), _counter(9), "and", max_states=1000, memory_limit=1000)


def test_a_part_over_max_states_falls_back_to_spot_on_the_whole(monkeypatch):
    def too_big(*args, **kwargs):
        raise AutomatonTooLargeError("the product has more than 8 reachable states (limit: 8 x max_states)")

    monkeypatch.setattr(translation, "boolean_product", too_big)
    text = "(G (a -> X b) & F c) -> G (b -> F a)"
    assert translate(text).to_json() == translate(text, method="monolithic").to_json()
    with pytest.raises(AutomatonTooLargeError, match="8 x max_states"):
        translate(text, method="compositional")


SPEC = "(G (a -> X b) & F c) -> (G (b -> F d) & G !(c & d))"


def test_running_out_of_memory_in_a_product_is_a_tlkit_error(monkeypatch):
    def exhausted(*args, **kwargs):
        raise MemoryError("Unable to allocate 643. MiB for an array with shape (84279296,) and data type int64")

    monkeypatch.setattr(translation, "boolean_product", exhausted)
    with pytest.raises(AutomatonTooLargeError, match="ran out of memory translating"):
        translate(SPEC, isolate="never")
    with pytest.raises(AutomatonTooLargeError, match=r"ran out of memory .*\(memory_limit\)"):
        translate(SPEC, isolate="always")  # in the child: the child's limit is named


def test_the_time_limit_holds_for_the_boolean_products(monkeypatch):
    import time

    monkeypatch.setattr(translation, "boolean_product", lambda *a, **k: time.sleep(30))
    began = time.perf_counter()
    with pytest.raises(AutomatonTooLargeError, match=r"within 0.5 s \(time_limit\)"):
        translate(SPEC, isolate="always", time_limit=0.5)
    assert time.perf_counter() - began < 10


def test_an_answer_too_big_for_the_caller_is_a_tlkit_error(monkeypatch):
    from multiprocessing.connection import Connection

    def exhausted(self):
        raise MemoryError

    monkeypatch.setattr(Connection, "recv", exhausted)
    with pytest.raises(AutomatonTooLargeError, match="does not fit in this process's memory"):
        translate(SPEC, isolate="always")


# -- temporal operators built from their operand's DFA ------------------------------------------


@settings(max_examples=150, deadline=None)
@given(formulas(prop_names=("a", "b", "c"), max_leaves=7))
def test_any_formula_built_bottom_up_gives_the_monolithic_automaton(formula):
    """X, WX, F, G, and U/R with a propositional left side are built from their operand's DFA
    (a subset construction for U); the rest are Spot's leaves."""
    assert translate(formula, method="compositional", isolate="never").to_json() \
        == translate(formula, method="monolithic", isolate="never").to_json()


@pytest.mark.parametrize("text", [
    "p1 U (p2 U (p3 U (p4 U p5)))",  # SYNTCOMP's Uright pattern: Spot's time doubles per U
    "G (r -> X (a U (b & X c)))",
    "(a | b) R (F c & G d)",
    "G F (a & X b)",  # unsatisfiable: the last step has no next
    "X (a U F b) & WX G (a | X b)",
])
def test_temporal_operators_over_composite_operands(text):
    assert translate(text, method="compositional").to_json() == translate(text, method="monolithic").to_json()


def test_an_until_over_a_big_operand_is_left_to_spot(monkeypatch):
    monkeypatch.setattr(translation, "until_dfa", lambda *a, **k: (_ for _ in ()).throw(ValueError("until over 62")))
    calls = []
    real = translation.spot_backend.translate_block
    monkeypatch.setattr(translation.spot_backend, "translate_block",
                        lambda text, *a, **k: calls.append(text) or real(text, *a, **k))
    fsa = translate("a U (b U (c & X d))", method="compositional", isolate="never")
    assert calls[-1] == '"a" U ("b" U ("c" & (X[!] "d")))'
    monkeypatch.setattr(translation.spot_backend, "translate_block", real)
    assert fsa.to_json() == translate("a U (b U (c & X d))", method="monolithic").to_json()


def test_the_subset_construction_is_refused_past_its_state_limit():
    from automata.product import MAX_UNTIL_STATES, until_dfa

    with pytest.raises(ValueError, match="until over 62 states"):
        until_dfa(np.array([True, False]), (1,), _counter(MAX_UNTIL_STATES + 1), max_states=1000)
    with pytest.raises(AutomatonTooLargeError, match=r"subset construction has more than 16 states .*8 x max_states"):
        until_dfa(np.array([True, True]), (1,), _counter(20), max_states=2)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 6), st.integers(1, 9), st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_a_batch_of_rows_gives_its_new_successors_in_reading_order(rows, width, states, seed):
    from automata.canonical import _first_seen

    block = np.random.default_rng(seed).integers(0, states, size=(rows, width))
    expected: list[int] = []
    for row in block.tolist():  # the order the breadth-first numbering appends them in, one by one
        for target in row:
            if target not in expected:
                expected.append(target)
    assert _first_seen(block).tolist() == expected


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 3), st.integers(1, 6), st.booleans()), min_size=1, max_size=3),
       st.integers(0, 2**32 - 1))
def test_a_product_is_numbered_from_its_factors_as_from_its_rows(shapes, seed):
    from automata.canonical import _product_order, _row_order
    from automata.delta import Factor
    from automata.product import minimal_product

    rng = np.random.default_rng(seed)
    n_props = sum(width for width, _, _ in shapes)
    owners = rng.permutation(np.repeat(np.arange(len(shapes)), [width for width, _, _ in shapes]))
    factors, accepting = [], []
    for j, (width, states, lettered) in enumerate(shapes):
        bits = tuple(int(b) for b in np.flatnonzero(owners == j))  # interleaved with the other factors' bits
        table = rng.integers(0, states, size=(states, 1 << width))
        if lettered:  # the factor's letters given, as the translation gives them
            distinct, letters = np.unique(table, axis=1, return_inverse=True)
            factors.append(Factor(bits, table, distinct, letters.reshape(-1)))
        else:
            factors.append(Factor(bits, table))
        accepting.append(rng.random(states) < 0.5)
    result = minimal_product(factors, accepting, [0] * len(shapes), n_props, max_states=10_000)
    expected = _row_order(result.delta, result.initial, n_props)
    assert _product_order(result.delta, result.initial, n_props).tolist() == expected.tolist()


def test_a_small_product_is_numbered_from_its_rows_without_loading_the_compiled_search():
    """Below ``SMALL_PRODUCT_ENTRIES`` (state, valuation) entries the rows are read (the property test above:
    the one order either way), so a translation such as ``paper``'s never loads numba at all."""
    import subprocess
    import sys

    from automata.canonical import SMALL_PRODUCT_ENTRIES

    code = ("import sys\n"
            "from automata.translation import translate\n"
            "fsa = translate('F a & F b & F c & F d & F e')\n"
            "print(len(fsa.states), 'automata.order_kernel' in sys.modules, 'numba' in sys.modules)\n")
    assert 32 << 5 <= SMALL_PRODUCT_ENTRIES
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["32", "False", "False"]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 40), st.integers(0, 2**32 - 1))
def test_the_numbering_kernels_heapsort_orders_a_states_targets_by_their_keys(count, seed):
    # the compiled search sorts a state's new targets in place by their (distinct) keys, without np.argsort
    from automata.order_kernel import _sort_by

    rng = np.random.default_rng(seed)
    keys = rng.permutation(1000)[:50].astype(np.int64)  # distinct, as valuation ranks are
    items = np.append(rng.permutation(50)[:count], [-7, -7]).astype(np.int64)  # past count: left alone
    before = items.copy()
    _sort_by(items, keys, count)
    assert items[:count].tolist() == sorted(before[:count].tolist(), key=lambda i: keys[i])
    assert items[count:].tolist() == before[count:].tolist()
