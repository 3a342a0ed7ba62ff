"""One rule for proposition names: the parser, Spot, the files and the trace readers read the same name."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import automata
from tlkit import Prop, parse
from tlkit.cli import main
from tlkit.errors import ParseError
from tlkit.parser import MAX_DEPTH
from tlkit.printer import spot_name, to_spot

ROOT = Path(__file__).resolve().parents[1]


def test_a_backslash_in_a_quoted_name_reaches_spot_escaped_and_comes_back_as_written():
    fsa = automata.translate(r'F "a\q" & G !"b\\"')
    assert fsa.proposition_names == ("a\\q", "b\\\\")
    assert spot_name("a\\q") == '"a\\\\q"' and to_spot(parse(r'F "a\q"')).text == 'F "a\\\\q"'
    assert fsa.accepts([{"a\\q"}]) and not fsa.accepts([{"a\\q", "b\\\\"}]) and not fsa.accepts([set()])
    for back in (automata.from_json(fsa.to_json()), automata.from_hoa(fsa.to_hoa())):
        assert back == fsa


def test_compile_robustness_and_verify_read_the_same_name(tmp_path, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("a\\q,a b\n-1,1\n1,1\n", encoding="utf-8")
    spec = r'F "a\q" & G "a b"'
    assert main(["compile", spec, "-o", str(tmp_path / "out"), "--format", "json"]) == 0
    doc = json.loads((tmp_path / "out" / "fsa.json").read_text(encoding="utf-8"))
    assert [p["name"] for p in doc["propositions"]] == ["a\\q", "a b"]
    assert main(["robustness", spec, "--trace", str(trace)]) == 0
    assert main(["verify", "--traces", str(trace), "--spec", spec]) == 0
    assert main(["verify", "--traces", str(trace), "--spec", str(tmp_path / "out" / "fsa.json")]) == 0
    out = capsys.readouterr().out
    assert "1  (satisfied)" in out and out.count("verdict: HOLDS") == 2


def test_a_name_with_a_byte_that_is_not_text_is_refused_before_spot():
    with pytest.raises(ValueError, match="holds a byte that is not UTF-8 text"):
        Prop("\udcc3\udca9")
    with pytest.raises(ParseError) as error:
        parse('F "\udcc3\udca9"')
    assert str(error.value) == ("byte 0xc3 is not UTF-8 text (the command line's locale is not UTF-8: set "
                                "LC_ALL=C.UTF-8 or PYTHONUTF8=1) at column 4")


def test_a_non_ascii_name_in_the_c_locale_is_one_line_and_exit_2(tmp_path):
    env = {**os.environ, "PYTHONUTF8": "0", "LC_ALL": "C", "LANG": "C", "PYTHONPATH": str(ROOT)}
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "tlkit", "compile", 'F "é"'.encode(), "-o", str(out)]
    done = subprocess.run(argv, env=env, capture_output=True, cwd=tmp_path, timeout=120)
    err = done.stderr.decode()
    assert done.returncode == 2 and not out.exists()
    assert err == ("tlkit compile: error: byte 0xc3 is not UTF-8 text (the command line's locale is not UTF-8: "
                   "set LC_ALL=C.UTF-8 or PYTHONUTF8=1) at column 4\n")
    # the same name is fine where the command line is UTF-8
    assert automata.translate('F "é"').proposition_names == ("é",)


def test_a_formula_nested_too_deep_gets_one_short_line(tmp_path, capsys):
    text = "(" * 300 + "a" + ")" * 300
    with pytest.raises(ParseError) as error:
        parse(text)
    assert str(error.value) == f"formula nested deeper than {MAX_DEPTH} levels at column {MAX_DEPTH + 1}"
    deep = "!" * 5000 + "a"
    assert main(["compile", deep, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"tlkit compile: error: formula nested deeper than {MAX_DEPTH} levels at column {MAX_DEPTH + 1}\n"
    assert not (tmp_path / "out").exists()


def test_a_long_formula_shows_an_excerpt_around_the_error():
    text = " & ".join(f"F a{i}" for i in range(200)) + " & & b"
    with pytest.raises(ParseError) as error:
        parse(text)
    reason, excerpt, caret = str(error.value).splitlines()
    assert reason == f"expected a formula, found '&' at column {text.index('& & b') + 3}"
    assert len(excerpt) <= 2 + 3 + ParseError.EXCERPT + 3 and excerpt.startswith("  ...") and "& & b" in excerpt
    assert excerpt[len(caret) - 1] == "&" and excerpt[len(caret) - 3:len(caret)] == "& &"
