"""`tlkit compile` and `tlkit render` through tlkit.cli.main: outputs, summaries, every error path."""

from __future__ import annotations

import json
import shutil

import pytest
import spot

from automata import load, translate
from tlkit.cli import main

TASKS = """# the paper's two tasks
fig1: F p2 & (!p2 U p1)

fig4: F a & F b & F c
"""


def files(folder) -> list[str]:
    return sorted(p.name for p in folder.rglob("*")) if folder.exists() else []


def fails(capsys, argv, message, *, prefix="tlkit compile") -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    first = err.splitlines()[0]
    assert first.startswith(f"{prefix}: error: ") and message in first, err
    assert "Traceback" not in err
    return err


def test_compile_one_formula_writes_the_default_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compile", "F a & F b & F c", "-o", str(out)]) == 0
    assert files(out) == ["fsa.dot", "fsa.hoa", "fsa.json", "fsa.svg"]
    stdout = capsys.readouterr().out
    assert "F a & F b & F c\n  8 states, 27 edges, co-safe, terminal\n" in stdout
    assert f"wrote {out / 'fsa.json'}, {out / 'fsa.dot'}" in stdout
    assert load(out / "fsa.json") == translate("F a & F b & F c")
    assert (out / "fsa.svg").read_text().lstrip().startswith("<?xml")
    assert "final = states marked {0}" in (out / "fsa.hoa").read_text()


def test_compile_chosen_formats_and_a_non_cosafe_note(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["compile", "G a & F b", "-o", str(out), "--format", "json,PNG,pdf"]) == 0
    assert files(out) == ["fsa.json", "fsa.pdf", "fsa.png"]
    captured = capsys.readouterr()
    assert "3 states, 6 edges, not co-safe, not terminal" in captured.out
    assert "note: 'G a & F b' is not syntactically co-safe: an episode cannot stop on acceptance" in captured.err


def test_compile_a_file_of_named_formulas(tmp_path, capsys):
    tasks = tmp_path / "tasks.txt"
    tasks.write_text(TASKS)
    out = tmp_path / "many"
    assert main(["compile", "-f", str(tasks), "-o", str(out), "--format", "json,dot"]) == 0
    assert files(out) == ["fig1.dot", "fig1.json", "fig4.dot", "fig4.json"]
    stdout = capsys.readouterr().out
    assert "fig1: F p2 & (!p2 U p1)\n  4 states, 8 edges" in stdout and "wrote 4 files to" in stdout
    assert load(out / "fig4.json").n_states == 8


def test_render_an_fsa_file(tmp_path, capsys):
    main(["compile", "F p2 & (!p2 U p1)", "-o", str(tmp_path), "--format", "json"])
    capsys.readouterr()
    assert main(["render", str(tmp_path / "fsa.json"), "-o", str(tmp_path / "fig1.pdf")]) == 0
    assert (tmp_path / "fig1.pdf").read_bytes()[:5] == b"%PDF-"
    assert capsys.readouterr().out == f"wrote {tmp_path / 'fig1.pdf'} (4 states, 8 edges)\n"


def test_render_a_large_automaton_says_labels_were_dropped(tmp_path, capsys):
    main(["compile", " & ".join(f"F a{i}" for i in range(1, 8)), "-o", str(tmp_path), "--format", "json"])
    capsys.readouterr()
    assert main(["render", str(tmp_path / "fsa.json"), "-o", str(tmp_path / "big.svg")]) == 0
    assert "note: edge labels dropped: 128 states" in capsys.readouterr().err


def test_too_many_edges_skip_the_default_figure_but_fail_an_asked_one(tmp_path, capsys, monkeypatch):
    import automata.commands._compile as work
    import automata.figures as figures

    monkeypatch.setattr(work, "MAX_DRAWN_EDGES", 20)
    monkeypatch.setattr(figures, "MAX_DRAWN_EDGES", 20)
    assert main(["compile", "F a & F b & F c", "-o", str(tmp_path / "a")]) == 0
    assert files(tmp_path / "a") == ["fsa.dot", "fsa.hoa", "fsa.json"]
    assert "note: no svg figure: 27 edges are too many to draw (limit 20)" in capsys.readouterr().err
    assert main(["compile", "F a & F b & F c", "-o", str(tmp_path / "b"), "--format", "json,svg"]) == 2
    assert "27 edges, too many to draw (limit 20)" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


# -- every bad input: exit 2, one line, nothing written ---------------------------------


def test_malformed_formula(tmp_path, capsys):
    err = fails(capsys, ["compile", "F (a &", "-o", str(tmp_path / "o")], "expected a formula")
    assert "^" in err  # the caret excerpt follows the one error line
    assert files(tmp_path) == []


def test_spot_failure(tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("out of BDD nodes")

    monkeypatch.setattr(spot, "translate", broken)
    fails(capsys, ["compile", "F a", "-o", str(tmp_path / "o")], "Spot could not translate")
    assert files(tmp_path) == []


def test_state_count_over_the_limit(tmp_path, capsys):
    fails(
        capsys, ["compile", "F a & F b & F c", "-o", str(tmp_path / "o"), "--max-states", "4"],
        "the automaton has 8 states, over the limit of 4; raise the limit with --max-states",
    )
    assert files(tmp_path) == []


def test_output_folder_is_a_file(tmp_path, capsys):
    (tmp_path / "taken").write_text("x")
    fails(capsys, ["compile", "F a", "-o", str(tmp_path / "taken")], "exists and is not a folder")
    fails(capsys, ["compile", "F a", "-o", str(tmp_path / "taken" / "sub")], "taken")
    assert files(tmp_path) == ["taken"]


def test_a_bad_line_in_a_file_writes_nothing_at_all(tmp_path, capsys):
    tasks = tmp_path / "tasks.txt"
    for text, message in [
        (TASKS + "broken: F (a\n", "tasks.txt:5: expected ')'"),
        (TASKS + "no colon here\n", "tasks.txt:5: expected 'name: formula'"),
        (TASKS + "fig1: F a\n", "tasks.txt:5: the name 'fig1' is already used on line 2"),
        (TASKS + "../up: F a\n", "tasks.txt:5: '../up' cannot name output files"),
        (TASKS + "big: F a & F b & F c & F d\n", "tasks.txt:5: the automaton has 16 states"),
        ("# nothing\n\n", "no 'name: formula' lines"),
    ]:
        tasks.write_text(text)
        fails(capsys, ["compile", "-f", str(tasks), "-o", str(tmp_path / "o"), "--max-states", "10"], message)
        assert files(tmp_path) == ["tasks.txt"]


def test_missing_or_unreadable_formula_file(tmp_path, capsys):
    fails(capsys, ["compile", "-f", str(tmp_path / "none.txt"), "-o", str(tmp_path / "o")], "No such file")
    (tmp_path / "latin.txt").write_bytes(b"a: F \xe9\n")
    fails(capsys, ["compile", "-f", str(tmp_path / "latin.txt"), "-o", str(tmp_path / "o")], "not a UTF-8 text file")
    assert files(tmp_path) == ["latin.txt"]


@pytest.mark.parametrize("argv, message", [
    (["compile", "F a", "-o", "x", "--format", "json,gif"], "unknown format 'gif'"),
    (["compile", "F a", "-o", "x", "--max-states", "0"], "expected a positive integer"),
    (["compile", "F a", "-f", "t.txt", "-o", "x"], "not allowed with"),
    (["compile", "-o", "x"], "one of the arguments formula -f/--file is required"),
    (["compile", "F a"], "the following arguments are required: -o/--output"),
    (["render", "fsa.json"], "the following arguments are required: -o/--output"),
])
def test_usage_errors_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert files(tmp_path) == []


def test_render_errors(tmp_path, capsys):
    good = tmp_path / "fsa.json"
    main(["compile", "F a", "-o", str(tmp_path), "--format", "json"])
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    fails(capsys, ["render", str(bad), "-o", str(tmp_path / "f.svg")], "bad.json: not JSON", prefix="tlkit render")
    doc = json.loads(good.read_text())
    doc["states"][0] = "edited"  # version 2: states are listed by name
    bad.write_text(json.dumps(doc))
    fails(capsys, ["render", str(bad), "-o", str(tmp_path / "f.svg")], "content_hash: does not match", prefix="tlkit render")
    fails(capsys, ["render", str(good), "-o", str(tmp_path / "f.gif")], "expected a .svg, .png or .pdf", prefix="tlkit render")
    fails(capsys, ["render", str(tmp_path / "none.json"), "-o", str(tmp_path / "f.svg")], "No such file", prefix="tlkit render")
    fails(capsys, ["render", str(good), "-o", str(tmp_path / "no" / "f.svg")], "No such file", prefix="tlkit render")
    assert files(tmp_path) == ["bad.json", "fsa.json"]


def test_missing_graphviz(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    fails(capsys, ["compile", "F a", "-o", str(tmp_path / "o")], "Graphviz's 'dot' is needed")
    assert files(tmp_path) == []
    assert main(["compile", "F a", "-o", str(tmp_path / "o"), "--format", "json,hoa"]) == 0
