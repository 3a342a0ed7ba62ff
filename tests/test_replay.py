"""``tlkit replay``: a recorded episode of an environment's report re-run, checked, and drawn frame by frame."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from PIL import Image

from tlkit.cli import main

LAKE = "gymnasium:FrozenLake-v1"
SPEC = "F goal & G !hole"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A FrozenLake report (slippery: the traces differ) written from the command line."""
    folder = tmp_path_factory.mktemp("lake")
    (folder / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    np.save(folder / "lake.npy", np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0]))
    argv = ["verify", "--env", LAKE, "--env-arg", "is_slippery=true", "--policy", str(folder / "lake.npy"),
            "--labels", str(folder / "lake.toml"), "--spec", SPEC, "--episodes", "40", "--horizon", "25",
            "-o", str(folder / "rep")]
    assert main(argv) == 1
    return folder / "rep"


def _rows(folder):
    with (folder / "traces.csv").open() as handle:
        return list(csv.DictReader(handle))


def _kept(folder):
    return json.loads((folder / "failures.json").read_text())["traces"]["policy"]


def _replayed(capsys, *argv):
    code = main(["replay", *map(str, argv), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_a_kept_trace_replays_with_its_recorded_actions(report, capsys):
    kept = _kept(report)[0]
    out = _replayed(capsys, report, "--trace", kept["index"])
    assert (out["accepted"], out["robustness"], out["length"]) == (kept["accepted"], kept["robustness"], kept["length"])
    assert out["verdict"] == "rejected" and out["reproduces"] is True and out["seed"] == kept["seed"]
    assert [s["automaton_state"] for s in out["steps"]] == [s["automaton_state"] for s in kept["steps"]]
    moves = [s["move"]["agent"] for s in out["steps"][1:] if s["move"] is not None]
    assert moves == [s["action"][0] for s in kept["steps"] if "action" in s]


def test_a_trace_that_was_not_kept_replays_with_the_policy(report, capsys):
    kept = {record["index"] for record in _kept(report)}
    row = next(r for r in _rows(report) if int(r["trace"]) not in kept and r["accepted"] == "1")
    out = _replayed(capsys, report, "--trace", row["trace"])
    assert out["accepted"] is True and out["robustness"] == float(row["robustness"])
    assert out["length"] == int(row["length"])


def test_frames_and_gif(report, tmp_path, capsys):
    kept = _kept(report)[0]
    code = main(["replay", str(report), "--trace", str(kept["index"]), "--frames", str(tmp_path / "frames"),
                 "--gif", str(tmp_path / "trace.gif")])
    out = capsys.readouterr().out
    assert code == 0 and "reproduces the report" in out
    frames = sorted((tmp_path / "frames").iterdir())
    assert [p.name for p in frames] == [f"step-{t:03d}.png" for t in range(kept["length"])]
    with Image.open(frames[0]) as first:
        assert first.format == "PNG" and first.size[0] > first.size[1] > 200
    with Image.open(tmp_path / "trace.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == kept["length"]


def _copy(report, tmp_path):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(report, target)
    return target


def _refused(capsys, argv, *needles):
    code = main(["replay", *map(str, argv)])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("tlkit replay: error: "), captured.err
    assert captured.out == "" and "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_a_tampered_robustness_does_not_reproduce(report, tmp_path, capsys):
    copy = _copy(report, tmp_path)
    kept = _kept(copy)[0]
    rows = (copy / "traces.csv").read_text().splitlines()
    index = 1 + kept["index"]
    fields = rows[index].split(",")
    fields[3] = "-0.5"
    rows[index] = ",".join(fields)
    (copy / "traces.csv").write_text("\n".join(rows) + "\n")
    line = _refused(capsys, [copy, "--trace", kept["index"], "--frames", tmp_path / "frames"],
                    f"trace {kept['index']} does not reproduce", "recorded robustness -0.5, replayed -1.0")
    assert line and not (tmp_path / "frames").exists()  # nothing written


def test_tampered_actions_do_not_reproduce(report, tmp_path, capsys):
    copy = _copy(report, tmp_path)
    data = json.loads((copy / "failures.json").read_text())
    record = data["traces"]["policy"][0]
    for step in record["steps"]:
        if "action" in step:
            step["action"] = [3]  # up, always: the agent never leaves the start row's first cells
    (copy / "failures.json").write_text(json.dumps(data))
    _refused(capsys, [copy, "--trace", record["index"]], f"trace {record['index']} does not reproduce")


def test_a_changed_environment_does_not_reproduce(report, tmp_path, capsys):
    copy = _copy(report, tmp_path)
    data = json.loads((copy / "report.json").read_text())
    data["settings"]["env_args"]["is_slippery"] = False
    (copy / "report.json").write_text(json.dumps(data))
    _refused(capsys, [copy, "--trace", _kept(copy)[0]["index"]], "does not reproduce")


def test_bad_input_is_one_line(report, tmp_path, capsys):
    _refused(capsys, [tmp_path / "nowhere", "--trace", 0], "no report.json")
    _refused(capsys, [report, "--trace", 40], "no trace 40", "0 to 39")
    (tmp_path / "occupied").mkdir()
    (tmp_path / "occupied" / "x").write_text("x")
    _refused(capsys, [report, "--trace", 0, "--frames", tmp_path / "occupied"], "--frames", "already exists")
    _refused(capsys, [report, "--trace", 0, "--gif", tmp_path / "a.png"], "--gif writes a .gif file")
    copy = _copy(report, tmp_path)
    data = json.loads((copy / "report.json").read_text())
    kept = {record["index"] for record in _kept(copy)}
    unkept = next(int(r["trace"]) for r in _rows(copy) if int(r["trace"]) not in kept)
    del data["settings"]["policy"]
    (copy / "report.json").write_text(json.dumps(data))
    _refused(capsys, [copy, "--trace", unkept], f"trace {unkept}'s actions are not in failures.json", "--policy")
    data.pop("format")
    (copy / "report.json").write_text(json.dumps(data))
    _refused(capsys, [copy, "--trace", 0], "format 'tlkit-verify-report' expected, found None")
    (copy / "report.json").write_text('{"format": "tlkit-verify-report", "format": "x"}')
    _refused(capsys, [copy, "--trace", 0], "report.json", 'the key "format" is given twice')
    (copy / "report.json").write_text("[" * 100_000 + "]" * 100_000)
    _refused(capsys, [copy, "--trace", 0], "report.json", "nested 100,000 levels deep")


def test_a_run_report_is_refused(tmp_path, capsys):
    trace = tmp_path / "t.csv"
    trace.write_text("x\n0\n1\n")
    main(["verify", "--traces", str(trace), "--spec", "F(x >= 2)", "-o", str(tmp_path / "out")])
    capsys.readouterr()
    _refused(capsys, [tmp_path / "out", "--trace", 0], "is not of an environment", "tlkit verify --env")
