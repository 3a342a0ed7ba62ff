"""Transitions over letters: Spot's guards cut into classes of valuations symbolically, the
same automata as tabulating every valuation, on formulas over many propositions too."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import spot
from hypothesis import given, settings
from hypothesis import strategies as st

from automata import spot_backend, translate
from automata.delta import LetterDelta
from automata.guards import valuation_order, valuation_rank
from tests.strategies import formulas, words
from tlkit import And, parse, satisfies

#: A request/grant formula over 16 propositions: 73 states, whose guards cut the 65,536
#: valuations into a few hundred letters.
WIDE = (
    "G((r1 | r2 | r3) -> X(g1 U (g2 & F g3))) & (!a1 U (a2 & g1)) & F(c1 & X(c2 & g1)) & G(d1 -> F(d2 & g1))"
    " & G(e1 -> X(e2 | g2)) & G(!(h1 & h2 & g2))"
)


def translate_by(formula, way: str, **options):
    """Translate with letters found from the BDDs only (``symbolic``) or from the full table only."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(spot_backend, "ENTRIES_PER_BDD_OP", 1 if way == "symbolic" else 1 << 62)
        return translate(formula, isolate="never", **options)


@settings(max_examples=60, deadline=None)
@given(formulas(max_leaves=8))
def test_symbolic_letters_and_full_tables_give_identical_automata(f):
    symbolic, full = translate_by(f, "symbolic", method="monolithic"), translate_by(f, "full", method="monolithic")
    assert isinstance(symbolic.delta, LetterDelta)
    assert symbolic.to_json() == full.to_json()
    assert np.array_equal(symbolic.transition_table(), full.transition_table())


@settings(max_examples=40, deadline=None)
@given(formulas(prop_names=("a", "b"), max_leaves=4), formulas(prop_names=("c", "d"), max_leaves=4))
def test_compositional_groups_tabulated_either_way_give_the_monolithic_automaton(f, g):
    formula = And(f, g)
    direct = translate_by(formula, "symbolic", method="monolithic")
    for way in ("symbolic", "full"):
        assert translate_by(formula, way, method="compositional").to_json() == direct.to_json()


def test_wide_formula_keeps_a_table_over_letters_not_valuations():
    fsa = translate(WIDE, method="monolithic")
    assert fsa.n_states == 73 and len(fsa.propositions) == 16
    assert isinstance(fsa.delta, LetterDelta)
    assert fsa.delta.table.shape[1] < 2**16 // 50  # letters, not valuations
    assert fsa == translate_by(WIDE, "full", method="monolithic") == translate(WIDE, method="compositional")


@functools.cache
def _wide():
    return translate(WIDE, method="monolithic")


def _verdicts(word) -> tuple[bool, bool]:
    fsa = _wide()
    trace = {name: np.array([1.0 if name in letter else -1.0 for letter in word]) for name in fsa.propositions}
    return fsa.accepts(word), bool(satisfies(parse(WIDE), trace))


@settings(max_examples=30, deadline=None)
@given(words(names=("r1", "g1", "g2", "g3", "a1", "a2", "c1", "c2", "d1", "d2"), min_length=1, max_length=6))
def test_wide_formula_accepts_what_the_semantics_satisfies(word):
    accepted, satisfied = _verdicts(word)
    assert accepted == satisfied


def test_wide_formula_verdicts_on_known_words():
    assert _verdicts([{"a2", "g1", "c1"}, {"c2", "g1"}]) == (True, True)
    assert _verdicts([{"a2", "g1", "c1"}]) == (False, False)  # X needs a next step
    assert _verdicts([{"a2", "g1", "c1", "r1"}, {"c2", "g1"}]) == (False, False)  # r1 needs a grant after


def test_from_hoa_through_spot_reads_letters_and_finds_a_clash():
    aut = spot.translate("G(a -> X b) & F c")
    text = aut.to_str("hoa")
    block = spot_backend.read_hoa(text, max_entries=1 << 20).block
    assert block.table.shape == (aut.num_states(), 8)
    assert block.letter_table.shape[1] <= 8
    assert np.array_equal(block.letter_table[:, block.letters], block.table)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.integers(0, 6), st.integers(1, 4), st.randoms(use_true_random=False))
def test_distinct_columns_are_distinct_and_rebuild_the_table(rows, n_props, values, rng):
    table = np.array([[rng.randrange(values) for _ in range(1 << n_props)] for _ in range(rows)], dtype=np.int64)
    columns, letters = spot_backend.distinct_columns(table)
    assert np.array_equal(columns[:, letters], table)
    assert np.unique(columns, axis=1).shape == columns.shape


def test_letter_delta_refuses_letters_that_do_not_cover_its_columns():
    table = np.array([[0, 1, 0]], dtype=np.int64)
    with pytest.raises(ValueError, match="onto 0..2"):
        LetterDelta(table, np.array([0, 1], dtype=np.int64))
    with pytest.raises(ValueError, match="one letter per valuation"):
        LetterDelta(table, np.array([0, 1, 2], dtype=np.int64))
    delta = LetterDelta(table, np.array([0, 1, 2, 2], dtype=np.int64))
    assert delta.rows(np.array([0])).tolist() == [[0, 1, 0, 0]] and delta.step(0, 1) == 1 and delta.n_props == 2


@given(st.integers(0, 9))
def test_valuation_order_is_fewest_true_first_then_lowest_proposition_true_first(n_props):
    def key(v: int) -> tuple:
        return bin(v).count("1"), tuple(1 - (v >> i & 1) for i in range(n_props))

    expected = sorted(range(1 << n_props), key=key)
    assert valuation_order(n_props).tolist() == expected
    assert np.argsort(valuation_rank(n_props)).tolist() == expected
