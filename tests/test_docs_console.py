"""The console transcripts of README.md and docs/*.md run as written and print what they show.

Each ```console block is a session in a fresh folder holding a copy of the repository's
``examples/`` (as a fresh clone has): ``$ cat FILE`` followed by lines creates FILE with
those lines (as the transcript shows it), ``$ tlkit ...`` runs the command line in a fresh
interpreter, ``$ python ...`` runs that interpreter, ``$ head`` / ``$ grep`` the system's
tools, and the lines up to the next ``$`` are the output, stdout then stderr, compared line
by line with what is machine-dependent masked (durations, rates, the worker ``host:pid``).
A line ``...`` stands for any number of lines. A ``# exit code N`` comment on a command is
checked too (0 otherwise, unless the output is an error line: then 2).

Every block runs here except the ``tlkit demo`` transcript, which ``tests/test_demo.py``
checks against the one demo run it makes anyway (a second run would cost half a minute).
No block may write its output into a folder named like one of tlkit's packages: in the
folder Python runs in, such a folder shadows the installed package.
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

from tlkit.progress import LINE as PROGRESS_LINE

ROOT = Path(__file__).resolve().parent.parent
#: The front page and the manual: every file whose transcripts are run.
DOCUMENTS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
#: The subcommands whose transcripts are run here (``demo``'s is checked by tests/test_demo.py).
ENABLED = frozenset({"robustness", "compile", "render", "train", "verify", "sweep", "replay"})
#: Programs a transcript may run besides ``tlkit`` (``cat`` writes a file).
TOOLS = frozenset({"tlkit", "cat", "python", "head", "grep"})
#: tlkit's top-level packages: no output folder of an example may be named like one.
PACKAGES = frozenset({"tlkit", "automata", "learners", "verify"})
#: Options whose value is a folder or file a command writes.
OUTPUT_OPTIONS = frozenset({"-o", "--output", "--export-prism"})
#: Machine-dependent text, masked before comparing: a duration such as "0.45 s", "35 ms",
#: "(920,928 steps/s)", and the worker a sweep's cell ran on ("on vm:31701").
MASKS = (
    (re.compile(r"\b\d[\d,]*(\.\d+)?\s?(ms|s|min)\b|\b\d[\d,]*(\.\d+)? steps/s"), "<time>"),
    (re.compile(r"\bon [\w.-]+:\d+$"), "on <worker>"),
)


@dataclass
class Step:
    path: Path  # the Markdown file
    line: int  # 1-based line of the "$" in that file
    argv: list[str]
    output: list[str] = field(default_factory=list)
    exit_code: int | None = None  # from a "# exit code N" comment

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)} line {self.line}"


def console_blocks(text: str, path: Path = ROOT / "README.md") -> list[list[Step]]:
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
            steps.append(Step(path, number, shlex.split(line[2:], comments=True),
                              exit_code=int(code[1]) if code else None))
        elif steps:
            steps[-1].output.append(line)
    return blocks


def is_demo(steps: list[Step]) -> bool:
    return any(s.argv[:2] == ["tlkit", "demo"] for s in steps)


def _runnable(steps: list[Step]) -> bool:
    commands = [s.argv[1] for s in steps if s.argv[0] == "tlkit"]
    return bool(commands) and set(commands) <= ENABLED and all(s.argv[0] in TOOLS for s in steps)


ALL_BLOCKS = [steps for path in DOCUMENTS for steps in console_blocks(path.read_text(encoding="utf-8"), path)]
BLOCKS = [steps for steps in ALL_BLOCKS if _runnable(steps)]


def _outputs(argv: list[str]) -> list[str]:
    """The folders and files a ``tlkit`` command line writes (its ``-o`` / ``--export-prism`` values)."""
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg in OUTPUT_OPTIONS]


def masked(line: str) -> str:
    line = line.rstrip()
    for pattern, placeholder in MASKS:
        line = pattern.sub(placeholder, line)
    return line


def matches(actual: list[str], shown: list[str]) -> bool:
    """Whether ``actual`` is what ``shown`` shows, line by line after masking; a line ``...`` in
    ``shown`` stands for any number of lines."""
    actual = [masked(line) for line in actual]
    shown = [masked(line) for line in shown]
    if "..." not in shown:
        return actual == shown
    pattern = "".join(r"(?:.*\n)*?" if line == "..." else re.escape(line) + r"\n" for line in shown)
    return re.fullmatch(pattern, "".join(line + "\n" for line in actual)) is not None


def test_the_enabled_transcripts_are_found():
    commands = {s.argv[1] for steps in BLOCKS for s in steps if s.argv[0] == "tlkit"}
    assert commands == ENABLED and len(BLOCKS) >= 6


def test_every_transcript_is_run():
    """No console block is skipped: each runs here, or is the demo's, which tests/test_demo.py checks."""
    assert [steps[0].where for steps in ALL_BLOCKS if not _runnable(steps) and not is_demo(steps)] == []
    assert len([steps for steps in ALL_BLOCKS if is_demo(steps)]) == 1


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
    assert steps[1].where == "README.md line 6"
    assert _outputs(["tlkit", "verify", "run", "-o", "report", "--export-prism", "product"]) == ["report", "product"]


def test_the_comparison_masks_timings_and_workers_only():
    assert masked("env steps: 411,673 in 0.45 s (920,928 steps/s)") == "env steps: 411,673 in <time> (<time>)"
    assert masked("[1/4] paper semi (3f2a): 2/2 optimal, 2/2 satisfied, 1.4 s on vm:31701") \
        == "[1/4] paper semi (3f2a): 2/2 optimal, 2/2 satisfied, <time> on <worker>"
    assert masked("3 seeds x 2,000 episodes, 20 seeds, 8 states") == "3 seeds x 2,000 episodes, 20 seeds, 8 states"
    assert matches(["env steps: 5 in 0.1 s"], ["env steps: 5 in 12 ms"])
    assert not matches(["env steps: 6 in 0.1 s"], ["env steps: 5 in 0.1 s"])
    assert matches(["a", "b", "c", "d"], ["a", "...", "d"]) and matches(["a", "d"], ["a", "...", "d"])
    assert not matches(["a", "b", "c"], ["a", "...", "d"]) and not matches(["a", "b"], ["a"])


@pytest.mark.parametrize("steps", BLOCKS, ids=[steps[0].where for steps in BLOCKS])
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
        shown = f"{step.where}: {shlex.join(step.argv)}"
        is_error = any(line.startswith(f"tlkit {step.argv[1]}: error:") for line in step.output)
        expected_code = step.exit_code if step.exit_code is not None else (2 if is_error else 0)
        assert done.returncode == expected_code, f"{shown}\n{done.stderr}"
        # a progress line (stderr is not a terminal here) comes or not with the machine's speed
        actual = done.stdout.splitlines() + [line for line in done.stderr.splitlines() if not PROGRESS_LINE.match(line)]
        assert matches(actual, step.output), f"{shown}\n" + "\n".join(actual)
