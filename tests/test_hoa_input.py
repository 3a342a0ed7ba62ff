"""HOA input: v1.1, automata on infinite words never read as finite ones, truncated and inconsistent files refused."""

from __future__ import annotations

import numpy as np
import pytest
import spot
from hypothesis import given, settings
from hypothesis import strategies as st

import automata
from automata import from_hoa, hoa_text, translate
from tlkit import InvalidAutomatonError

FOREIGN = """HOA: v1
States: 2
Start: 0
AP: 1 "go"
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc complete
--BODY--
State: 0
[!0] 0
[0] 1
State: 1 {0}
[t] 1
--END--
"""


def test_hoa_v1_1_is_read():
    text = FOREIGN.replace("HOA: v1\n", "HOA: v1.1\n").replace("complete\n", "complete !univ-branch\n")
    assert from_hoa(text, marks="final") == from_hoa(FOREIGN, marks="final")
    fsa = translate("F a & G !b")
    assert from_hoa(fsa.to_hoa().replace("HOA: v1\n", "HOA: v1.1\n")) == fsa
    with pytest.raises(InvalidAutomatonError, match=r"HOA line 1: expected 'HOA: v1' or 'HOA: v1.1' first, found 'HOA: v2'"):
        from_hoa(FOREIGN.replace("HOA: v1\n", "HOA: v2\n"), marks="final")


def test_a_buchi_automaton_is_not_read_as_a_finite_word_one_unless_the_caller_says_so():
    text = spot.translate("GF a", "Buchi", "SBAcc", "Deterministic").to_str("hoa")  # no finite-word reading at all
    with pytest.raises(InvalidAutomatonError) as error:
        from_hoa(text)
    message = str(error.value)
    assert "Buchi acceptance, on infinite words" in message and 'marks="final"' in message and "\n" not in message
    assert from_hoa(text, marks="final").n_states >= 1  # read, as the caller asked: marked states final
    fsa = translate("F a")
    assert from_hoa(fsa.to_hoa()) == fsa  # tlkit's own files say what their marks mean
    with pytest.raises(ValueError, match="marks must be one of final or None"):
        from_hoa(FOREIGN, marks="buchi")


@pytest.mark.parametrize(("text", "message"), [
    (FOREIGN.replace("[t] 1\n--END--\n", ""), "HOA line 11: the file ends without '--END--' after its body (truncated)"),
    (FOREIGN.split("--BODY--")[0] + "--BODY--\n", "the file ends without '--END--'"),
    (FOREIGN.replace('AP: 1 "go"', 'AP: 2 "go"'), "HOA line 4: 'AP: 2' declares 2 propositions but names 1"),
    (FOREIGN.replace('AP: 1 "go"', 'AP: 1 "go" "stop"'), "HOA line 4: 'AP: 1' declares 1 propositions but names 2"),
    (FOREIGN.replace("[t] 1\n", ""), "HOA line 11: state 1 has no edge on valuation 0, but line 6 says "
                                     "'properties: complete' (a truncated or damaged file)"),
    (FOREIGN.replace("[!0] 0\n", ""), "HOA line 8: state 0 has no edge on valuation 0, but line 6 says"),
    (FOREIGN.replace("State: 1 {0}\n[t] 1\n", ""), "HOA state 1 has no 'State:' line: state 1 has no edge"),
])
def test_a_truncated_or_inconsistent_file_is_refused_naming_the_line(text, message):
    with pytest.raises(InvalidAutomatonError) as error:
        from_hoa(text, marks="final")
    assert message in str(error.value), str(error.value)


def test_without_the_complete_property_missing_edges_go_to_a_rejecting_state():
    text = FOREIGN.replace(" complete\n", "\n").replace("[t] 1\n", "")
    fsa = from_hoa(text, marks="final")
    assert fsa.accepts([{"go"}]) and not fsa.accepts([{"go"}, set()]) and fsa.trap is not None


def test_the_array_reader_and_the_line_reader_agree():
    for formula in ("F p2 & (!p2 U p1)", "a U (b | c & d) & G(e -> X f)", 'F(x <= 3) & "a b" U c', "true", "G a"):
        for text in (translate(formula).to_hoa(),):
            header, body = hoa_text.read_header(text)
            lines = body.partition("--END--")[0]
            fast, slow = hoa_text._body_arrays(lines, len(header.names)), hoa_text._body_lines(lines, len(header.names))
            assert fast is not None
            assert all(np.array_equal(a, b) for a, b in zip(fast[0], slow[0], strict=True))
            assert fast[1] == slow[1] and fast[3] == slow[3]
    shaped = FOREIGN.replace("[!0] 0", "[!(0)] 0")  # parentheses: read line by line
    header, body = hoa_text.read_header(shaped, marks="final")
    assert hoa_text._body_arrays(body.partition("--END--")[0], 1) is None
    assert from_hoa(shaped, marks="final") == from_hoa(FOREIGN, marks="final")


def test_guards_over_many_propositions_are_written_without_a_pass_over_every_valuation_per_edge():
    formula = " & ".join(f"G((r{i} | s{i}) -> X (g{i} | !h{i}))" for i in range(4)) + " & F(c1 & (c2 | c3))"
    fsa = translate(formula)
    assert len(fsa.propositions) == 19 and not fsa.edge_arrays().single()
    assert from_hoa(fsa.to_hoa()) == fsa and automata.from_json(fsa.to_json()) == fsa


# -- guards over many propositions: the compiled ISOP beside the reference ------------------


@st.composite
def rows_over_many_propositions(draw, max_props=11):
    """A few rows over all valuations of 6-11 propositions, each painted by random cubes, so
    guards have several cubes and supports of many propositions."""
    n_props = draw(st.integers(6, max_props))
    n_rows = draw(st.integers(1, 3))
    n_targets = draw(st.integers(1, 4))
    v = np.arange(1 << n_props, dtype=np.int64)
    rows = np.zeros((n_rows, v.size), dtype=np.int64)
    full = (1 << n_props) - 1
    for r in range(n_rows):
        rows[r] = draw(st.integers(0, n_targets - 1))
        for _ in range(draw(st.integers(0, 8))):
            mask = draw(st.integers(0, full))
            value = draw(st.integers(0, full)) & mask
            rows[r, (v & mask) == value] = draw(st.integers(0, n_targets - 1))
    return rows


@settings(max_examples=60, deadline=None)
@given(rows_over_many_propositions())
def test_the_compiled_isop_is_the_reference_on_every_guard(rows):
    from automata import guards

    n_props = rows.shape[1].bit_length() - 1
    classes = guards.LetterClasses.of(None, n_props)
    key = rows + np.arange(rows.shape[0])[:, None] * (int(rows.max()) + 1)
    pairs = np.unique(key)
    owners, targets = pairs // (int(rows.max()) + 1), pairs % (int(rows.max()) + 1)
    fast = guards._other_guards(rows, owners, targets, classes, compiled=True)
    slow = guards._other_guards(rows, owners, targets, classes, compiled=False)
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))
    saved = guards._MIN_CAPACITY, guards._CUBES_PER_GUARD
    try:  # output arrays of one cube: the kernel stops at each row that does not fit, and goes on in longer ones
        guards._MIN_CAPACITY, guards._CUBES_PER_GUARD = 1, 0
        grown = guards._other_guards(rows, owners, targets, classes, compiled=True)
    finally:
        guards._MIN_CAPACITY, guards._CUBES_PER_GUARD = saved
    assert all(np.array_equal(a, b) for a, b in zip(grown, slow, strict=True))
    counts, mask, value = fast
    start = np.r_[0, np.cumsum(counts)]
    for e, (row, target) in enumerate(zip(owners.tolist(), targets.tolist(), strict=True)):
        cubes = list(zip(mask[start[e]:start[e + 1]].tolist(), value[start[e]:start[e + 1]].tolist(), strict=True))
        assert cubes == sorted(guards.guard_cubes(rows[row] == target), key=guards._cube_key)


@settings(max_examples=40, deadline=None)
@given(rows_over_many_propositions(max_props=10), st.booleans())
def test_spot_reads_the_hoa_of_random_automata_over_many_propositions_as_the_automaton(rows, compiled):
    from automata import guards
    from automata.canonical import build_fsa
    from automata.delta import DenseDelta
    from automata.spot_backend import read_hoa

    n_rows, width = rows.shape
    n = max(n_rows, int(rows.max()) + 1)
    table = np.vstack([rows, np.tile(np.arange(n_rows, n)[:, None], (1, width))])  # added states loop
    n_props = width.bit_length() - 1
    fsa = build_fsa(DenseDelta(table), initial=0, accepting=np.arange(n) % 2 == 1,
                    sink=(table == np.arange(n)[:, None]).all(axis=1),
                    propositions={f"p{i}": f"p{i}" for i in range(n_props)}, formula=None, spot_formula=None,
                    cosafe=None, spot_version=None)
    saved = guards.COMPILED_FROM
    guards.COMPILED_FROM = -1 if compiled else 1 << 62
    try:
        text = fsa.to_hoa()
    finally:
        guards.COMPILED_FROM = saved
    read = read_hoa(text, max_entries=1 << 20)  # Spot's own parser and its BDDs
    assert read.names == tuple(fsa.proposition_names)
    assert np.array_equal(read.block.table, fsa.transition_table())
    assert read.block.accepting.tolist() == [s.accepting for s in fsa.states]
    assert from_hoa(text) == fsa


@settings(max_examples=40, deadline=None)
@given(rows_over_many_propositions())
def test_the_compiled_letter_classes_are_numpys(rows):
    from automata import guards

    n_props = rows.shape[1].bit_length() - 1
    _, letters = np.unique(rows, axis=1, return_inverse=True)  # valuations no row tells apart
    letters = letters.reshape(-1).astype(np.int64)
    saved = guards.COMPILED_LETTERS_FROM
    try:
        guards.COMPILED_LETTERS_FROM = 1
        fast = guards.LetterClasses.of(letters, n_props)
        guards.COMPILED_LETTERS_FROM = 99
        slow = guards.LetterClasses.of(letters, n_props)
    finally:
        guards.COMPILED_LETTERS_FROM = saved
    for name in ("letters", "both", "either", "size"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name))
    assert len(fast.pairs) == len(slow.pairs) == n_props
    assert all(np.array_equal(a, b) for p, q in zip(fast.pairs, slow.pairs, strict=True) for a, b in zip(p, q, strict=True))
