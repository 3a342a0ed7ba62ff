"""File formats at scale: linear reading and writing (counted, not timed), limits on reading."""

from __future__ import annotations

import cProfile
import pstats

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import automata
from automata.delta import DenseDelta
from automata.fsa import FSA, State
from automata.guards import parse_sop
from automata.tables import fill_table
from tlkit import AutomatonTooLargeError
from tlkit.cli import main
from tlkit.printer import to_text


def chain(n: int) -> FSA:
    """``n`` states over one proposition: ``a`` moves on, ``!a`` stays; the last state accepts."""
    table = np.empty((n, 2), dtype=np.int64)
    table[:, 0] = np.arange(n)
    table[:, 1] = np.minimum(np.arange(n) + 1, n - 1)
    table.setflags(write=False)
    states = tuple(State(i, f"q{i}" if i < n - 1 else "qf", i == 0, i == n - 1, False) for i in range(n))
    return FSA(None, None, {"a": "a"}, states, None, None, frozenset({n - 1}), DenseDelta(table))


def calls(function, *args) -> int:
    """Python-level function calls made by ``function(*args)`` (a measure of work that no
    load on the machine changes)."""
    profile = cProfile.Profile()
    profile.enable()
    function(*args)
    profile.disable()
    return pstats.Stats(profile).total_calls  # type: ignore[attr-defined]


@pytest.mark.parametrize("n", [2_000])
def test_reading_and_writing_do_work_linear_in_the_states(n):
    small, large = chain(n), chain(4 * n)
    small_text, large_text = small.to_json(), large.to_json()
    write = calls(automata.to_json, chain(4 * n)) / calls(automata.to_json, chain(n))
    read = calls(automata.from_json, large_text) / calls(automata.from_json, small_text)
    assert write < 4.4 and read < 4.4  # 4x the states, at most 4x the work (plus slack)
    back = automata.from_json(large_text)
    assert back == large and back.accepts([{"a"}] * (4 * n - 1)) and not back.accepts([{"a"}] * (4 * n - 2))


def test_reading_work_is_linear_in_the_edges_of_a_product():
    def conjunction(k):
        return automata.translate(" & ".join(f"F a{i}" for i in range(1, k + 1)))

    six, eight = conjunction(6).to_json(), conjunction(8).to_json()  # 729 and 6,561 edges
    # work grows with the file (9x the edges, each guard a little longer), not faster
    assert calls(automata.from_json, eight) / calls(automata.from_json, six) < len(eight) / len(six) * 1.1


def test_a_file_over_the_state_limit_is_refused_before_it_is_built(tmp_path):
    path = tmp_path / "big.json"
    automata.save(chain(50), path)
    with pytest.raises(AutomatonTooLargeError, match=r"has 50 states, over the limit of 49 for reading \(max_states"):
        automata.load(path, max_states=49)
    assert automata.load(path, max_states=50).n_states == 50
    assert main(["render", str(path), "-o", str(tmp_path / "f.svg"), "--max-states", "10"]) == 2
    assert not (tmp_path / "f.svg").exists()


def test_the_state_limit_message_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "big.json"
    automata.save(chain(12), path)
    assert main(["render", str(path), "-o", str(tmp_path / "f.svg"), "--max-states", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "12 states, over the limit of 10" in err[0] and "--max-states" in err[0]


_literal = st.tuples(st.booleans(), st.sampled_from(["a", "b", "c", "x1"]))


@given(st.lists(st.lists(_literal, min_size=1, max_size=4), min_size=1, max_size=4))
def test_a_guard_read_quickly_prints_back_as_its_text(terms):
    text = " | ".join(" & ".join(("" if positive else "!") + name for positive, name in term) for term in terms)
    index = {"a": 0, "b": 1, "c": 2, "x1": 3}
    formula, cubes = parse_sop(text, index, {})
    assert to_text(formula) == text
    truth = np.zeros(16, dtype=bool)
    for mask, value in cubes:
        truth |= (np.arange(16) & mask) == value
    expected = np.array([
        any(all(bool(v >> index[n] & 1) == p for p, n in term) for term in terms) for v in range(16)
    ])
    assert np.array_equal(truth, expected)


@given(st.integers(1, 4), st.data())
def test_fill_table_matches_cube_by_cube_evaluation(n_props, data):
    width = 1 << n_props
    cubes = data.draw(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 3), st.integers(0, width - 1),
                                         st.integers(0, width - 1)), max_size=12))
    source, target, mask, value = (np.array([c[i] for c in cubes], dtype=np.int64) for i in range(4))
    table, clash = fill_table(3, n_props, source, target, mask, value)
    writes: dict[tuple[int, int], set[int]] = {}
    for q, t, m, v in cubes:
        for u in range(width):
            if u & m == v & m:
                writes.setdefault((q, u), set()).add(t)
    clashing = {key for key, targets in writes.items() if len(targets) > 1}
    assert (clash is not None) == bool(clashing)
    if clash is None:
        for (q, u), targets in writes.items():
            assert table[q, u] == next(iter(targets))
        assert (table >= 0).sum() == len(writes)
    else:
        q = int(source[clash.cube])
        assert (q, clash.valuation) in clashing and clash.other_target in writes[(q, clash.valuation)]


def test_hoa_work_is_linear_in_the_edges():
    def conjunction(k):
        return automata.translate(" & ".join(f"F a{i}" for i in range(1, k + 1)))

    six, eight = conjunction(6), conjunction(8)  # 729 and 6,561 edges
    six_text, eight_text = six.to_hoa(), eight.to_hoa()
    growth = len(eight_text) / len(six_text) * 1.1  # the file's growth: 9x the edges, longer guards
    assert calls(automata.to_hoa, eight) / calls(automata.to_hoa, six) < growth
    assert calls(automata.from_hoa, eight_text) / calls(automata.from_hoa, six_text) < growth
    assert automata.from_hoa(eight_text) == eight


def test_chain_hoa_round_trip_is_linear_in_the_states():
    small, large = chain(2_000), chain(8_000)
    assert calls(automata.to_hoa, large) / calls(automata.to_hoa, small) < 4.4
    small_text, large_text = small.to_hoa(), large.to_hoa()
    assert calls(automata.from_hoa, large_text) / calls(automata.from_hoa, small_text) < 4.4
    assert automata.from_hoa(large_text).n_states == 8_000
