"""Bad output paths and stops from outside: one line naming the user's path, exit 2 (143 on SIGTERM),
nothing written, nothing lost, no hidden staging name in any message."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import tlkit.cli
from tests.test_train_output import FILES, SMALL, _signal_when
from tlkit import interrupts
from tlkit.cli import COMMANDS, EXIT_TERMINATED, build_parser, main
from tlkit.commands.arguments import output_path
from tlkit.errors import OutputExistsError
from tlkit.files import atomic_write, staged_directory
from tlkit.interrupts import Terminated, deferred_interrupt, terminate_as_interrupt

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
EMPTY = "expected a path, found '' (an empty value: is a shell variable unset?)"


def _tlkit(*args: str, cwd: Path, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tlkit", *args], cwd=cwd, env=ENV, capture_output=True, text=True,
                          timeout=300, **kwargs)


def _one_line(err: str) -> str:
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


# -o '' (an unset shell variable)

EMPTY_OUTPUTS = [
    ["compile", "F a", "-o", ""],
    ["render", "fsa.json", "-o", ""],
    ["train", "paper", "-o", ""],
    ["sweep", "study.toml", "-o", ""],
    ["verify", "--traces", "t.csv", "--spec", "F a", "-o", ""],
    ["verify", "--traces", "t.csv", "--spec", "F a", "--export-prism", ""],
    ["demo", "-o", ""],
]


@pytest.mark.parametrize("argv", EMPTY_OUTPUTS, ids=lambda argv: f"{argv[0]}-{argv[-2]}")
def test_an_empty_output_path_is_refused_before_any_work(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as leaving:
        main(argv)
    assert leaving.value.code == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"tlkit {argv[0]}: error: argument ") and line.endswith(EMPTY)
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


def test_every_output_option_of_every_command_takes_the_checked_type():
    seen = []
    for command in COMMANDS:
        parser = build_parser(command)
        child = next(a for a in parser._actions if a.dest == "command").choices[command]
        for action in child._actions:
            if {"-o", "--export-prism"} & set(action.option_strings):
                assert action.type is output_path, (command, action.option_strings)
                seen.append(command)
    assert sorted(set(seen)) == sorted({argv[0] for argv in EMPTY_OUTPUTS})


def test_compile_with_an_empty_output_writes_nothing_into_the_current_folder(tmp_path):
    done = _tlkit("compile", "F a", "-o", "", "--format", "json", cwd=tmp_path)
    assert done.returncode == 2 and _one_line(done.stderr).endswith(EMPTY)
    assert list(tmp_path.iterdir()) == [] and done.stdout == ""


# train -o FILE --force

def test_force_never_replaces_a_file_with_a_folder(tmp_path):
    target = tmp_path / "notes"
    target.write_text("mine")
    ran = []
    with pytest.raises(OutputExistsError, match=r"notes already exists \(a non-empty file\).*"
                                                r"--force replaces a folder, never a file"):
        with staged_directory(target, force=True):
            ran.append(True)
    assert ran == [] and target.read_text() == "mine" and [p.name for p in tmp_path.iterdir()] == ["notes"]


def test_train_force_onto_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "results.txt"
    target.write_text("mine")
    assert main([*SMALL, "--force", "-o", str(target)]) == 2
    assert "--force replaces a folder, never a file" in _one_line(capsys.readouterr().err)
    assert target.read_text() == "mine" and [p.name for p in tmp_path.iterdir()] == ["results.txt"]


# two writers of one output at once

def test_a_folder_another_process_put_in_place_meanwhile_is_never_replaced(tmp_path):
    target = tmp_path / "run"
    with pytest.raises(OutputExistsError, match="appeared while this output was being made"):
        with staged_directory(target) as stage:
            (stage / "mine.txt").write_text("mine")
            target.mkdir()  # the other process finished first
            (target / "theirs.txt").write_text("theirs")
    assert [p.name for p in target.iterdir()] == ["theirs.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging folder left


def test_two_trainings_of_one_run_folder_started_together_one_wins_the_other_fails(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "tlkit", *SMALL, "-o", str(out)]
    both = [subprocess.Popen(argv, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    results = sorted((p.wait(timeout=300), p.communicate()[1]) for p in both)
    (won, _), (lost, err) = results
    assert (won, lost) == (0, 2), results
    assert str(out) in _one_line(err) and ("appeared while" in err or "already exists" in err)
    assert {p.name for p in out.iterdir()} == FILES
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


# messages name the user's path

def test_a_missing_folder_is_named_by_the_users_path_not_the_temporary_file(tmp_path):
    target = tmp_path / "nope" / "fig.svg"
    with pytest.raises(FileNotFoundError) as caught:
        atomic_write(target, "x")
    assert caught.value.filename == str(target)


def test_render_into_a_missing_folder_names_it(tmp_path, capsys):
    main(["compile", "F a", "-o", str(tmp_path), "--format", "json"])
    capsys.readouterr()
    assert main(["render", str(tmp_path / "fsa.json"), "-o", str(tmp_path / "nope" / "fig.svg")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line == f"tlkit render: error: No such file or directory: {tmp_path / 'nope' / 'fig.svg'}"


def test_a_relative_path_into_a_missing_folder_is_named_as_the_user_gave_it(tmp_path, monkeypatch, capsys):
    # mkstemp names its file by an absolute path: the user's relative one must still replace it
    main(["compile", "F a", "-o", str(tmp_path), "--format", "json"])
    capsys.readouterr()
    monkeypatch.chdir(tmp_path)
    assert main(["render", "fsa.json", "-o", os.path.join("nope", "fig.svg")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line == f"tlkit render: error: No such file or directory: {os.path.join('nope', 'fig.svg')}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fsa.json"]


def test_an_unwritable_parent_is_named_by_the_users_path(tmp_path, monkeypatch):
    def refused(*, dir, prefix, suffix):  # what mkdtemp raises in a read-only folder (root is never refused)
        raise PermissionError(errno.EACCES, "Permission denied", os.path.join(dir, f"{prefix}dlehp1f8{suffix}"))

    monkeypatch.setattr(tempfile, "mkdtemp", refused)
    with pytest.raises(PermissionError) as caught:
        with staged_directory(tmp_path / "ro" / "run"):
            pass
    assert caught.value.filename == str(tmp_path / "ro" / "run")


def test_a_failure_inside_the_staged_folder_names_the_users_path(tmp_path):
    target = tmp_path / "run"
    with pytest.raises(FileNotFoundError) as caught:
        with staged_directory(target) as stage:
            (stage / "sub" / "a.txt").write_text("a")
    assert caught.value.filename == str(target / "sub" / "a.txt")
    assert list(tmp_path.iterdir()) == []


# output that cannot be written

def test_help_into_a_full_device_fails_with_one_line(tmp_path):
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "tlkit", "--help"], stdout=full, stderr=subprocess.PIPE,
                              text=True, env=ENV, cwd=tmp_path, timeout=60)
    assert done.returncode == 2
    assert _one_line(done.stderr) == "tlkit: error: cannot write the output: No space left on device"


def test_help_that_cannot_be_written_is_an_error_in_process(monkeypatch, capsys):
    class Full:
        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Full())
    assert main(["compile", "--help"]) == 2
    assert _one_line(capsys.readouterr().err) == \
        "tlkit compile: error: cannot write the output: No space left on device"


# SIGTERM, handled as Ctrl-C

@pytest.mark.parametrize(("marker", "episodes"), [("", "3000"), ("policy.npz", "40")])
def test_sigterm_leaves_the_whole_directory_or_nothing_and_exits_143(tmp_path, marker, episodes):
    out, code, err, sent = _signal_when(tmp_path, marker, [episodes], signum=signal.SIGTERM)
    assert "Traceback" not in err
    assert code == (EXIT_TERMINATED if sent else 0), err
    assert [p.name for p in tmp_path.iterdir() if p.name != "run"] == []  # no .run.XXXX.partial left behind
    if out.exists():
        assert {p.name for p in out.iterdir()} == FILES
        if marker == "":  # stopped as training began: the run is written with what was learned
            assert json.loads((out / "summary.json").read_text())["interrupted"] == sent
    else:
        assert err.strip() == f"tlkit train: terminated before {out} was complete; nothing was written"


def test_sigterm_is_held_back_like_ctrl_c_where_it_would_be_dropped():
    previous = signal.getsignal(signal.SIGTERM)
    terminate_as_interrupt()
    try:
        with pytest.raises(Terminated):
            with deferred_interrupt():
                os.kill(os.getpid(), signal.SIGTERM)
                reached = True
        assert reached and interrupts.terminated() and isinstance(Terminated(), KeyboardInterrupt)
    finally:
        signal.signal(signal.SIGTERM, previous)
        interrupts._terminated.clear()
        interrupts._owner.clear()


def test_a_forked_worker_still_ends_on_sigterm():
    previous = signal.getsignal(signal.SIGTERM)
    terminate_as_interrupt()
    try:
        child = os.fork()
        if child == 0:  # pragma: no cover - the child
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                signal.pause()
            finally:
                os._exit(3)  # reached only if SIGTERM raised instead of ending the process
        _, status = os.waitpid(child, 0)
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
        interrupts._owner.clear()


# Ctrl-C during start-up

def test_ctrl_c_while_the_command_is_imported_is_one_line_and_130(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(tlkit.cli.importlib, "import_module", interrupted)
    assert main(["train", "paper", "-o", "run"]) == 130
    assert _one_line(capsys.readouterr().err) == "tlkit train: interrupted"


def test_an_import_error_caused_by_ctrl_c_is_the_interruption(monkeypatch, capsys):
    def failed(name):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None

    monkeypatch.setattr(tlkit.cli.importlib, "import_module", failed)
    assert main(["verify", "--traces", "t.csv", "--spec", "F a"]) == 130
    assert _one_line(capsys.readouterr().err) == "tlkit verify: interrupted"


def test_a_real_sigint_during_the_imports_exits_130_without_a_traceback(tmp_path):
    # the signal lands while the command's module is being imported, as a Ctrl-C at start-up does
    code = """
import importlib, os, signal, sys
import tlkit.cli
real = importlib.import_module
def importing(name):
    os.kill(os.getpid(), signal.SIGINT)
    return real(name)
tlkit.cli.importlib.import_module = importing
sys.argv = ["tlkit", "train", "paper", "-o", "run"]
tlkit.cli.entry()
"""
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=ENV, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 130 and _one_line(done.stderr) == "tlkit train: interrupted"
    assert list(tmp_path.iterdir()) == []



def test_running_out_of_memory_anywhere_in_a_command_is_one_line_and_exit_2(monkeypatch, tmp_path, capsys):
    import automata.commands._compile

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(automata.commands._compile, "outputs", exhausted)
    assert main(["compile", "F a", "-o", str(tmp_path / "o"), "--format", "json"]) == 2
    assert _one_line(capsys.readouterr().err).startswith("tlkit compile: error: ran out of memory")
    assert not (tmp_path / "o").exists()
