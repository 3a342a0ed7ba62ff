"""The example output folders of README.md and docs/*.md never shadow a package of tlkit.

With an editable install, a folder named like a package in the current directory (say the
output of ``tlkit compile -o automata``) is imported instead of the package by any Python
started there, so no example may suggest such a name.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
PACKAGES = {"tlkit", "automata", "learners", "verify", "tests", "benchmarks", "docs"}


def _output_folders(text: str) -> list[str]:
    found = []
    for line in text.splitlines():
        if not line.startswith("$ tlkit"):
            continue
        for match in re.finditer(r"(?:-o|--output|--export-prism)\s+(\S+)", line):
            found.append(match.group(1).rstrip("/").split("/")[0])
    return found


def test_the_docs_name_output_folders():
    assert len([f for path in DOCUMENTS for f in _output_folders(path.read_text(encoding="utf-8"))]) >= 10


@pytest.mark.parametrize("path", DOCUMENTS, ids=[str(path.relative_to(ROOT)) for path in DOCUMENTS])
def test_no_example_output_folder_is_named_like_a_package(path):
    clashes = sorted(set(_output_folders(path.read_text(encoding="utf-8"))) & PACKAGES)
    assert clashes == []


def test_the_check_sees_a_clash():
    assert _output_folders("$ tlkit compile 'F a' -o automata --format json\n") == ["automata"]
