"""`tlkit demo -o DIR`: built aside and moved into place; refused over a non-empty DIR; Ctrl-C leaves nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tlkit.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _siblings(folder: Path) -> list[str]:
    """Staged or set-aside copies of ``folder`` left beside it."""
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


def test_a_non_empty_output_folder_is_refused_before_any_step(tmp_path, capsys):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["demo", "-o", str(out), "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"tlkit demo: error: {out} already exists (a non-empty folder); choose another "
                                "output or pass --force to replace it whole"]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"] and (out / "notes.txt").read_text() == "mine"
    assert _siblings(out) == []


def test_an_output_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "demo"
    out.write_text("a file")
    assert main(["demo", "-o", str(out)]) == 2
    assert "already exists (a non-empty file)" in capsys.readouterr().err
    assert out.read_text() == "a file"


def test_a_failing_step_leaves_nothing_and_quotes_its_message(tmp_path, capsys):
    out = tmp_path / "demo"
    # 100,000 seeds of the centralized table exceed the memory budget: tlkit train refuses (exit 2).
    assert main(["demo", "-o", str(out), "--seeds", "100000", "--verify-episodes", "10"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("tlkit demo: error: step 'tlkit train paper --algo centralized --seeds 100000 "
                              "-o runs/centralized' failed with exit code 2: tlkit train: error: ")
    assert err[-2].startswith("[3/") and err[-2].endswith(" s")  # the step's progress line, ended first
    assert not out.exists() and _siblings(out) == []


def _interrupt(out: Path, wait_for: str, *extra: str) -> subprocess.CompletedProcess[str]:
    """Run the demo in a child process and send it SIGINT once its staged folder holds ``wait_for``."""
    command = [sys.executable, "-m", "tlkit", "demo", "-o", str(out), "--seeds", "1", "--episodes", "200000",
               "--verify-episodes", "10", *extra]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(command, cwd=out.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.monotonic() + 120
    while not list(out.parent.glob(f".{out.name}.*.partial/{wait_for}")):
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "the demo never reached the step"
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=120)
    return subprocess.CompletedProcess(command, child.returncode, stdout, stderr)


@pytest.mark.parametrize("wait_for", ["logs/train-centralized.log"])
def test_ctrl_c_leaves_nothing_and_says_interrupted(tmp_path, wait_for):
    out = tmp_path / "demo"
    done = _interrupt(out, wait_for)
    assert done.returncode == 130, done.stderr
    lines = done.stderr.splitlines()
    assert lines[-1] == "tlkit demo: interrupted"
    assert "failed with exit code" not in done.stderr and "Traceback" not in done.stderr
    assert lines[-2].endswith(" ...")  # the interrupted step's progress line, ended before the message
    assert done.stdout == ""
    assert not out.exists() and _siblings(out) == []


def test_ctrl_c_with_force_leaves_the_old_folder_untouched(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "report.md").write_text("the old report")
    done = _interrupt(out, "logs/train-centralized.log", "--force")
    assert done.returncode == 130 and done.stderr.splitlines()[-1] == "tlkit demo: interrupted"
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]
    assert (out / "report.md").read_text() == "the old report"
    assert _siblings(out) == []
