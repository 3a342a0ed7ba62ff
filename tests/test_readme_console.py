"""The README's console transcripts run as written and print what they show.

Each ```console block is a session in a fresh folder holding a copy of the repository's
``examples/`` (as a fresh clone has): ``$ cat FILE`` followed by lines creates FILE with
those lines (as the transcript shows it), ``$ tlkit ...`` runs the command line in a fresh
interpreter, ``$ python ...`` runs that interpreter, ``$ head`` / ``$ grep`` the system's
tools, and the lines up to the next ``$`` are the output, stdout then stderr, compared line
by line except timings. A ``# exit code N`` comment on a command is checked too (0
otherwise, unless the output is an error line: then 2).

A block runs when every ``tlkit`` command in it is one of ``ENABLED``; enable another
command here once its transcripts are deterministic and quick. No block may write its
output into a folder named like one of tlkit's packages: in the folder Python runs in, such
a folder shadows the installed package.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: The subcommands whose transcripts are run.
ENABLED = frozenset({"robustness", "compile", "render", "train", "verify"})
#: Programs a transcript may run besides ``tlkit`` (``cat`` writes a file).
TOOLS = frozenset({"tlkit", "cat", "python", "head", "grep"})
#: tlkit's top-level packages: no output folder of an example may be named like one.
PACKAGES = frozenset({"tlkit", "automata", "learners", "verify"})
#: Options whose value is a folder or file a command writes.
OUTPUT_OPTIONS = frozenset({"-o", "--output", "--export-prism"})
#: A duration such as "0.45 s", "35 ms", "(920,928 steps/s)": machine-dependent, not compared.
TIMING = re.compile(r"\b\d[\d,]*(\.\d+)?\s?(ms|s|min)\b|steps/s")


@dataclass
class Step:
    line: int  # 1-based line of the "$" in README.md
    argv: list[str]
    output: list[str] = field(default_factory=list)
    exit_code: int | None = None  # from a "# exit code N" comment


def console_blocks(text: str) -> list[list[Step]]:
    """Every ```console block of ``text`` as its steps (a command may go on over lines ending in ``\\``)."""
    blocks: list[list[Step]] = []
    steps: list[Step] | None = None
    pending: tuple[int, str] | None = None  # a command whose line ended in a backslash
    for number, line in enumerate(text.splitlines(), start=1):
        if pending is not None:
            pending = (pending[0], pending[1] + " " + line.strip())
            if line.endswith("\\"):
                pending = (pending[0], pending[1][:-1])
                continue
            number, line = pending
            pending = None
        if line.startswith("```console"):
            steps = []
        elif line.startswith("```") and steps is not None:
            blocks.append(steps)
            steps = None
        elif steps is not None and line.startswith("$ ") and line.endswith("\\"):
            pending = (number, line[:-1])
        elif steps is not None and line.startswith("$ "):
            code = re.search(r"#\s*exit code (\d+)", line)
            steps.append(Step(number, shlex.split(line[2:], comments=True), exit_code=int(code[1]) if code else None))
        elif steps:
            steps[-1].output.append(line)
    return blocks


def _runnable(steps: list[Step]) -> bool:
    commands = [s.argv[1] for s in steps if s.argv[0] == "tlkit"]
    return bool(commands) and set(commands) <= ENABLED and all(s.argv[0] in TOOLS for s in steps)


ALL_BLOCKS = console_blocks(README.read_text(encoding="utf-8"))
BLOCKS = [steps for steps in ALL_BLOCKS if _runnable(steps)]


def _outputs(argv: list[str]) -> list[str]:
    """The folders and files a ``tlkit`` command line writes (its ``-o`` / ``--export-prism`` values)."""
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg in OUTPUT_OPTIONS]


def _compared(lines: list[str]) -> list[str]:
    return [line.rstrip() for line in lines if not TIMING.search(line)]


def test_the_enabled_transcripts_are_found():
    commands = {s.argv[1] for steps in BLOCKS for s in steps if s.argv[0] == "tlkit"}
    assert commands == ENABLED and len(BLOCKS) >= 6


def test_no_example_writes_into_a_folder_named_like_a_package():
    written = [path for steps in ALL_BLOCKS for s in steps if s.argv[0] == "tlkit" for path in _outputs(s.argv)]
    assert "runs/paper" in written and "product" in written
    assert not [path for path in written if Path(path).parts[0] in PACKAGES]


def test_a_folder_named_like_a_package_does_shadow_it(tmp_path):
    """Why the rule above: Python looks in the current folder first, so with tlkit installed
    (``make test`` installs it editable) ``import automata`` finds the output folder instead."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-m", "tlkit", "compile", "F a", "-o", "automata", "--format", "json"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and (tmp_path / "automata" / "fsa.json").exists(), done.stderr
    (tmp_path / "elsewhere").mkdir()
    probe = [sys.executable, "-c", "import automata; print(hasattr(automata, 'translate'))"]
    plain = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    found = {folder: subprocess.run(probe, cwd=folder, env=plain, capture_output=True, text=True).stdout.strip()
             for folder in (tmp_path / "elsewhere", tmp_path)}
    assert found == {tmp_path / "elsewhere": "True", tmp_path: "False"}


def test_the_parser_reads_commands_files_and_exit_codes():
    [steps] = console_blocks("x\n```console\n$ cat a.csv\nx\n1\n$ tlkit robustness 'F x' --trace a.csv  # exit code 2\n"
                             "boom\n```\n")
    assert steps[0].argv == ["cat", "a.csv"] and steps[0].output == ["x", "1"]
    assert steps[1].argv == ["tlkit", "robustness", "F x", "--trace", "a.csv"] and steps[1].exit_code == 2
    assert _compared(["env steps: 411,673 in 0.45 s (920,928 steps/s)", "8 states"]) == ["8 states"]
    assert _outputs(["tlkit", "verify", "run", "-o", "report", "--export-prism", "product"]) == ["report", "product"]


@pytest.mark.parametrize("steps", BLOCKS, ids=[f"README line {steps[0].line}" for steps in BLOCKS])
def test_console_transcript(tmp_path, steps):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    shutil.copytree(ROOT / "examples", tmp_path / "examples", ignore=shutil.ignore_patterns("__pycache__"))
    for step in steps:
        if step.argv[0] == "cat":
            (tmp_path / step.argv[1]).write_text("".join(line + "\n" for line in step.output), encoding="utf-8")
            continue
        argv = {"tlkit": [sys.executable, "-m", "tlkit"], "python": [sys.executable]}.get(step.argv[0], step.argv[:1])
        done = subprocess.run([*argv, *step.argv[1:]], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=300)
        shown = f"README line {step.line}: {shlex.join(step.argv)}"
        is_error = any(line.startswith(f"tlkit {step.argv[1]}: error:") for line in step.output)
        expected_code = step.exit_code if step.exit_code is not None else (2 if is_error else 0)
        assert done.returncode == expected_code, f"{shown}\n{done.stderr}"
        actual = done.stdout.splitlines() + done.stderr.splitlines()
        assert _compared(actual) == _compared(step.output), shown
