"""HOA over many propositions: the table over letters built from the cubes, the compiled letter
map of products, and the body printed a row per cube, each equal to the way it replaced."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from automata import from_hoa, guards, hoa_text, tables
from automata.canonical import build_fsa
from automata.delta import DenseDelta, Factor, LetterDelta, ProductDelta
from automata.spot_backend import read_hoa
from tests.test_hoa_input import rows_over_many_propositions
from tlkit import InvalidAutomatonError


@st.composite
def cubes(draw, max_props=12):
    """Random cubes ``(n_states, n_props, source, target, mask, value)``: deterministic or not,
    complete or not, some overlapping with equal targets."""
    n_props = draw(st.integers(0, max_props))
    n_states = draw(st.integers(1, 5))
    full = (1 << n_props) - 1
    rows = []
    for q in range(n_states):
        for _ in range(draw(st.integers(0, 6))):
            mask = draw(st.integers(0, full))
            rows.append((q, draw(st.integers(0, n_states - 1)), mask, draw(st.integers(0, full)) & mask))
    source, target, mask, value = (np.array([r[i] for r in rows], dtype=np.int64) for i in range(4))
    return n_states, n_props, source, target, mask, value


@settings(max_examples=200, deadline=None)
@given(cubes())
def test_the_letters_from_the_cubes_are_the_table_over_valuations(drawn):
    table, clash = tables.fill_table(*drawn)
    found = tables.fill_letters(*drawn)
    assert (found is None) == (clash is not None)
    if found is not None:
        columns, letters = found
        assert np.array_equal(columns[:, letters], table)
        assert np.array_equal(np.unique(letters), np.arange(columns.shape[1]))  # every letter occurs
        assert np.unique(columns, axis=1).shape[1] == columns.shape[1]  # and no two are alike


@st.composite
def automata_over_letters(draw):
    """A random complete automaton over 6-9 propositions whose rows are painted by random cubes
    (guards of several cubes), built through the table over valuations."""
    rows = draw(rows_over_many_propositions(max_props=9))
    n_rows, width = rows.shape
    n = max(n_rows, int(rows.max()) + 1)
    table = np.vstack([rows, np.tile(np.arange(n_rows, n)[:, None], (1, width))])  # added states loop
    return build_fsa(DenseDelta(table), initial=0, accepting=np.arange(n) % 2 == 1,
                     sink=(table == np.arange(n)[:, None]).all(axis=1),
                     propositions={f"p{i}": f"p{i}" for i in range(width.bit_length() - 1)}, formula=None,
                     spot_formula=None, cosafe=None, spot_version=None)


@settings(max_examples=60, deadline=None)
@given(automata_over_letters(), st.booleans())
def test_from_hoa_over_letters_reads_what_spot_and_the_table_over_valuations_read(fsa, keep_letters):
    text = fsa.to_hoa()
    saved = hoa_text.LETTERS_FROM, tables.LETTERS_FROM
    try:  # the reader of many propositions on these few: over letters, kept as letters or not
        hoa_text.LETTERS_FROM = 1
        tables.LETTERS_FROM = 1 if keep_letters else 1 << 62
        read = from_hoa(text)
    finally:
        hoa_text.LETTERS_FROM, tables.LETTERS_FROM = saved
    table = fsa.transition_table()
    few = 2 * np.unique(table, axis=1).shape[1] <= table.shape[1]  # letters at most half the valuations
    assert isinstance(read.delta, LetterDelta if keep_letters and few else DenseDelta)
    assert read == fsa == from_hoa(text)
    assert np.array_equal(read.transition_table(), table)
    spot_read = read_hoa(text, max_entries=1 << 20)  # Spot's own parser and its BDDs
    assert np.array_equal(spot_read.block.table, table)
    assert read.to_hoa() == text


def _over_many(body: str, n_props: int = 14, complete: bool = True) -> str:
    names = " ".join(f'"p{i}"' for i in range(n_props))
    return (f'HOA: v1\nStates: 2\nStart: 0\nAP: {n_props} {names}\nAcceptance: 1 Inf(0)\n'
            f'properties: trans-labels explicit-labels state-acc{" complete" if complete else ""}\n'
            f"--BODY--\n{body}--END--\n")


@pytest.mark.parametrize(("body", "message"), [
    ("State: 0\n[0 | 13] 1\n[!0&13 | !13] 0\nState: 1 {0}\n[t] 1\n",
     "HOA: state 0 is not deterministic (edges to 1 and 0 on valuation 1)"),
    ("State: 0\n[0&!13] 1\n[!0] 0\nState: 1 {0}\n[t] 1\n",
     "HOA line 8: state 0 has no edge on valuation 8193, but line 6 says 'properties: complete' "
     "(a truncated or damaged file)"),
])
def test_bad_files_over_many_propositions_get_the_messages_of_the_table_over_valuations(body, message):
    text = _over_many(body)
    with pytest.raises(InvalidAutomatonError) as over_letters:
        from_hoa(text, marks="final")
    saved = hoa_text.LETTERS_FROM
    try:
        hoa_text.LETTERS_FROM = 1 << 62
        with pytest.raises(InvalidAutomatonError) as over_valuations:
            from_hoa(text, marks="final")
    finally:
        hoa_text.LETTERS_FROM = saved
    assert str(over_letters.value) == str(over_valuations.value) == message


def test_a_file_over_many_propositions_is_kept_over_its_letters():
    text = _over_many("State: 0\n[0&!13] 1\n[!0 | 13] 0\nState: 1 {0}\n[t] 1\n", complete=False)
    fsa = from_hoa(text, marks="final")
    assert isinstance(fsa.delta, LetterDelta) and fsa.delta.table.shape == (2, 2)
    assert fsa.accepts([{"p0"}]) and not fsa.accepts([{"p0", "p13"}]) and fsa.n_edges == 3


@st.composite
def products(draw):
    """A product's factors over a random split of 1-12 propositions, with random letters."""
    n_props = draw(st.integers(1, 12))
    order = draw(st.permutations(range(n_props)))
    cuts = sorted(draw(st.sets(st.integers(1, max(n_props - 1, 1)), max_size=3)) if n_props > 1 else [])
    factors = []
    for bits in np.split(np.array(order, dtype=np.int64), cuts):
        if not bits.size:
            continue
        count = draw(st.integers(1, 1 << bits.size))
        letters = np.random.default_rng(draw(st.integers(0, 1 << 32))).integers(0, count, 1 << bits.size)
        letters = np.unique(letters, return_inverse=True)[1].reshape(-1)  # every letter occurs
        distinct = np.zeros((1, int(letters.max()) + 1), dtype=np.int64)
        factors.append(Factor(tuple(bits.tolist()), np.zeros((1, bits.size)), distinct, letters))
    empty = np.zeros(1, dtype=np.int64)
    return ProductDelta(tuple(factors), empty, empty, empty, empty, n_props)


@settings(max_examples=100, deadline=None)
@given(products())
def test_the_compiled_letter_map_is_numpys(product):
    from automata import delta

    saved = delta.COMPILED_LETTER_MAP_FROM
    try:
        delta.COMPILED_LETTER_MAP_FROM = 0
        fast = product.letter_map()
        delta.COMPILED_LETTER_MAP_FROM = 99
        slow = product.letter_map()
    finally:
        delta.COMPILED_LETTER_MAP_FROM = saved
    assert np.array_equal(fast, slow)


@settings(max_examples=60, deadline=None)
@given(automata_over_letters())
def test_every_edge_line_is_its_guard_in_hoa_literals(fsa):
    edges = fsa.edge_arrays()
    literals = [str(i) for i in range(len(fsa.propositions))]
    labels = guards.guard_texts(edges, literals, ["!" + x for x in literals], sep="&", empty="t", either=" | ",
                                none="f")
    lines = [line for line in fsa.to_hoa().split("--BODY--\n")[1].splitlines() if line.startswith("[")]
    assert lines == [f"[{label}] {t}" for label, t in zip(labels, edges.target.tolist(), strict=True)]


def test_a_file_left_to_spot_over_many_propositions_is_kept_over_its_letters_too():
    plain = _over_many("State: 0\n[0&!13] 1\n[!0 | 13] 0\nState: 1 {0}\n[t] 1\n")
    aliased = plain.replace("Acceptance:", "Alias: @go 0&!13\nAcceptance:").replace("[0&!13] 1", "[@go] 1")
    fsa = from_hoa(aliased, marks="final")  # aliases: Spot's parser reads the body
    assert isinstance(fsa.delta, LetterDelta) and fsa == from_hoa(plain, marks="final")
