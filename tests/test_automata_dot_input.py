"""DOT automata from other tools (MONA, LTLf2DFA) read with automata.from_dot; FSAs shown in Jupyter.

The files in tests/data/dot/ are real outputs, made with ltlf2dfa 2.0.0 and MONA v1.4-18:

    ltlf2dfa_NAME.dot: python -c "from ltlf2dfa.parser.ltlf import LTLfParser; print(LTLfParser()(F).to_dfa())"
    mona_NAME.dot:     MonaProgram(LTLfParser()(F)).mona_program() written to NAME.mona, then mona -gw NAME.mona

for the formulas in FORMULAS below (in LTLf2DFA's syntax; MONA's free variables are the
propositions upper-cased, in the order of the program's var2 line, given in MONA_VARIABLES).
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest

import automata
from automata import from_dot, translate
from tlkit import InvalidAutomatonError

DATA = Path(__file__).parent / "data" / "dot"
#: name -> (tlkit formula, LTLf2DFA formula)
FORMULAS = {
    "fig1": ("F p2 & (!p2 U p1)", "F(p2) & (!p2 U p1)"),
    "abc": ("F a & F b & F c", "F(a) & F(b) & F(c)"),
    "ga": ("G a", "G(a)"),
    "seq": ("F(a & X F b) & G !c", "F(a & X(F(b))) & G(!c)"),
}
MONA_VARIABLES = {"fig1": ["p2", "p1"], "abc": ["a", "b", "c"], "ga": ["a"], "seq": ["a", "b", "c"]}


def same_language_on_nonempty_words(read, reference, max_length: int = 4) -> None:
    """Every word of 1..max_length letters over the reference's propositions is accepted by
    both or neither (MONA and LTLf2DFA may accept the empty word; tlkit never does)."""
    names = reference.proposition_names
    assert set(read.proposition_names) <= set(names)
    letters = [{n for i, n in enumerate(names) if v >> i & 1} for v in range(1 << len(names))]
    for length in range(1, max_length + 1):
        for word in itertools.product(letters, repeat=length):
            mine = [{n for n in letter if n in read.propositions} for letter in word]
            assert read.accepts(mine) == reference.accepts(list(word)), (word, read, reference)


@pytest.mark.parametrize("name", sorted(FORMULAS))
def test_ltlf2dfa_output_has_the_language_of_tlkits_translation(name):
    read = from_dot(DATA / f"ltlf2dfa_{name}.dot")
    same_language_on_nonempty_words(read, translate(FORMULAS[name][0]))


@pytest.mark.parametrize("name", sorted(FORMULAS))
def test_mona_output_has_the_language_of_tlkits_translation(name):
    read = from_dot(DATA / f"mona_{name}.dot", variables=MONA_VARIABLES[name])
    same_language_on_nonempty_words(read, translate(FORMULAS[name][0]))
    assert read.proposition_names == tuple(MONA_VARIABLES[name])


def test_the_minimal_dfas_agree_where_the_empty_word_does_not_matter():
    # F a & F b & F c does not hold on the empty trace: the same 8 states, numbered alike
    ltlf2dfa = from_dot(DATA / "ltlf2dfa_abc.dot")
    mona = from_dot(DATA / "mona_abc.dot", variables=["a", "b", "c"])
    ours = translate("F a & F b & F c")
    assert ltlf2dfa.n_states == mona.n_states == ours.n_states == 8
    assert [s.name for s in mona.states] == [s.name for s in ours.states]


def test_accepting_states_are_double_circles_as_graphviz_reads_them():
    # LTLf2DFA writes "node [shape = doublecircle]; 1; node [shape = circle]; 1;" for G(a):
    # Graphviz keeps the shape a node had when first mentioned, so state 1 accepts
    fsa = from_dot(DATA / "ltlf2dfa_ga.dot")
    assert fsa.states[fsa.initial].accepting
    assert fsa.accepts([{"a"}, {"a"}]) and not fsa.accepts([{"a"}, set()])


def test_from_dot_takes_text_or_a_path():
    text = (DATA / "ltlf2dfa_fig1.dot").read_text()
    assert from_dot(text) == from_dot(DATA / "ltlf2dfa_fig1.dot") == from_dot(str(DATA / "ltlf2dfa_fig1.dot"))


@pytest.mark.parametrize("text, variables, message", [
    ("digraph { 1 -> 2 [label=\"a\"]; }", None, "one arrow from an 'init' node"),
    ((DATA / "mona_fig1.dot").read_text(), None, "pass variables="),
    ((DATA / "mona_fig1.dot").read_text(), ["a"], "labels have \\[2\\] bits, but 1 variables"),
    ("digraph { init [shape=plaintext, label=\"\"]; init -> 1; 1 -> 1 [label=\"a\"]; 1 -> 2 [label=\"true\"]; }",
     None, "not deterministic"),
    ("digraph { init [shape=plaintext, label=\"\"]; init -> 1; 1 -> 1 [label=\"a &\"]; }", None, "label 'a &'"),
    ("digraph {", None, "DOT: cannot parse"),
    ("digraph { init [shape=plaintext, label=\"\"]; init -> 1; 1 -> 1 [label=\"F a\"]; }", None, "Boolean"),
])
def test_from_dot_refuses_what_is_not_a_dfa(text, variables, message):
    with pytest.raises(InvalidAutomatonError, match=message):
        from_dot(text, variables=variables)


def test_from_dot_completes_with_a_rejecting_state():
    fsa = from_dot('digraph { node [shape=doublecircle]; 2; init [shape=plaintext, label=""]; init -> 1; '
                   '1 -> 2 [label="a"]; 2 -> 2 [label="true"]; }')
    assert fsa.n_states == 3 and fsa.trap is not None and not fsa.accepts([set()]) and fsa.accepts([{"a"}])


# -- Jupyter -------------------------------------------------------------------------------


def test_an_fsa_shows_itself_as_svg_in_jupyter():
    fsa = translate("F p2 & (!p2 U p1)")
    bundle = fsa._repr_mimebundle_()
    assert bundle["text/plain"] == repr(fsa)
    svg = bundle["image/svg+xml"]
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg and ">p2 &amp; !p1<" in svg
    assert fsa._repr_svg_() == svg


def test_a_large_fsa_shows_without_labels_and_a_huge_one_as_text():
    big = translate(" & ".join(f"F a{i}" for i in range(1, 8)))  # 128 states: no edge labels
    svg = big._repr_svg_()
    assert "<svg" in svg and "!a1" not in svg and "!a7" not in svg  # no guard drawn
    huge = translate(" & ".join(f"F a{i}" for i in range(1, 12)))  # 177,147 edges: not drawn
    assert huge._repr_svg_() is None and set(huge._repr_mimebundle_()) == {"text/plain"}


def test_graphviz_is_imported_only_to_draw():
    code = ("import sys, automata; f = automata.translate('F a'); f.to_json(); "
            "print('graphviz' in sys.modules, end=' '); f._repr_svg_(); print('graphviz' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).parent.parent).stdout
    assert out.strip() == "False True"


def test_from_dot_is_exported():
    assert "from_dot" in automata.__all__ and automata.from_dot is from_dot
