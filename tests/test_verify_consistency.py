"""A disagreement explained: an automaton file inconsistent with its formula, or an internal error.

The files are edited as a user would: an edge's target swapped with another's, and the content
hash recomputed the way ``automata/json_format.py`` computes it, so that the file loads.
"""

import itertools
import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import automata
from automata.json_format import _PROVENANCE, _hash
from tests.strategies import formulas
from tlkit import parse
from tlkit.cli import main
from tlkit.errors import InvalidAutomatonError
from tlkit.printer import to_text
from verify.consistency import disagreement_cause, language_difference
from verify.verifier import Settings, make_report, verify_traces


def _edited(fsa, source: int, first: int, second: int) -> str:
    """``fsa``'s JSON with the targets of two edges out of ``source`` swapped and the hash recomputed."""
    doc = json.loads(automata.to_json(fsa, version=1))
    edges = [e for e in doc["edges"] if e["source"] == source]
    a, b = edges[first], edges[second]
    a["target"], b["target"] = b["target"], a["target"]
    doc["edges"].sort(key=lambda e: (e["source"], e["target"]))
    content = {k: v for k, v in doc.items() if k != "content_hash" and k not in _PROVENANCE}
    doc["content_hash"] = _hash(content)
    return json.dumps(doc, indent=2)


def _write_edited(path, formula="F a", source=0):
    path.write_text(_edited(automata.translate(formula), source, 0, 1))
    return str(path)


def test_translated_automata_agree_with_their_formulas():
    for text in ("F a", "F a & F b & F c", "a U b", "G(a -> F b)", "F(x >= 2) & G(y <= 1)", "X a | WX !b"):
        assert language_difference(automata.translate(text)) is None


def test_swapped_edge_gives_a_shortest_witness():
    edited = automata.from_json(_edited(automata.translate("F a"), 0, 0, 1))
    assert language_difference(edited) == ("accepts", [[]])  # reading no `a` now leads to the accepting state
    assert edited.accepts([set()]) and not automata.translate("F a").accepts([set()])


@given(formulas(max_leaves=6, with_constants=False), st.data())
def test_the_witness_is_real_and_no_witness_means_same_words(formula, data):
    fsa = automata.translate(formula)
    branching = [q for q in range(fsa.n_states) if len(fsa.out_edges(q)) >= 2]
    assume(branching)
    source = data.draw(st.sampled_from(branching))
    first, second = data.draw(st.lists(st.integers(0, len(fsa.out_edges(source)) - 1), min_size=2, max_size=2,
                                       unique=True))
    try:
        edited = automata.from_json(_edited(fsa, source, first, second))
    except InvalidAutomatonError:  # the edit broke an invariant the reader checks: not this case
        assume(False)
    reference = automata.translate(to_text(formula))
    difference = language_difference(edited)
    if difference is not None:
        kind, word = difference
        assert edited.accepts(word) == (kind == "accepts") != reference.accepts(word)
        return
    names = fsa.proposition_names
    letters = [set(c) for n in range(len(names) + 1) for c in itertools.combinations(names, n)]
    for length in (1, 2, 3):
        for word in itertools.product(letters, repeat=length):
            assert edited.accepts(list(word)) == reference.accepts(list(word))


def test_cli_says_the_file_is_inconsistent(tmp_path, capsys):
    spec = _write_edited(tmp_path / "edited.json")
    trace = tmp_path / "t.csv"
    trace.write_text("a\n1\n1\n")  # `a` holds: F a is true (rho = 1), the edited automaton rejects
    out = tmp_path / "report"
    assert main(["verify", "--traces", str(trace), "--spec", spec, "-o", str(out), "--json"]) == 1
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "DISAGREEMENT" in lines[0] and "bug" not in lines[0] and "internal" not in lines[0]
    assert f"the automaton from {spec} is inconsistent with its formula 'F a'" in lines[0]
    assert "it accepts the word [{}], which the formula rejects" in lines[0]  # a shortest witness, found first
    assert data["disagreement_cause"] in lines[0] and data["disagreements"] == 1
    assert "inconsistent with its formula" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text())["disagreement_cause"] == data["disagreement_cause"]


def test_consistent_automaton_makes_a_disagreement_an_internal_error():
    fsa = automata.translate("F a")
    verdict = verify_traces({"a": np.array([1.0, 1.0])}, parse(fsa.formula), fsa, Settings())
    assert verdict.disagreements == 0
    faulty = replace(verdict, disagreements=1)  # what a bug in the robustness would produce
    report = make_report("F a", "test", (faulty,), Settings(), {}, fsa=fsa)
    assert "internal error" in report.disagreement_cause and "inconsistent" not in report.disagreement_cause
    assert make_report("F a", "test", (verdict,), Settings(), {}, fsa=fsa).disagreement_cause is None


def test_formula_over_a_proposition_the_file_lacks():
    doc = json.loads(automata.to_json(automata.translate("F a"), version=1))
    doc["formula"] = "F a & F b"
    content = {k: v for k, v in doc.items() if k != "content_hash" and k not in _PROVENANCE}
    doc["content_hash"] = _hash(content)
    edited = automata.from_json(json.dumps(doc))
    assert language_difference(edited) == ("alphabet", None)
    assert "propositions the automaton lacks" in disagreement_cause(edited, "x.json")


@pytest.fixture(scope="module")
def edited_run(tmp_path_factory):
    """A run trained with a scenario whose automaton file was edited (the start no longer needs site a)."""
    from pathlib import Path

    import learners

    folder = tmp_path_factory.mktemp("edited")
    spec = folder / "abc.json"
    fsa = automata.translate("F a & F b & F c")
    targets = [e.target for e in fsa.out_edges(0)]
    spec.write_text(_edited(fsa, 0, targets.index(0), targets.index(1)))  # swap q0's loop and its `a` edge
    text = (Path(learners.__file__).parent / "scenarios" / "paper.toml").read_text()
    (folder / "edited.toml").write_text(text.replace('formula = "F a & F b & F c"', f'file = "{spec}"'))
    assert main(["train", str(folder / "edited.toml"), "--algo", "semi", "--seeds", "1", "--episodes", "300",
                 "-o", str(folder / "run")]) == 0
    return folder / "run"


def test_run_with_an_edited_automaton_file(edited_run, capsys):
    capsys.readouterr()
    assert main(["verify", str(edited_run), "--episodes", "300"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DISAGREEMENT" in err[0]
    assert f"the automaton from {edited_run / 'fsa.json'} is inconsistent with its formula" in err[0]
