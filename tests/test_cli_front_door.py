"""The command line's front door: help, version, usage errors, error mapping."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from tlkit import __version__
from tlkit.cli import COMMANDS, main


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    for name in COMMANDS:
        assert name in err


def test_unknown_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["frobnicate"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'frobnicate'" in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"tlkit {__version__}"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_has_help_with_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: tlkit {command}" in out
    assert "Example" in out


def test_help_imports_no_heavy_dependency():
    code = (
        "import sys\n"
        "from tlkit.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('spot', 'matplotlib', 'scipy', 'networkx', 'numba') if m in sys.modules]\n"
        "print('HEAVY=' + ','.join(heavy))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.splitlines()[-1] == "HEAVY="


def test_console_script_runs_as_module():
    result = subprocess.run([sys.executable, "-m", "tlkit", "--version"], capture_output=True, text=True)
    assert result.returncode == 0
    assert result.stdout.strip() == f"tlkit {__version__}"


def test_an_unknown_option_is_reported_by_its_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["robustness", "F a", "--trace", "t.csv", "--bogus"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == "tlkit robustness: error: unrecognized arguments: --bogus\n"


def _program(code: str, *args: str) -> subprocess.CompletedProcess:
    """``code`` (which ends by calling the program's entry) in a new interpreter; it must exit 0."""
    result = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result


def test_the_program_leaves_its_objects_to_the_exit_and_still_runs_atexit_and_flushes(tmp_path):
    """The console script freezes the objects alive when the command returns (its exit then skips collecting
    them); atexit functions still run and the output, here more than a pipe holds, is all written."""
    code = ("import atexit, gc, sys\n"
            "atexit.register(lambda: print('atexit ran; frozen', gc.get_freeze_count() > 0, file=sys.stderr))\n"
            "sys.argv = ['tlkit', 'compile', 'F a & F b', '-o', sys.argv[1]]\n"
            "print('x' * 200_000, end='')\n"
            "from tlkit.cli import entry\n"
            "entry()\n")
    result = _program(code, str(tmp_path / "out"))
    assert result.stdout.startswith("x" * 200_000) and len(result.stdout) > 200_000
    assert result.stderr.strip().splitlines()[-1] == "atexit ran; frozen True"
    assert (tmp_path / "out" / "fsa.json").is_file()


#: A program with an ``atexit`` function, a daemon thread that never ends and, given "thread", a thread (not a
#: daemon) still working when the command returns.
_EXITING = ("import atexit, sys, threading, time\n"
            "atexit.register(lambda: print('atexit ran', file=sys.stderr))\n"
            "def work():\n"
            "    time.sleep(0.5)\n"
            "    print('thread done', file=sys.stderr)\n"
            "if sys.argv[2] == 'thread':\n"
            "    threading.Thread(target=work).start()\n"
            "threading.Thread(target=time.sleep, args=(60,), daemon=True).start()\n"
            "sys.argv = ['tlkit', 'compile', 'F a', '-o', sys.argv[1]]\n"
            "from tlkit.cli import entry\n"
            "entry()\n")


def test_the_programs_exit_runs_the_atexit_functions_once_and_never_waits_for_a_daemon_thread(tmp_path):
    start = time.perf_counter()
    result = _program(_EXITING, str(tmp_path / "out"), "alone")
    assert time.perf_counter() - start < 30
    assert result.stderr.splitlines() == ["atexit ran"] and (tmp_path / "out" / "fsa.json").is_file()


def test_the_program_waits_for_a_thread_still_working_then_runs_the_atexit_functions(tmp_path):
    """As Python's own exit does: a thread (not a daemon) still working when the command returns is waited for."""
    result = _program(_EXITING, str(tmp_path / "out"), "thread")
    assert result.stderr.splitlines() == ["thread done", "atexit ran"]


def test_the_program_loads_a_commands_modules_with_the_collector_off_then_freezes_them(tmp_path):
    """``tlkit train`` (the program) imports its modules in its ``load()`` with the cyclic collector off; what
    they built is frozen out of the collector's view, which is on again for the command's own work."""
    code = ("import gc, sys\n"
            "import learners.commands.train as train\n"
            "seen = {}\n"
            "original = train.load\n"
            "def load():\n"
            "    seen['loading'] = gc.isenabled()\n"
            "    original()\n"
            "train.load = load\n"
            "run = train.run\n"
            "def watched(args):\n"
            "    seen['running'] = gc.isenabled()\n"
            "    seen['frozen'] = gc.get_freeze_count() > 0\n"
            "    seen['numba'] = 'numba' in sys.modules\n"
            "    return run(args)\n"
            "train.run = watched\n"
            "import atexit\n"
            "atexit.register(lambda: print(sorted(seen.items()), file=sys.stderr))\n"
            "sys.argv = ['tlkit', 'train', 'paper', '--seeds', '2', '--episodes', '20', '-o', sys.argv[1]]\n"
            "from tlkit.cli import entry\n"
            "entry()\n")
    result = _program(code, str(tmp_path / "run"))
    assert result.stderr.strip().splitlines()[-1] == \
        "[('frozen', True), ('loading', False), ('numba', True), ('running', True)]"
    assert (tmp_path / "run" / "summary.json").is_file()


def test_main_called_as_a_library_leaves_the_collector_alone(tmp_path, capsys):
    import gc

    (tmp_path / "run.csv").write_text("x\n1\n3\n")
    frozen = gc.get_freeze_count()
    assert main(["robustness", "F(x >= 2)", "--trace", str(tmp_path / "run.csv")]) == 0
    assert capsys.readouterr().out == "1  (satisfied)\n"  # rho = max(1 - 2, 3 - 2)
    assert gc.isenabled() and gc.get_freeze_count() == frozen
