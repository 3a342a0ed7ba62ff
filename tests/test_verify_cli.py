"""``tlkit verify`` through ``tlkit.cli.main``: exit codes 0/1/2, one-line errors, outputs."""

import json

import numpy as np
import pytest

from tlkit.cli import main

SPEC = "F(x >= 2) & G(y <= 1)"


def _csv(path, rows):
    path.write_text("x,y\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return str(path)


@pytest.fixture
def good(tmp_path):
    return _csv(tmp_path / "good.csv", [(0, 0.5), (1, 0.2), (3, 0.1)])


@pytest.fixture
def bad(tmp_path):
    return _csv(tmp_path / "bad.csv", [(0, 0.5), (1, 2.2), (3, 0.1)])


def _error_line(capsys, argv):
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse: an option's type refused its value
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("tlkit verify: error: "), err
    return lines[0]


def test_trace_that_satisfies_exits_0(capsys, good):
    assert main(["verify", "--traces", good, "--spec", SPEC]) == 0
    out = capsys.readouterr().out
    assert "HOLDS" in out and "good.csv" in out


def test_trace_that_fails_exits_1(capsys, bad):
    assert main(["verify", "--traces", bad, "--spec", SPEC]) == 1
    assert "DOES NOT HOLD" in capsys.readouterr().out


def test_json_has_the_promised_keys(capsys, good):
    assert main(["verify", "--traces", good, "--spec", SPEC, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("episodes", "satisfied", "probability", "ci", "confidence", "disagreements",
                "mean_robustness", "min_robustness", "horizon"):
        assert key in data
    assert data["episodes"] == 1 and data["satisfied"] == 1 and data["ci"][1] == 1.0
    assert data["mean_robustness"] == pytest.approx(0.5) and data["horizon"] == 2


def test_batch_with_min_probability(tmp_path, capsys):
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 4, (3000, 6))
    y = rng.uniform(0, 0.9, (3000, 6))
    y[rng.choice(3000, 150, replace=False), 3] = 5.0  # 5% of the traces, in random order, break G(y <= 1)
    x[:, 5] = 3.0  # everyone reaches x >= 2
    path = tmp_path / "batch.npz"
    np.savez(path, x=x, y=y)
    assert main(["verify", "--traces", str(path), "--spec", SPEC, "--min-probability", "0.9", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["satisfied"] == 2850 and data["seeds"][0]["sprt"]["decision"] == "holds"
    assert main(["verify", "--traces", str(path), "--spec", SPEC, "--min-probability", "0.99", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["seeds"][0]["sprt"]["decision"] == "fails"


def test_output_folder(tmp_path, bad, capsys):
    out = tmp_path / "report"
    assert main(["verify", "--traces", bad, "--spec", SPEC, "-o", str(out)]) == 1
    failures = json.loads((out / "failures.json").read_text())
    (trace,) = failures["traces"]["bad.csv"]
    assert [s["automaton_state"] for s in trace["steps"]] == ["q0", "trap", "trap"]
    assert trace["steps"][1]["robustness"]["p1"] == pytest.approx(-1.2)
    assert "Worst trace" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text())["holds"] is False


def test_spec_from_an_fsa_file(tmp_path, good, capsys):
    import automata

    path = tmp_path / "fsa.json"
    path.write_text(automata.translate(SPEC).to_json())
    assert main(["verify", "--traces", good, "--spec", str(path)]) == 0


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["verify"], "nothing to verify"),
        (["verify", "run", "--traces", "t.csv", "--spec", "F a"], "not both"),
        (["verify", "--traces", "t.csv"], "needs --spec"),
        (["verify", "run", "--spec", "F a"], "--spec goes with --traces"),
        (["verify", "--traces", "t.csv", "--spec", "F a", "--exact"], "need a policy"),
    ],
)
def test_usage_errors(capsys, argv, needle):
    assert needle in _error_line(capsys, argv)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--episodes", "0", "argument --episodes: expected a positive integer, found '0'"),
        ("--episodes", "-5", "argument --episodes: expected a positive integer, found '-5'"),
        ("--episodes", "1e6", "argument --episodes: expected a positive integer, found '1e6'"),
        ("--epsilon", "0", "argument --epsilon: expected a probability strictly between 0 and 1, found '0'"),
        ("--epsilon", "1", "argument --epsilon: expected a probability strictly between 0 and 1, found '1'"),
        ("--epsilon", "nan", "argument --epsilon: expected a probability strictly between 0 and 1, found 'nan'"),
        ("--confidence", "0", "argument --confidence: expected a probability strictly between 0 and 1, found '0'"),
        ("--confidence", "1.5", "argument --confidence: expected a probability strictly between 0 and 1, found '1.5'"),
        ("--confidence", "inf", "argument --confidence: expected a probability strictly between 0 and 1, found 'inf'"),
        ("--min-probability", "1", "argument --min-probability: expected a probability strictly between 0 and 1, found '1'"),
        ("--min-probability", "-0.2", "argument --min-probability: expected a probability strictly between 0 and 1, found '-0.2'"),
        ("--min-probability", "nan", "argument --min-probability: expected a probability strictly between 0 and 1, found 'nan'"),
        ("--alpha", "0", "argument --alpha: expected a probability strictly between 0 and 1, found '0'"),
        ("--beta", "1.2", "argument --beta: expected a probability strictly between 0 and 1, found '1.2'"),
        ("--alpha", "0.995", "--alpha + --beta must be below 1, found 0.995 + 0.01"),
        ("--min-probability", "0.995", "--min-probability ± --indifference must stay within [0, 1] (the SPRT tests "
         "P + d against P - d), found 0.995 ± 0.01; use --indifference 0.005 or less"),
        ("--min-probability", "0.004", "--min-probability ± --indifference must stay within [0, 1] (the SPRT tests "
         "P + d against P - d), found 0.004 ± 0.01; use --indifference 0.004 or less"),
        ("--indifference", "0", "argument --indifference: expected a half-width strictly between 0 and 0.5, found '0'"),
        ("--indifference", "0.5", "argument --indifference: expected a half-width strictly between 0 and 0.5, found '0.5'"),
        ("--indifference", "nan", "argument --indifference: expected a half-width strictly between 0 and 0.5, found 'nan'"),
        ("--max-episodes", "0", "argument --max-episodes: expected a positive integer, found '0'"),
        ("--horizon", "0", "argument --horizon: expected a positive integer, found '0'"),
        ("--seed", "-1", "argument --seed: expected a non-negative integer, found '-1'"),
    ],
)
def test_bad_numbers(capsys, good, tmp_path, option, value, message):
    # checked before anything is loaded; --horizon belongs to a policy, so that one gets a run path
    target = [str(tmp_path / "run")] if option == "--horizon" else ["--traces", good, "--spec", SPEC]
    assert _error_line(capsys, ["verify", *target, option, value]) == f"tlkit verify: error: {message}"


def test_max_episodes_below_the_default_episodes(capsys, good):
    line = _error_line(capsys, ["verify", "--traces", good, "--spec", SPEC, "--max-episodes", "100"])
    assert line.endswith("--max-episodes must be at least the episodes (18,445), found 100")


def test_an_internal_value_error_is_not_disguised(monkeypatch, good):
    # a bug (here: a ValueError from deep inside) must surface as itself, not as a user error
    from verify.commands import _verify

    def broken(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(_verify, "verify_traces", broken)
    with pytest.raises(ValueError, match="boom"):
        main(["verify", "--traces", good, "--spec", SPEC])


def test_missing_trace_file(capsys, tmp_path):
    assert "nope.csv" in _error_line(capsys, ["verify", "--traces", str(tmp_path / "nope.csv"), "--spec", SPEC])


def test_trace_lacking_a_signal(capsys, good):
    assert "lacks signal 'z'" in _error_line(capsys, ["verify", "--traces", good, "--spec", "F(z >= 2)"])


def test_trace_with_nan(capsys, tmp_path):
    path = _csv(tmp_path / "nan.csv", [(0, 0.5), ("nan", 0.2)])
    assert "non-finite" in _error_line(capsys, ["verify", "--traces", path, "--spec", SPEC])


def test_malformed_formula(capsys, good):
    # a parse error is one message line followed by the formula and a caret under the column
    assert main(["verify", "--traces", good, "--spec", "F (x >="]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("tlkit verify: error: ") and "column 8" in lines[0]
    assert lines[1].strip() == "F (x >=" and lines[2].strip() == "^" and len(lines) == 3


def test_missing_fsa_file(capsys, good, tmp_path):
    assert "FSA file not found" in _error_line(capsys, ["verify", "--traces", good, "--spec", str(tmp_path / "x.json")])


def test_broken_fsa_file(capsys, good, tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"format": "tlkit-fsa", "version": 1}')
    _error_line(capsys, ["verify", "--traces", good, "--spec", str(path)])


def test_missing_run_directory(capsys, tmp_path):
    assert "no run directory" in _error_line(capsys, ["verify", str(tmp_path / "missing")])


def test_disagreement_exits_1_and_is_loud(monkeypatch, capsys, good):
    """A wrong automaton (accepts nothing) against correct robustness: every satisfied trace disagrees."""
    import automata
    from verify.commands import _verify

    real = automata.translate(SPEC)
    wrong = automata.translate("F(x >= 2) & G(y <= 1) & F(x >= 1000)")  # same propositions plus one never true

    class Wrong:
        proposition_names = real.proposition_names
        propositions = real.propositions
        n_states, initial, trap = real.n_states, real.initial, real.trap
        accepting = frozenset()
        states = real.states

        def transition_table(self):
            return real.transition_table()

    assert wrong.n_states > 0
    monkeypatch.setattr(_verify, "_load_spec", lambda text: (real_formula, Wrong()))
    from tlkit import parse

    real_formula = parse(SPEC)
    assert main(["verify", "--traces", good, "--spec", SPEC, "--json"]) == 1
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["disagreements"] == 1 and data["holds"] is False and "disagree" in data["reason"]
    assert "DISAGREEMENT" in captured.err
