"""`tlkit robustness` through the front door, main([...]): outputs and every error path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tlkit.cli import main


@pytest.fixture
def run(capsys):
    """Run the command line; return (exit code, stdout, stderr)."""

    def invoke(*argv: str) -> tuple[int, str, str]:
        try:
            code = main(["robustness", *argv])
        except SystemExit as exit_:  # argparse usage errors
            code = exit_.code
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return invoke


@pytest.fixture
def csv_trace(tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("x,y\n0,0.5\n3,0\n", encoding="utf-8")
    return path


def write(tmp_path, name: str, content: str | bytes):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return str(path)


# ---------------------------------------------------------------------------------------
# Success


def test_value_and_verdict(run, csv_trace):
    # F(x >= 2): max(-2, 1) = 1; G(y <= 1): min(0.5, 1) = 0.5; min = 0.5
    assert run("F(x >= 2) & G(y <= 1)", "--trace", str(csv_trace)) == (0, "0.5  (satisfied)\n", "")
    assert run("G(x >= 2)", "--trace", str(csv_trace)) == (0, "-2  (violated)\n", "")


def test_every_step(run, csv_trace):
    # x U y at t=1: min(y1 = 0, R) = 0; at t=0: max(min(0.5, R), min(0, x0 = 0)) = 0.5
    assert run("x U y", "--trace", str(csv_trace), "--every-step") == (0, "0.5 0\n", "")
    assert run("!y", "--trace", str(csv_trace), "--every-step") == (0, "-0.5 0\n", "")  # never "-0"


def test_json_output_shape(run, csv_trace):
    code, out, err = run("x U y", "--trace", str(csv_trace), "--every-step", "--json")
    assert code == 0 and err == ""
    assert json.loads(out) == {"formula": "x U y", "robustness": [0.5, 0.0], "satisfied": [True, False],
                               "rho_max": 1e9}
    code, out, _ = run("X x", "--trace", str(csv_trace), "--json", "--rho-max", "5")
    assert json.loads(out) == {"formula": "X x", "robustness": 3.0, "satisfied": True, "rho_max": 5.0}
    assert out.count("\n") == 1


def test_rho_max_option(run, csv_trace):
    assert run("X X x", "--trace", str(csv_trace), "--rho-max", "2.5") == (0, "-2.5  (violated)\n", "")


def test_json_trace_and_batches(run, tmp_path):
    one = write(tmp_path, "one.json", '{"a": [-1, 2], "b": [-3, 5]}')
    assert run("!b U a", "--trace", one) == (0, "2  (satisfied)\n", "")
    batch = write(tmp_path, "batch.json", '{"a": [[-1, 2], [1, -1], [-1, -1]]}')
    assert run("F a", "--trace", batch) == (0, "2 1 -1\n", "")
    assert run("F a", "--trace", batch, "--every-step") == (0, "2 2\n1 -1\n-1 -1\n", "")
    code, out, _ = run("F a", "--trace", batch, "--json")
    assert json.loads(out)["robustness"] == [2.0, 1.0, -1.0] and json.loads(out)["satisfied"] == [True, True, False]


def test_npz_trace(run, tmp_path):
    path = tmp_path / "run.npz"
    np.savez(path, speed=np.array([1.0, 2.5, 0.5]), goal=np.array([-1.0, -1.0, 4.0]))
    # speed <= 2 until goal: witness goal2 = 4 needs speed <= 2 at 0 and 1; 2 - 2.5 = -0.5
    assert run("speed <= 2 U goal", "--trace", str(path)) == (0, "-0.5  (violated)\n", "")
    assert run("F goal", "--trace", str(path)) == (0, "4  (satisfied)\n", "")


def test_a_formula_starting_with_minus_goes_after_double_dash(run, csv_trace):
    assert run("--trace", str(csv_trace), "--", "-x <= 3") == (0, "3  (satisfied)\n", "")


def test_help_shows_an_example(run):
    code, out, _ = run("--help")
    assert code == 0 and "tlkit robustness 'F(x >= 2) & G(y <= 1)' --trace run.csv" in out


# ---------------------------------------------------------------------------------------
# Errors: exit 2, a message on stderr, nothing on stdout, never a traceback


def assert_one_line_error(result, *fragments: str, prog: str = "tlkit robustness") -> str:
    code, out, err = result
    assert code == 2 and out == ""
    assert err.startswith(f"{prog}: error: ") and err.endswith("\n")
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


def test_malformed_formula_gives_the_column_and_a_caret(run, csv_trace):
    code, out, err = run("x & (y |", "--trace", str(csv_trace))
    assert code == 2 and out == ""
    assert err.splitlines() == [
        "tlkit robustness: error: expected a formula, found the end of the formula at column 9",
        "  x & (y |",
        "          ^",
    ]


def test_malformed_formula_is_reported_before_the_trace_is_read(run, tmp_path):
    code, _, err = run("a ==", "--trace", str(tmp_path / "missing.csv"))
    assert code == 2 and "comparison '==' is not supported" in err and "column 3" in err


def test_missing_signal_is_named_with_the_available_ones(run, csv_trace):
    assert_one_line_error(run("F(x >= 2) & G(z <= 1)", "--trace", str(csv_trace)),
                          "the trace lacks signal 'z' (available: x, y)")


def test_signals_of_different_lengths(run, tmp_path):
    path = write(tmp_path, "run.json", '{"x": [1, 2, 3], "y": [1, 2]}')
    assert_one_line_error(run("x & y", "--trace", path), "signals must all have the same shape, found x (3,), y (2,)")


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("run.csv", "x\n1\nnan\n", "signal 'x' has a non-finite value (nan) at step 1"),
        ("run.csv", "x\n1\n-inf\n", "signal 'x' has a non-finite value (-inf) at step 1"),
        ("run.json", '{"x": [1, Infinity]}', "signal 'x' has a non-finite value (inf) at step 1"),
        ("run.json", '{"x": [[1, 2], [NaN, 0]]}', "(nan) at step 0 of trace 1"),
    ],
)
def test_non_finite_values(run, tmp_path, name, content, message):
    assert_one_line_error(run("F x", "--trace", write(tmp_path, name, content)), message)


def test_non_finite_values_in_npz(run, tmp_path):
    path = tmp_path / "run.npz"
    np.savez(path, x=np.array([0.0, np.nan]))
    assert_one_line_error(run("x", "--trace", str(path)), "non-finite value (nan) at step 1")


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("run.csv", "", "is empty: expected a header of signal names and rows of numbers"),
        ("run.csv", "x,y\n", "signal 'x' is empty: a trace needs at least one time step"),
        ("run.json", '{"x": []}', "signal 'x' is empty"),
        ("run.json", "{}", "the trace lacks signal 'x' (available: none)"),
    ],
)
def test_empty_traces(run, tmp_path, name, content, message):
    assert_one_line_error(run("F x", "--trace", write(tmp_path, name, content)), message)


def test_missing_and_unreadable_files(run, tmp_path):
    missing = str(tmp_path / "nowhere.csv")
    assert_one_line_error(run("x", "--trace", missing), "No such file or directory", missing)
    folder = tmp_path / "folder.json"
    folder.mkdir()
    assert_one_line_error(run("x", "--trace", str(folder)), "Is a directory", str(folder))
    latin = write(tmp_path, "latin.csv", "x\n1\n".encode("utf-16"))
    assert_one_line_error(run("x", "--trace", latin), "is not a UTF-8 text file")


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("run.txt", "x\n1\n", "must end in .csv, .json or .npz, found '.txt'"),
        ("run.csv", "x,y\n1,abc\n", "line 2: 'abc' is not a number"),
        ("run.csv", "x,y\n1,2,3\n", "line 2 has 3 values, expected 2"),
        ("run.json", "{'x': [1]}", "run.json': not JSON: Expecting property name enclosed in double quotes"),
        ("run.json", '{"x": ["one"]}', "signal 'x' in"),
        ("run.npz", b"PK\x03\x04 broken", "is not a readable NPZ file"),
        ("run.npz", b"", "is not a readable NPZ file"),
    ],
)
def test_malformed_trace_files(run, tmp_path, name, content, message):
    assert_one_line_error(run("x", "--trace", write(tmp_path, name, content)), message)


@pytest.mark.parametrize("value", ["0", "-1", "inf", "nan"])
def test_bad_rho_max(run, csv_trace, value):
    assert_one_line_error(run("x", "--trace", str(csv_trace), "--rho-max", value), f"argument --rho-max: expected a finite number > 0, found {value!r}")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("x",), "the following arguments are required: --trace"),
        (("--trace", "run.csv"), "the following arguments are required: FORMULA"),
        (("x", "--trace", "run.csv", "--rho-max", "big"), "argument --rho-max: expected a finite number, found 'big'"),
    ],
)
def test_usage_errors(run, argv, message):
    assert_one_line_error(run(*argv), message)


def test_unknown_option_is_a_usage_error_of_the_subcommand(run):
    assert_one_line_error(run("x", "--trace", "run.csv", "--bogus"), "unrecognized arguments: --bogus")


@pytest.mark.parametrize(
    ("formula", "found"),
    [("F(1e308*x + 1e308*x >= 0)", "its left side is inf"), ("G(1e308*x - 1e308*y >= 0)", "its left side is nan")],
)
def test_overflowing_predicates_are_one_error_never_non_json(run, tmp_path, formula, found):
    trace = write(tmp_path, "big.csv", "x,y\n2,2\n")
    for extra in ((), ("--json",), ("--every-step", "--json")):
        err = assert_one_line_error(run(formula, "--trace", trace, *extra), found)
        assert "'1e+308*x" in err and "p0" not in err  # the predicate as written, not Spot's name for it


def test_non_numeric_npz_arrays_are_refused_without_numpy_warnings(tmp_path):
    """In a fresh interpreter with every warning an error: numpy's ComplexWarning must not leak."""
    import subprocess
    import sys

    for kind, array in (("complex", np.array([1.0 + 1.0j])), ("string", np.array(["1"]))):
        path = tmp_path / f"{kind}.npz"
        np.savez(path, x=array)
        done = subprocess.run([sys.executable, "-W", "error", "-m", "tlkit", "robustness", "x", "--trace", str(path)],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and done.stdout == ""
        assert done.stderr == f"tlkit robustness: error: signal 'x' in {str(path)!r} holds {kind} " \
                              f"({array.dtype}) values, not real numbers\n"
