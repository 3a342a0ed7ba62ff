"""``tlkit verify -o DIR`` and ``--export-prism DIR``: folders that appear whole, never mixed with stale files.

An occupied folder is refused before any work (exit 2, one line) unless ``--force``, which replaces
it whole; an interruption at any moment (a real ``KeyboardInterrupt`` raised from inside a writer)
leaves the complete folder, the old one untouched, or nothing. Every JSON output is strict JSON,
also when a robustness is infinite.
"""

import json

import numpy as np
import pytest

import automata
import verify.commands._verify as command
import verify.export
import verify.report
from tests.grid_policies import RIGHT, Constant, grid_model
from tlkit import parse
from tlkit.cli import main
from verify.report import write_report
from verify.results import dumps
from verify.verifier import Settings, make_report, verify_policy

SPEC = "F(x >= 2) & G(y <= 1)"


def _strict(text: str):
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity`` (Python's parser accepts them)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def bad(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("x,y\n0,0.5\n1,2.2\n3,0.1\n")
    return str(path)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "2", "--episodes", "200", "-o", str(folder)]) == 0
    return folder


def _one_error_line(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("tlkit verify: error: ") and "Traceback" not in err, err
    return lines[0]


def _old_report(folder):
    folder.mkdir()
    (folder / "worst.png").write_bytes(b"stale figure")
    (folder / "report.json").write_text('{"old": true}')
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _listing(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_an_occupied_report_folder_is_refused_before_any_work(tmp_path, bad, capsys, monkeypatch):
    out = tmp_path / "report"
    before = _old_report(out)
    ran = []
    monkeypatch.setattr(command, "verify_traces", lambda *a, **k: ran.append(1))
    line = _one_error_line(capsys, ["verify", "--traces", bad, "--spec", SPEC, "-o", str(out)])
    assert "already exists" in line and "--force" in line and str(out) in line
    assert ran == [] and _listing(out) == before


def test_an_existing_file_as_the_folder_is_refused(tmp_path, bad, capsys):
    out = tmp_path / "report"
    out.write_text("a file")
    assert "non-empty file" in _one_error_line(capsys, ["verify", "--traces", bad, "--spec", SPEC, "-o", str(out)])
    assert out.read_text() == "a file"


def test_an_empty_folder_is_used(tmp_path, bad, capsys):
    out = tmp_path / "report"
    out.mkdir()
    assert main(["verify", "--traces", bad, "--spec", SPEC, "-o", str(out)]) == 1
    assert {"report.md", "report.json", "failures.json", "traces.csv"} <= {p.name for p in out.iterdir()}


def test_force_replaces_the_folder_whole(tmp_path, bad, capsys):
    out = tmp_path / "report"
    _old_report(out)
    assert main(["verify", "--traces", bad, "--spec", SPEC, "-o", str(out), "--force"]) == 1
    # a trace file's report has no figure: the stale worst.png must be gone, not left beside the new files
    assert sorted(p.name for p in out.iterdir()) == ["failures.json", "report.json", "report.md", "traces.csv"]
    assert _strict((out / "report.json").read_text())["episodes"] == 1
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging folder left behind


def test_interrupted_report_leaves_nothing(tmp_path, bad, capsys, monkeypatch):
    out = tmp_path / "report"

    def interrupted(*args, **kwargs):  # the last file written: the others are already in the staged folder
        raise KeyboardInterrupt

    monkeypatch.setattr(verify.report, "format_markdown", interrupted)
    assert main(["verify", "--traces", bad, "--spec", SPEC, "-o", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == [tmp_path / "bad.csv"]


def test_interrupted_forced_report_leaves_the_old_one_untouched(tmp_path, bad, capsys, monkeypatch):
    out = tmp_path / "report"
    before = _old_report(out)
    monkeypatch.setattr(verify.report, "traces_csv", lambda report: (_ for _ in ()).throw(KeyboardInterrupt()))
    assert main(["verify", "--traces", bad, "--spec", SPEC, "-o", str(out), "--force"]) == 130
    assert _listing(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "report"]


def test_same_folder_twice_is_refused(run, tmp_path, capsys):
    both = str(tmp_path / "out")
    line = _one_error_line(capsys, ["verify", str(run), "--episodes", "10", "-o", both, "--export-prism", both])
    assert "different folders" in line and not (tmp_path / "out").exists()


def test_occupied_export_folder_is_refused_and_nothing_is_written(run, tmp_path, capsys):
    exported, report = tmp_path / "prism", tmp_path / "report"
    exported.mkdir()
    (exported / "product.tra").write_text("old")
    line = _one_error_line(capsys, ["verify", str(run), "--episodes", "10", "--export-prism", str(exported),
                                    "-o", str(report)])
    assert "--export-prism" in line and "--force" in line
    assert _listing(exported) == {"product.tra": b"old"} and not report.exists()


def test_export_per_seed_in_one_folder_and_force(run, tmp_path, capsys):
    exported = tmp_path / "prism"
    exported.mkdir()
    (exported / "seed-7").mkdir()  # a stale seed folder of an earlier export
    argv = ["verify", str(run), "--episodes", "10", "--export-prism", str(exported), "--force"]
    assert main(argv) in (0, 1)
    assert sorted(p.name for p in exported.iterdir()) == ["seed-0", "seed-1"]
    for seed in ("seed-0", "seed-1"):
        assert sorted(p.name for p in (exported / seed).iterdir()) == [
            "product.drn", "product.lab", "product.props", "product.sta", "product.tra"]


def test_interrupted_export_of_the_second_seed_leaves_nothing(run, tmp_path, capsys, monkeypatch):
    exported = tmp_path / "prism"
    real, calls = verify.export.export_drn, []

    def second_interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # seed-0 is complete, seed-1 half-written
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(verify.export, "export_drn", second_interrupted)
    assert main(["verify", str(run), "--episodes", "10", "--export-prism", str(exported)]) == 130
    assert calls == [1, 1] and not exported.exists() and list(tmp_path.iterdir()) == []


def test_interrupted_subprocess_leaves_a_complete_folder_or_nothing(run, tmp_path):
    # a real Ctrl-C (SIGINT) to a running `tlkit verify`, at whatever moment it lands
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "report"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    process = subprocess.Popen([sys.executable, "-m", "tlkit", "verify", str(run), "--scenario", "paper-slip",
                                "--episodes", "200000", "-o", str(out)], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    # 130: tlkit's handler; -SIGINT: the signal came while Python was still importing, before main() ran
    assert process.returncode in (0, 1, 130, -signal.SIGINT), err
    if out.exists():
        assert {"report.md", "report.json", "failures.json", "traces.csv"} <= {p.name for p in out.iterdir()}
        _strict((out / "report.json").read_text())
    assert [p.name for p in tmp_path.iterdir() if p.name != "report"] == []


def _infinite_report():
    # no agent can make b true: its robustness is -inf everywhere, so `G !b` is +inf and `F b` is -inf
    out = []
    for text in ("G !b", "F b"):
        model = grid_model(3, 1, [0], {"a": (2,), "b": (1,)}, {"a": (0,), "b": ()}, horizon=3,
                           fsa=automata.translate(text), spec=parse(text))
        verdict = verify_policy(model, Constant(RIGHT), np.random.default_rng(0), Settings(episodes=20, exact=True))
        out.append((model, make_report(text, "test", (verdict,), Settings(episodes=20), {"slip": float("nan")})))
    return out


def test_infinite_robustness_gives_strict_json(tmp_path):
    # the spec's robustness saturates at +-rho_max (1e9, the robustness of `true`), with the right sign;
    # the proposition's own -inf and a NaN setting are null in strict JSON
    for index, ((model, report), sign) in enumerate(zip(_infinite_report(), (1, -1), strict=True)):
        assert report.aggregate.mean_robustness == sign * 1e9 and report.aggregate.disagreements == 0
        data = _strict(dumps(report.to_dict()))
        assert data["mean_robustness"] == sign * 1e9 and data["settings"]["slip"] is None
        folder = tmp_path / f"report-{index}"
        write_report(report, folder, model)
        assert _strict((folder / "report.json").read_text())["min_robustness"] == sign * 1e9
        failures = _strict((folder / "failures.json").read_text())["traces"]["policy"]
        assert len(failures) == (0 if sign > 0 else 20)
        assert all(step["robustness"]["b"] is None for trace in failures for step in trace["steps"])


def test_dumps_refuses_what_it_cannot_make_finite():
    assert _strict(dumps({"a": [np.float64("inf"), np.int64(3), np.bool_(True)], "b": float("nan")})) == {
        "a": [None, 3, True], "b": None}
    with pytest.raises(TypeError):
        dumps({"a": object()})


def test_cli_json_is_strict(run, capsys):
    assert main(["verify", str(run), "--episodes", "50", "--exact", "--json"]) in (0, 1)
    data = _strict(capsys.readouterr().out)
    assert data["episodes"] == 100
