"""What report.json, report.md and traces.csv say: format and version, first_accept where it means
something, the optimum within the horizon, the most probable violating path, progress off a terminal."""

from __future__ import annotations

import io
import json
import math

import gymnasium
import numpy as np
import pytest

from tlkit.cli import main
from tlkit.progress import LINE, Progress
from verify.env.blackbox import verify_env
from verify.report import format_markdown, format_table, write_report
from verify.results import REPORT_FORMAT, REPORT_VERSION

LAKE = {"goal": [15], "hole": [5, 7, 11, 12]}
TABLE = np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0])


def _traces(tmp_path, rows: str):
    path = tmp_path / "t.csv"
    path.write_text(rows)
    return str(path)


def test_report_json_has_its_format_and_version(tmp_path, capsys):
    trace = _traces(tmp_path, "x\n0\n1\n3\n")
    assert main(["verify", "--traces", trace, "--spec", "F(x >= 2)", "-o", str(tmp_path / "out"), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((tmp_path / "out" / "report.json").read_text())
    assert (printed["format"], printed["version"]) == (written["format"], written["version"]) \
        == (REPORT_FORMAT, REPORT_VERSION) == ("tlkit-verify-report", 1)


def test_first_accept_is_where_the_trace_is_accepted_for_good(tmp_path, capsys):
    """F: the step at which the accepting sink is entered; it is absent on rejected traces."""
    trace = _traces(tmp_path, "x\n0\n1\n3\n")
    assert main(["verify", "--traces", trace, "--spec", "F(x >= 2)", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_first_accept"] == 2


def test_a_g_spec_has_no_first_accept(tmp_path, capsys):
    """G: its accepting state is left by a violation, so position 0 being accepting settles nothing:
    no first_accept on any trace (not 0), and no mean of it."""
    trace = _traces(tmp_path, "x\n0\n1\n3\n")
    out = tmp_path / "out"
    assert main(["verify", "--traces", trace, "--spec", "G(x <= 2)", "-o", str(out), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["mean_first_accept"] is None
    [record] = json.loads((out / "failures.json").read_text())["traces"]["t.csv"]
    assert record["accepted"] is False and record["first_accept"] is None
    assert (out / "traces.csv").read_text().splitlines()[1] == "t.csv,0,0,-1.0,3,"  # first_accept empty
    assert main(["verify", "--traces", trace, "--spec", "G(x <= 5)", "-o", str(tmp_path / "held"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_first_accept"] is None  # it was 0: "accepted at the start"
    assert (tmp_path / "held" / "traces.csv").read_text().splitlines()[1] == "t.csv,0,1,2.0,3,"


def _lake(horizon=12, **options):
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    return verify_env(env, TABLE, "F goal & G !hole", LAKE, horizon=horizon, exact=True, episodes=200, **options)


def test_the_optimum_is_said_to_be_within_the_horizon():
    report = _lake()
    assert "optimal within 12" in format_table(report).splitlines()[2]
    assert "| optimal within 12 steps |" in format_markdown(report)


def _viterbi_by_hand(P, horizon):
    """Max over H-move paths of FrozenLake under TABLE that do not reach the goal: the holes are one
    trap (the chain collapses them), goal and trap absorb. A path into the trap shows the most
    probable hole of the move into it."""
    trap, goal = "trap", 15
    best = {0: (1.0, [0])}
    for _ in range(horizon):
        nxt: dict = {}
        for state, (p, path) in best.items():
            if state in (trap, goal):
                moves, hole = {state: 1.0}, None
            else:
                moves, into = {}, {}
                for q, t, _r, _d in P[state][int(TABLE[state])]:
                    key = trap if t in LAKE["hole"] else t
                    moves[key] = moves.get(key, 0.0) + q
                    if key == trap:
                        into[t] = into.get(t, 0.0) + q
                hole = max(into, key=lambda cell: (into[cell], -cell)) if into else None
            for t, q in moves.items():
                if q > 0 and p * q > nxt.get(t, (0.0, None))[0]:
                    step = hole if t == trap and state != trap else None
                    nxt[t] = (p * q, path + [step] if step is not None else path + [t])
        best = nxt
    return max(v for k, v in best.items() if k != goal)


def test_the_most_probable_violating_path_is_the_one_found_by_hand(tmp_path):
    report = _lake(horizon=8)
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    probability, path = _viterbi_by_hand(env.unwrapped.P, 8)
    found = report.verdicts[0].violation
    assert found is not None and found.probability == pytest.approx(probability, rel=1e-12)
    cut = next((i + 1 for i, cell in enumerate(path) if cell in LAKE["hole"]), len(path))
    assert [int(c[0]) for c in found.positions] == path[:cut]
    assert (found.states[-1] == "trap") == (cut < len(path) or path[-1] in LAKE["hole"])
    assert math.prod(found.step_probabilities) == pytest.approx(found.probability, rel=1e-12)
    data = report.to_dict()
    assert data["most_probable_violation"]["probability"] == pytest.approx(probability)
    assert data["seeds"][0]["most_probable_violation"]["steps"][0] == {"step": 0, "position": [0],
                                                                       "automaton_state": "q0", "probability": 1.0}
    write_report(report, tmp_path / "out")
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Most probable violating path" in text and f"Probability {probability:.6g}" in text
    assert (tmp_path / "out" / "worst.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # its robustness, step by step


def test_no_violating_path_when_none_violates():
    report = verify_env(gymnasium.make("FrozenLake-v1", is_slippery=False), TABLE, "G !hole", LAKE, horizon=6,
                        exact=True, episodes=20)
    assert report.verdicts[0].exact_probability == 1.0 and report.verdicts[0].violation is None
    assert report.to_dict()["most_probable_violation"] is None
    assert "None: every path of the induced chain satisfies the spec within 6 steps." in format_markdown(report)


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_progress_lines_off_a_terminal(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("tlkit.progress.time.perf_counter", clock)
    stream = io.StringIO()
    with Progress(1000, "verify", stream=stream, every=5.0) as bar:
        for _ in range(10):
            clock.now += 2.0
            bar.advance(100)
    lines = stream.getvalue().splitlines()
    assert lines == ["verify: 300/1,000 (30%), 6.0 s", "verify: 600/1,000 (60%), 12.0 s", "verify: 900/1,000 (90%), 18.0 s"]
    assert all(LINE.match(line) for line in lines)


def test_no_lines_unless_asked_and_the_terminal_bar_is_unchanged(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("tlkit.progress.time.perf_counter", clock)
    quiet, bar_stream = io.StringIO(), io.StringIO()
    with Progress(10, "verify", stream=quiet) as bar:
        clock.now += 60.0
        bar.advance(10)
    with Progress(10, "verify", stream=bar_stream, enabled=True, every=5.0) as bar:
        clock.now += 60.0
        bar.advance(10)
    assert quiet.getvalue() == ""
    assert bar_stream.getvalue() == f"\rverify [{'#' * 30}] 10/10  60.0s\n"


def test_every_key_of_report_json_is_in_the_documented_schema():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "formats.md").read_text()
    schema = doc[doc.index("### `report.json`"):]
    documented = {key for row in schema.splitlines() if row.startswith("| `")
                  for key in (k.strip("`") for k in row.split("|")[1].replace(",", " ").split())}
    data = _lake().to_dict()
    data["sprt"] = data["disagreement_cause"] = None  # the keys that come with --min-probability, disagreements
    assert set(data) <= documented, set(data) - documented
    assert set(data["seeds"][0]) - {"label"} <= documented


def test_a_piped_env_run_writes_progress_lines(tmp_path, monkeypatch, capsys):
    """stderr is not a terminal under capsys: progress lines (every 5 s; here at once), the table unchanged on stdout."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    np.save(tmp_path / "lake.npy", TABLE)
    monkeypatch.setattr("tlkit.progress.EVERY", 0.0)
    argv = ["verify", "--env", "gymnasium:FrozenLake-v1", "--policy", "lake.npy", "--labels", "lake.toml",
            "--spec", "F goal & G !hole", "--episodes", "50", "--horizon", "20"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert lines and all(LINE.match(line) for line in lines) and lines[-1].startswith("verify: 50/50 (100%), ")
    assert captured.out.startswith("spec: F goal & G !hole")
