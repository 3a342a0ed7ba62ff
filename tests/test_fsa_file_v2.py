"""The FSA file, version 2 (transitions as cubes), beside version 1, which is still read; bad files refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

import automata
import tlkit
from automata import from_json, load, translate
from tests.strategies import formulas
from tlkit import InvalidAutomatonError
from tlkit.cli import main

DATA = Path(__file__).parent / "data"
#: Written by tlkit 0.1.0's version-1 writer (before version 2 existed) and kept as it was.
VERSION_1 = DATA / "fsa-version-1.json"


def fig1():
    return translate("F p2 & (!p2 U p1)")


def test_version_2_has_the_documented_fields():
    fsa = fig1()
    doc = json.loads(fsa.to_json())
    assert doc["version"] == 2 and doc["format"] == "tlkit-fsa" and list(doc) == sorted(doc)
    assert doc["states"] == ["q0", "trap", "q1", "qf"]
    assert (doc["initial"], doc["accepting"], doc["trap"]) == (0, [3], 1)
    # state 0 over (p2, p1): !p2&!p1 -> 0, p2&!p1 -> 1, !p2&p1 -> 2, p2&p1 -> 3; q1: !p2 -> q1, p2 -> qf
    assert doc["transitions"] == [[0, 3, 0, 1, 3, 1, 2, 3, 2, 3, 3, 3], [1, 0, 0], [2, 1, 0, 3, 1, 1], [3, 0, 0]]
    assert "edges" not in doc
    assert doc["properties"]["n_edges"] == 8
    # the hash is the automaton's identity: the same in both versions of the file
    assert doc["content_hash"] == fsa.content_hash == json.loads(automata.to_json(fsa, version=1))["content_hash"]
    assert fsa.to_json().count("\n") == len(doc) + len(doc["propositions"]) + len(doc["transitions"]) + 4


def test_a_committed_version_1_file_still_reads_and_writes_back_byte_for_byte():
    text = VERSION_1.read_text(encoding="utf-8")
    old = load(VERSION_1)
    fresh = translate(json.loads(text)["formula"])
    assert old == fresh and old.content_hash == json.loads(text)["content_hash"] == fresh.content_hash
    # the same bytes but for the provenance field naming the writer's version, which is this one's now
    written = text.replace('"tlkit_version": "0.1.0"', f'"tlkit_version": "{tlkit.__version__}"')
    assert written.count(tlkit.__version__) == 1 and '"tlkit_version": "0.1.0"' in text
    assert automata.to_json(old, version=1) == written == automata.to_json(fresh, version=1)
    assert from_json(old.to_json()) == fresh and json.loads(old.to_json())["version"] == 2
    assert [e.text for e in old.edges] == [e.text for e in fresh.edges]


@pytest.mark.parametrize("formula", ["a U (b | c & d) & G(e -> X f)", "F(x <= 3) & \"a b\" U c", "true", "false"])
def test_version_2_round_trip_with_guards_of_several_cubes(formula):
    fsa = translate(formula)
    back = from_json(fsa.to_json())
    assert back == fsa and back.to_json() == fsa.to_json()
    assert [(e.source, e.target, e.text) for e in back.edges] == [(e.source, e.target, e.text) for e in fsa.edges]
    assert np.array_equal(back.transition_table(), fsa.transition_table())


def test_guards_written_otherwise_are_kept_as_written():
    doc = json.loads(fig1().to_json())
    # q1's edges, written as p2 split on p1: [2, !p2], [3, p2 & !p1, p2 & p1]
    doc["transitions"][2] = [2, 1, 0, 3, 3, 1, 3, 3, 3]
    fsa = from_json(json.dumps(doc), verify_hash=False)
    assert [e.text for e in fsa.edges if e.source == 2] == ["!p2", "p2 & p1 | p2 & !p1"]
    assert np.array_equal(fsa.transition_table(), fig1().transition_table())
    with pytest.raises(InvalidAutomatonError, match="content_hash: does not match"):
        from_json(json.dumps(doc))


@pytest.mark.parametrize("formula", [
    "a U (b | c & d) & G(e -> X f)", "F(x <= 3) & \"a b\" U c", "true", "false", "F a1 & F a2 & F a3 & F a4",
    "G((r1 | r2) -> F(g1 & !g2 | g3)) & F(c1 & (c2 | c3))",
])
def test_version_1_files_tlkit_wrote_are_read_from_arrays(formula):
    from automata import json_format

    fsa = translate(formula)
    text = automata.to_json(fsa, version=1)
    doc = json.loads(text)
    back = json_format._from_json_1_arrays(doc, True)  # the files tlkit writes take the array path
    assert back is not None and back.given_edges is None
    assert back == fsa == from_json(text) and automata.to_json(back, version=1) == text
    assert [(e.source, e.target, e.text) for e in back.edges] == [(e.source, e.target, e.text) for e in fsa.edges]
    assert np.array_equal(back.transition_table(), fsa.transition_table())


@settings(max_examples=40, deadline=None)
@given(formulas(max_leaves=6, with_predicates=True))
def test_every_version_1_file_tlkit_writes_reads_from_arrays(f):
    from automata import json_format

    fsa = translate(f)
    text = automata.to_json(fsa, version=1)
    fast = json_format._from_json_1_arrays(json.loads(text), True)
    assert fast is not None and fast == fsa == from_json(fsa.to_json()) and automata.to_json(fast, version=1) == text
    assert [e.text for e in fast.edges] == [e.text for e in fsa.edges]


def test_a_version_1_file_in_another_order_or_spelling_is_read_edge_by_edge_as_before():
    from automata import json_format
    from tests.test_automata_formats import rehash

    fsa = translate("a U (b | c & d) & G(e -> X f)")
    doc = json.loads(automata.to_json(fsa, version=1))
    doc["edges"].reverse()  # another order: the same automaton, its hash over this content
    shuffled = rehash(doc)
    assert from_json(json.dumps(shuffled)) == fsa
    with pytest.raises(InvalidAutomatonError, match="content_hash: does not match"):
        from_json(json.dumps({**shuffled, "content_hash": fsa.content_hash}))
    spelt = json.loads(automata.to_json(fsa, version=1))
    k, edge = next((k, e) for k, e in enumerate(spelt["edges"]) if " & " in e["guard"] and " | " not in e["guard"])
    edge["guard"] = " & ".join(reversed(edge["guard"].split(" & ")))  # the same cube, spelt otherwise
    assert json_format._from_json_1_arrays(rehash(spelt), True) is None
    kept = from_json(json.dumps(rehash(spelt)))
    assert kept.given_edges is not None and edge["guard"] in [e.text for e in kept.edges]
    assert np.array_equal(kept.transition_table(), fsa.transition_table())
    assert kept.content_hash == rehash(spelt)["content_hash"] != fsa.content_hash  # its identity is the file's


def _edited(path, value):
    doc = json.loads(fig1().to_json())
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return json.dumps(doc)


@pytest.mark.parametrize(("path", "value", "message"), [
    (["transitions"], [[0, 0, 0]], "transitions: 1 rows for 4 states"),
    (["transitions", 1], [1, 0], "transitions[1]: expected target, mask, value triples"),
    (["transitions", 1], "1,0,0", "transitions[1]: expected a list of target, mask, value triples"),
    (["transitions", 1], [1, 0, 0.5], "transitions[1][2]: expected an integer, found 0.5"),
    (["transitions", 1], [1, 0, True], "transitions[1][2]: expected an integer, found true"),
    (["transitions", 3], [7, 0, 0], "transitions[3][0]: 7 is not a state id (0..3)"),
    (["transitions", 3], [3, 4, 0], "transitions[3][1]: mask 4 names a proposition beyond the 2 listed"),
    (["transitions", 2], [2, 1, 2, 3, 1, 1], "transitions[2][2]: value sets propositions outside its mask"),
    (["transitions", 2], [3, 1, 1, 2, 1, 0], "transitions[2][3]: targets must come in increasing order"),
    (["transitions", 2], [2, 0, 0, 3, 1, 1], "transitions[2]: the cubes to 'q1' and to 'qf' overlap on {p2}"),
    (["transitions", 2], [2, 1, 0], "transitions[2]: no cube of state 'q1' holds on {p2}"),
    (["transitions", 1], [1, 10**30, 0], "transitions[1][1]: 1000000000000000000000000000000 is out of range"),
    (["states"], ["q0", "q0", "q1", "qf"], "states[1]: 'q0' is empty or used twice"),
    (["states", 2], 7, "states[2]: expected a state name (str), found 7"),
    (["initial"], 4, "initial: 4 is not a state id (0..3)"),
    (["accepting"], [3, 3], "accepting[1]: state 3 listed twice"),
    (["trap"], 2, "trap: state 'q1' is not a rejecting sink"),
    (["trap"], "1", "trap: expected int or null, found \"1\""),
    (["states", 0], "q9", "content_hash: does not match"),
])
def test_a_malformed_version_2_file_is_refused_naming_the_field(path, value, message):
    with pytest.raises(InvalidAutomatonError) as error:
        from_json(_edited(path, value))
    assert message in str(error.value) and "\n" not in str(error.value)


def _nested(depth: int) -> str:
    return '{"format": "tlkit-fsa", "version": 2, "states": ' + "[" * depth + "]" * depth + "}"


@pytest.mark.parametrize(("text", "message"), [
    (_nested(100_000), "not JSON that can be read: lists or objects nested 100,001 levels deep"),
    (_edited(["transitions", 3], [3, 0, 0]).replace("[3, 0, 0]", "[NaN, 0, 0]"), "not strict JSON: NaN is not a number"),
    (_edited(["transitions", 3], [3, 0, 0]).replace("[3, 0, 0]", "[1e400, 0, 0]"),
     "not strict JSON: the number 1e400 is out of a float's range"),
    (_edited(["transitions", 3], [3, 0, 0]).replace('"trap": 1', '"trap": 1, "trap": 2'),
     'not strict JSON: the key "trap" is given twice in one object'),
    (json.dumps(json.loads(automata.to_json(fig1(), version=1))).replace('"target": 1}', '"target": NaN}', 1),
     "not strict JSON: NaN is not a number"),
    (json.dumps(json.loads(automata.to_json(fig1(), version=1))).replace('"target": 1}', '"target": 1e400}', 1),
     "not strict JSON: the number 1e400 is out of a float's range"),
    (json.dumps(json.loads(automata.to_json(fig1(), version=1))).replace('"target": 1}', '"target": 1, "target": 2}', 1),
     'not strict JSON: the key "target" is given twice in one object'),
])
def test_a_file_json_cannot_read_safely_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "fsa.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InvalidAutomatonError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load(path)
    out = tmp_path / "f.svg"
    assert main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"tlkit render: error: {path}: {message}" + err.split(message, 1)[1] and err.count("\n") == 1
    assert "Traceback" not in err and not out.exists()
