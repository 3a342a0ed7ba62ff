"""The command line's front door: help, version, usage errors, error mapping."""

from __future__ import annotations

import subprocess
import sys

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


def test_the_program_leaves_its_objects_to_the_exit_and_still_runs_atexit_and_flushes(tmp_path):
    """The console script freezes the objects alive when the command returns (its exit then skips collecting
    them); atexit functions still run and the output, here more than a pipe holds, is all written."""
    code = ("import atexit, gc, sys\n"
            "atexit.register(lambda: print('atexit ran; frozen', gc.get_freeze_count() > 0, file=sys.stderr))\n"
            "sys.argv = ['tlkit', 'compile', 'F a & F b', '-o', sys.argv[1]]\n"
            "print('x' * 200_000, end='')\n"
            "from tlkit.cli import entry\n"
            "entry()\n")
    result = subprocess.run([sys.executable, "-c", code, str(tmp_path / "out")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("x" * 200_000) and len(result.stdout) > 200_000
    assert result.stderr.strip().splitlines()[-1] == "atexit ran; frozen True"
    assert (tmp_path / "out" / "fsa.json").is_file()
