"""FSA files: JSON (round trip, determinism, every validation error), HOA both ways, DOT."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os

import numpy as np
import pydot
import pytest
import spot
from hypothesis import given, settings

import automata
from automata import from_hoa, from_json, load, save, translate
from tests.strategies import formulas
from tlkit import InvalidAutomatonError


def fig1():
    return translate("F p2 & (!p2 U p1)")


def rehash(doc: dict) -> dict:
    """The documented hash: SHA-256 of the compact sorted-key JSON, without hash and provenance."""
    content = {k: v for k, v in doc.items() if k not in ("content_hash", "spot_version", "tlkit_version")}
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    doc["content_hash"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return doc


def same_behaviour(a, b) -> None:
    assert a.proposition_names == b.proposition_names
    assert [(s.name, s.initial, s.accepting, s.trap) for s in a.states] == [
        (s.name, s.initial, s.accepting, s.trap) for s in b.states
    ]
    assert np.array_equal(a.transition_table(), b.transition_table())


# -- JSON ----------------------------------------------------------------------------------


def test_json_version_1_has_the_documented_fields():
    fsa = fig1()
    doc = json.loads(automata.to_json(fsa, version=1))
    assert doc["format"] == "tlkit-fsa" and doc["version"] == 1
    assert doc["formula"] == "F p2 & (!p2 U p1)"
    assert doc["spot_formula"] == fsa.spot_formula and '"p2"' in doc["spot_formula"]
    assert doc["propositions"] == [{"name": "p2", "predicate": "p2"}, {"name": "p1", "predicate": "p1"}]
    assert doc["states"][1] == {"id": 1, "name": "trap", "initial": False, "accepting": False, "trap": True}
    assert doc["edges"][1] == {"source": 0, "target": 1, "guard": "p2 & !p1"}
    assert doc["properties"] == {
        "deterministic": True, "complete": True, "cosafe": True, "terminal": True, "n_states": 4, "n_edges": 8,
    }
    assert doc["spot_version"] == spot.version()
    assert doc["content_hash"] == rehash(copy.deepcopy(doc))["content_hash"] == fsa.content_hash
    assert list(doc) == sorted(doc)  # keys sorted


def test_json_is_deterministic_and_hash_ignores_provenance():
    text = fig1().to_json()
    assert text == fig1().to_json() and text.endswith("}\n")
    doc = json.loads(text)
    doc["spot_version"], doc["tlkit_version"] = "9.9", "0.0.1"
    assert from_json(json.dumps(doc)) == fig1()


@settings(max_examples=60)
@given(formulas(max_leaves=6, with_predicates=True))
def test_json_round_trip(f):
    fsa = translate(f)
    back = from_json(fsa.to_json())
    assert back == fsa and back.to_json() == fsa.to_json()
    assert back.formula == fsa.formula and dict(back.propositions) == dict(fsa.propositions)
    same_behaviour(back, fsa)
    assert [e.text for e in back.edges] == [e.text for e in fsa.edges]


def _doc() -> dict:
    return json.loads(automata.to_json(fig1(), version=1))


def _mutations():
    def edit(path, value, again=True):
        def apply(doc):
            target = doc
            for key in path[:-1]:
                target = target[key]
            if value is KeyError:
                del target[path[-1]]
            else:
                target[path[-1]] = value
            return rehash(doc) if again else doc
        return apply

    def drop_edge(doc):
        del doc["edges"][2]
        doc["properties"]["n_edges"] = 7
        return rehash(doc)

    def duplicate_edge(doc):
        doc["edges"].append(dict(doc["edges"][0]))
        return rehash(doc)

    def move_trap(doc):
        doc["states"][0]["trap"], doc["states"][1]["trap"] = True, False
        return rehash(doc)

    def extra(doc):
        doc["colour"] = "red"
        return rehash(doc)

    return [
        ("format", edit(["format"], "dfa"), "format: expected 'tlkit-fsa'"),
        ("future", edit(["version"], 3), "version: 3 is newer than this tlkit reads (2)"),
        ("version type", edit(["version"], "1"), "version: expected a positive integer"),
        ("missing", edit(["edges"], KeyError), "edges: missing"),
        ("extra", extra, "colour: unexpected field"),
        ("state type", edit(["states", 0, "name"], 3), "states[0].name: expected str"),
        ("state bool", edit(["states", 0, "initial"], 1), "states[0].initial: expected bool"),
        ("state id", edit(["states", 1, "id"], 7), "states[1].id: expected 1"),
        ("state name twice", edit(["states", 2, "name"], "q0"), "states[2].name: 'q0' is empty or used twice"),
        ("two initial", edit(["states", 2, "initial"], True), "exactly one state must be initial"),
        ("false trap", move_trap, "states[0].trap: state 'q0' is not a rejecting sink"),
        ("two traps", edit(["states", 0, "trap"], True), "states: at most one state may be the trap"),
        ("target", edit(["edges", 1, "target"], 99), "edges[1].target: 99 is not a state id (0..3)"),
        ("guard syntax", edit(["edges", 0, "guard"], "p2 &"), "edges[0].guard: expected a formula"),
        ("guard temporal", edit(["edges", 0, "guard"], "F p2"), "edges[0].guard: a guard is a Boolean combination"),
        ("guard atom", edit(["edges", 0, "guard"], "!p2 & !zz"), "edges[0].guard: unknown proposition 'zz'"),
        ("guard predicate", edit(["edges", 0, "guard"], "x <= 2"), "edges[0].guard: a guard is a Boolean combination"),
        ("overlap", edit(["edges", 0, "guard"], "!p2"), "edges[2].guard: overlaps the edge from 'q0' to 'q0' on {p1}"),
        ("incomplete", drop_edge, "edges: no edge from state 'q0' on {p1}"),
        ("duplicate edge", duplicate_edge, "edges[8]: a second edge from 0 to 0"),
        ("n_edges", edit(["properties", "n_edges"], 9), "properties.n_edges: the file says 9, the automaton has 8"),
        ("terminal", edit(["properties", "terminal"], False), "properties.terminal: the file says false"),
        ("property type", edit(["properties", "cosafe"], "yes"), "properties.cosafe: expected bool or null"),
        ("formula", edit(["formula"], "F (p2"), "formula: expected ')'"),
        ("proposition twice", edit(["propositions", 1, "name"], "p2"), "propositions[1].name: 'p2' listed twice"),
        ("predicate", edit(["propositions", 0, "predicate"], "p2 &"), "propositions[0].predicate"),
        ("predicate kind", edit(["propositions", 0, "predicate"], "F x"), "propositions[0].predicate: expected a predicate"),
        ("hand edit", edit(["states", 2, "name"], "q9", again=False), "content_hash: does not match"),
    ]


@pytest.mark.parametrize("label, mutate, message", _mutations(), ids=[m[0] for m in _mutations()])
def test_from_json_refuses_a_malformed_file_naming_the_field(label, mutate, message):
    text = json.dumps(mutate(_doc()))
    with pytest.raises(InvalidAutomatonError) as error:
        from_json(text)
    assert message in str(error.value)


@pytest.mark.parametrize("text, message", [
    ("{not json", "not JSON: "), ("[1, 2]", "expected a JSON object, found list"), ("", "not JSON"),
])
def test_from_json_refuses_non_fsa_text(text, message):
    with pytest.raises(InvalidAutomatonError, match=message):
        from_json(text)


def test_hand_written_files_load_without_the_hash_check():
    doc = _doc()
    doc["states"][2]["name"] = "waiting"
    doc["content_hash"] = "0" * 64
    fsa = from_json(json.dumps(doc), verify_hash=False)
    assert fsa.states[2].name == "waiting" and fsa.content_hash != "0" * 64
    assert fsa.accepts([{"p1"}, {"p2"}])


def test_general_guards_are_read_by_evaluation():
    doc = _doc()
    doc["edges"][0]["guard"] = "!(p2 | p1)"
    doc["edges"][3]["guard"] = "(p2 <-> p1) & (p1 -> p2) & p1"
    fsa = from_json(json.dumps(doc), verify_hash=False)
    same_behaviour(fsa, fig1())


def test_save_and_load(tmp_path):
    path = save(fig1(), tmp_path / "fig1.json")
    assert load(path) == fig1()
    (tmp_path / "bad.json").write_bytes(b"\xff\xfe")
    with pytest.raises(InvalidAutomatonError, match="not a UTF-8 text file"):
        load(tmp_path / "bad.json")
    (tmp_path / "empty.json").write_text("{}")
    with pytest.raises(InvalidAutomatonError, match="empty.json: format"):
        load(tmp_path / "empty.json")


def test_a_failed_save_leaves_no_file(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError):
        save(fig1(), tmp_path / "fsa.json")
    assert list(tmp_path.iterdir()) == []


# -- HOA -----------------------------------------------------------------------------------


def test_hoa_states_the_finite_word_convention_and_spot_reads_it():
    fsa = translate("F(x <= 3) & (!b U c)")
    text = fsa.to_hoa()
    assert "final = states marked {0}" in text and 'name: "F(x <= 3) & (!b U c)"' in text
    assert 'tlkit-proposition: "p0" "x <= 3"' in text
    aut = spot.automaton(text)
    assert aut.num_states() == fsa.n_states
    assert [aut.state_is_accepting(q) for q in range(aut.num_states())] == [s.accepting for s in fsa.states]
    assert list(aut.get_state_names()) == [s.name for s in fsa.states]


@settings(max_examples=50)
@given(formulas(max_leaves=6, with_predicates=True))
def test_hoa_round_trip(f):
    fsa = translate(f)
    back = from_hoa(fsa.to_hoa())
    assert back == fsa
    same_behaviour(back, fsa)


_FOREIGN = """HOA: v1
States: 2
Start: 0
AP: 1 "go"
Acceptance: 1 Inf(0)
--BODY--
State: 0
[0] 1
State: 1 {0}
[0] 1
--END--
"""


def test_foreign_hoa_is_completed_and_named():
    fsa = from_hoa(_FOREIGN, marks="final")
    assert fsa.formula is None and fsa.cosafe is None
    assert [s.name for s in fsa.states] == ["q0", "trap", "q1"]
    assert fsa.accepts([{"go"}, {"go"}]) and not fsa.accepts([{"go"}, set()])
    assert fsa.properties.complete and not fsa.properties.terminal


@pytest.mark.parametrize("text, message", [
    ("this is not HOA", "HOA: "),
    (_FOREIGN.replace("[0] 1\nState: 1", "[0] 1\n[t] 0\nState: 1"), "not deterministic"),
    (_FOREIGN.replace("State: 1 {0}\n[0] 1", "State: 1\n[0] 1 {0}\n[!0] 0"), "different acceptance marks"),
])
def test_from_hoa_refuses_what_is_not_a_dfa(text, message):
    with pytest.raises(InvalidAutomatonError, match=message):
        from_hoa(text, marks="final")


# -- DOT -----------------------------------------------------------------------------------


def _graph(text: str) -> pydot.Dot:
    (graph,) = pydot.graph_from_dot_data(text)
    return graph


def test_dot_is_in_the_papers_style():
    fsa = fig1()
    graph = _graph(fsa.to_dot())
    nodes = {n.get_name().strip('"'): n for n in graph.get_nodes() if n.get_name() not in ("node", "edge", "graph")}
    assert set(nodes) == {"__start", "q0", "q1", "qf", "trap"}
    assert nodes["qf"].get("shape") == "doublecircle"
    assert nodes["trap"].get("style") == "filled" and nodes["trap"].get("fillcolor") == '"#d9d9d9"'
    assert nodes["q0"].get("label") == "<q<SUB>0</SUB>>"
    edges = {(e.get_source().strip('"'), e.get_destination().strip('"')): e for e in graph.get_edges()}
    assert ("__start", "q0") in edges
    assert edges[("q0", "trap")].get("label") == '"p2 & !p1"'
    assert edges[("qf", "qf")].get("label") == '"true"'
    assert len(edges) == fsa.n_edges + 1


def test_dot_without_labels_and_with_a_predicate_legend():
    fsa = translate('F(x <= 3) & F "my goal"')
    graph = _graph(fsa.to_dot(labels=False))
    assert all(e.get("label") is None for e in graph.get_edges())
    legend = graph.get_node("__legend")[0]
    assert "p0: x <= 3" in legend.get("label")
    labelled = _graph(fsa.to_dot())
    assert any(e.get("label") == '"p0 & \\"my goal\\""' for e in labelled.get_edges())


def test_to_dot_and_to_hoa_are_exported_functions():
    fsa = fig1()
    assert automata.to_dot(fsa) == fsa.to_dot() and automata.to_hoa(fsa) == fsa.to_hoa()
    assert automata.to_json(fsa) == fsa.to_json()


# -- HOA acceptance, initial states, foreign shapes -----------------------------------------


@pytest.mark.parametrize("acceptance, name", [
    ("1 Fin(0)", "co-Buchi"),
    ("2 Inf(0)&Inf(1)", "generalized-Buchi 2"),
    ("0 t", "all"),
    ("1 Inf(1)", None),
])
def test_from_hoa_refuses_acceptance_without_a_finite_word_reading(acceptance, name):
    text = _FOREIGN.replace("Acceptance: 1 Inf(0)", f"Acceptance: {acceptance}" + (f"\nacc-name: {name}" if name else ""))
    with pytest.raises(InvalidAutomatonError, match=r"no finite-word reading; tlkit reads 'Acceptance: 1 Inf\(0\)'"):
        from_hoa(text)


def test_from_hoa_names_several_initial_states():
    text = _FOREIGN.replace("Start: 0\n", "Start: 0\nStart: 1\n")
    with pytest.raises(InvalidAutomatonError, match=r"2 'Start:' lines \(initial states 0, 1\)"):
        from_hoa(text)
    with pytest.raises(InvalidAutomatonError, match="universal"):
        from_hoa(_FOREIGN.replace("Start: 0\n", "Start: 0&1\n"))
    with pytest.raises(InvalidAutomatonError, match="no 'Start:' line"):
        from_hoa(_FOREIGN.replace("Start: 0\n", ""))


@settings(max_examples=30)
@given(formulas(max_leaves=5))
def test_from_hoa_reads_spots_to_finite_output(f):
    """Spot's own finite automaton (before tlkit completes it): the same words as tlkit's."""
    fsa = translate(f)
    embedded = spot.from_ltlf(spot.formula(fsa.spot_formula), "alive")
    aut = spot.to_finite(spot.translate(embedded, "Buchi", "SBAcc", "Deterministic"), "alive")
    back = from_hoa(aut.to_str("hoa"), marks="final")
    names = fsa.proposition_names
    for length in (1, 2, 3):
        for word in itertools.product(range(1 << len(names)), repeat=length):
            letters = [{n for i, n in enumerate(names) if v >> i & 1} for v in word]
            mine = [{n for n in letter if n in back.propositions} for letter in letters]
            assert back.accepts(mine) == fsa.accepts(letters)


def test_from_hoa_reads_labels_of_any_boolean_shape_and_bodies_left_to_spot():
    shaped = _FOREIGN.replace("[0] 1\nState: 1", "[(0 | !0) & !(!0)] 1\nState: 1")
    assert from_hoa(shaped, marks="final") == from_hoa(_FOREIGN, marks="final")
    aliased = _FOREIGN.replace("AP: 1 \"go\"\n", "AP: 1 \"go\"\nAlias: @g 0\n").replace("[0] 1", "[@g] 1")
    assert from_hoa(aliased, marks="final") == from_hoa(_FOREIGN, marks="final")
    implicit = """HOA: v1
States: 2
Start: 0
AP: 1 "go"
Acceptance: 1 Inf(0)
--BODY--
State: 0
0 1
State: 1 {0}
1 1
--END--
"""
    fsa = from_hoa(implicit, marks="final")
    assert fsa.accepts([set()]) is False and fsa.accepts([{"go"}]) and fsa.accepts([set(), {"go"}, set()])
    with pytest.raises(InvalidAutomatonError, match="uses proposition 3"):
        from_hoa(_FOREIGN.replace("[0] 1\nState: 1", "[3] 1\nState: 1"), marks="final")


def test_from_hoa_refuses_states_beyond_its_header_and_over_the_limit():
    with pytest.raises(InvalidAutomatonError, match="state 2 is used but 'States: 2'"):
        from_hoa(_FOREIGN.replace("State: 1 {0}\n[0] 1", "State: 1 {0}\n[0] 2"), marks="final")
    from tlkit import AutomatonTooLargeError

    with pytest.raises(AutomatonTooLargeError, match="2 states, over the limit of 1 for reading"):
        from_hoa(_FOREIGN, max_states=1, marks="final")
