"""tlkit: the TLTL formula language, its robustness semantics and the command line.

Example:
    >>> import numpy as np
    >>> import tlkit
    >>> f = tlkit.parse("F(x >= 2) & G(y <= 1)")
    >>> float(tlkit.robustness(f, {"x": np.array([0.0, 3.0]), "y": np.array([0.5, 0.0])}))
    0.5

The errors load with the package; the other names on first use, so ``tlkit --help`` and the
commands that need no formula do not pay for numpy.
"""

from __future__ import annotations

# before any other import: Ctrl-C or SIGTERM while the tlkit program starts is one line and exit 130 (143)
from tlkit import _start  # noqa: F401

# isort: split
import importlib
from typing import Any

__version__ = "0.4.0"  # CHANGELOG.md; pyproject.toml reads it from here

from tlkit.errors import (
    AutomatonTooLargeError,
    BudgetExceededError,
    CommandError,
    DependencyNotInstalled,
    InvalidAutomatonError,
    LabellingError,
    OptionError,
    ParseError,
    PolicyError,
    PredicateOverflowError,
    RenderError,
    ScenarioError,
    ShapeError,
    SpaceError,
    TlkitError,
    TraceError,
    TranslationError,
)

_HOME = {
    "FALSE": "tlkit.formula", "TRUE": "tlkit.formula", "Always": "tlkit.formula", "And": "tlkit.formula",
    "Const": "tlkit.formula", "Eventually": "tlkit.formula", "Formula": "tlkit.formula", "Iff": "tlkit.formula",
    "Implies": "tlkit.formula", "Next": "tlkit.formula", "Not": "tlkit.formula", "Or": "tlkit.formula",
    "Predicate": "tlkit.formula", "Prop": "tlkit.formula", "Release": "tlkit.formula", "Then": "tlkit.formula",
    "Until": "tlkit.formula", "WeakNext": "tlkit.formula", "atoms": "tlkit.formula", "conjuncts": "tlkit.formula",
    "signals": "tlkit.formula",
    "is_cosafe": "tlkit.normal", "is_nnf": "tlkit.normal", "nnf": "tlkit.normal",
    "parse": "tlkit.parser",
    "SpotFormula": "tlkit.printer", "to_spot": "tlkit.printer", "to_text": "tlkit.printer",
    "DEFAULT_RHO_MAX": "tlkit.semantics", "robustness": "tlkit.semantics", "satisfies": "tlkit.semantics",
}

__all__ = [
    "__version__",
    # errors
    "TlkitError", "ParseError", "TraceError", "ShapeError", "TranslationError",
    "InvalidAutomatonError", "AutomatonTooLargeError", "DependencyNotInstalled",
    "ScenarioError", "PolicyError", "BudgetExceededError", "LabellingError", "SpaceError",
    "PredicateOverflowError", "RenderError", "CommandError", "OptionError",
    # syntax
    "Formula", "Const", "TRUE", "FALSE", "Prop", "Predicate", "Not", "Next", "WeakNext",
    "Eventually", "Always", "And", "Or", "Implies", "Iff", "Until", "Release", "Then",
    "atoms", "signals", "conjuncts",
    "parse", "to_text", "to_spot", "SpotFormula", "nnf", "is_nnf", "is_cosafe",
    # semantics
    "robustness", "satisfies", "DEFAULT_RHO_MAX",
]


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tlkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
