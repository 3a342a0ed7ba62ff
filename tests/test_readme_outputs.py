"""The README's example output folders never shadow a package of tlkit.

With an editable install, a folder named like a package in the current directory (say the
output of ``tlkit compile -o automata``) is imported instead of the package by any Python
started there, so no example may suggest such a name.
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
PACKAGES = {"tlkit", "automata", "learners", "verify", "tests", "benchmarks", "docs"}


def _output_folders(text: str) -> list[str]:
    found = []
    for line in text.splitlines():
        if not line.startswith("$ tlkit"):
            continue
        for match in re.finditer(r"(?:-o|--output|--export-prism)\s+(\S+)", line):
            found.append(match.group(1).rstrip("/").split("/")[0])
    return found


def test_the_readme_names_output_folders():
    assert len(_output_folders(README.read_text(encoding="utf-8"))) >= 10


def test_no_example_output_folder_is_named_like_a_package():
    clashes = sorted(set(_output_folders(README.read_text(encoding="utf-8"))) & PACKAGES)
    assert clashes == []


def test_the_check_sees_a_clash():
    assert _output_folders("$ tlkit compile 'F a' -o automata --format json\n") == ["automata"]
