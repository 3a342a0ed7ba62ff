"""One exception tree: every error class of the tree is defined in tlkit/errors.py."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import tlkit.errors
from tlkit.errors import TlkitError

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("tlkit", "automata", "learners", "verify")


def _error_classes(path: Path) -> list[str]:
    """Classes in ``path`` named like errors or derived from one of tlkit's.

    (An internal signal caught where it is raised, such as automata.product's
    ``CodeOverflow(Exception)``, is no error a user sees, and may live with its code.)
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [node.name for node in ast.walk(tree) if isinstance(node, ast.ClassDef) and (
        node.name.endswith(("Error", "NotInstalled"))
        or any(ast.unparse(base).split(".")[-1] in tlkit.errors.__all__ for base in node.bases))]


def test_no_error_class_is_defined_outside_tlkit_errors():
    elsewhere = {
        str(path.relative_to(ROOT)): names
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        if path != ROOT / "tlkit" / "errors.py" and (names := _error_classes(path))
    }
    assert elsewhere == {}


@pytest.mark.parametrize(
    ("module", "name"),
    [("automata.figures", "RenderError"), ("automata", "RenderError"), ("automata.commands", "CommandError"),
     ("verify.commands._verify", "OptionError"), ("tlkit", "PredicateOverflowError")],
)
def test_the_old_import_paths_give_the_same_classes(module, name):
    assert getattr(importlib.import_module(module), name) is getattr(tlkit.errors, name)


def test_every_listed_error_is_a_tlkit_error():
    for name in tlkit.errors.__all__:
        assert issubclass(getattr(tlkit.errors, name), TlkitError), name
