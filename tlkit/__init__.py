"""tlkit: the TLTL formula language, its robustness semantics and the command line.

Example:
    >>> import numpy as np
    >>> import tlkit
    >>> f = tlkit.parse("F(x >= 2) & G(y <= 1)")
    >>> float(tlkit.robustness(f, {"x": np.array([0.0, 3.0]), "y": np.array([0.5, 0.0])}))
    0.5
"""

from __future__ import annotations

from tlkit import _start  # noqa: F401  (first: Ctrl-C while the tlkit program starts is one line and exit 130)

__version__ = "0.1.0"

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
from tlkit.formula import (
    FALSE,
    TRUE,
    Always,
    And,
    Const,
    Eventually,
    Formula,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Predicate,
    Prop,
    Release,
    Then,
    Until,
    WeakNext,
    atoms,
    conjuncts,
    signals,
)
from tlkit.normal import is_cosafe, is_nnf, nnf
from tlkit.parser import parse
from tlkit.printer import SpotFormula, to_spot, to_text
from tlkit.semantics import DEFAULT_RHO_MAX, robustness, satisfies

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
