"""One place decides what a spec argument is: formula text, a formula, an automaton, or an FSA file."""

from __future__ import annotations

import pytest

import automata
from tlkit.errors import InvalidAutomatonError, ParseError
from tlkit.parser import parse
from tlkit.printer import to_text


def test_every_form_of_a_spec_gives_the_same_formula_and_automaton(tmp_path):
    formula, fsa = automata.load_spec("F a & (!a U b)")
    assert formula == parse("F a & (!a U b)") and fsa.formula == to_text(formula)
    path = automata.save(fsa, tmp_path / "spec.json")
    for spec in (str(path), path, fsa, formula):
        again, other = automata.load_spec(spec)
        assert again == formula and other.content_hash == fsa.content_hash


def test_a_json_name_is_a_file_and_a_missing_one_says_so(tmp_path):
    with pytest.raises(InvalidAutomatonError, match="FSA file not found"):
        automata.load_spec(str(tmp_path / "x.json"))
    with pytest.raises(InvalidAutomatonError, match="FSA file not found"):
        automata.load_spec(tmp_path / "spec")
    with pytest.raises(ParseError):
        automata.load_spec("F (")
