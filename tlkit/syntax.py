"""The concrete syntax shared by the parser and the printer: tokens, keywords, precedence.

Precedence, loosest first (Spot's where the two languages overlap):

======  ======================  =============
level   operators               associativity
======  ======================  =============
1       ``->`` ``<->``          right
2       ``|``                   n-ary (flat)
3       ``&``                   n-ary (flat)
4       ``U`` ``R`` ``T``       right
5       ``!`` ``X`` ``WX``      prefix
        ``F`` ``G``
======  ======================  =============

Aliases accepted on input: ``&&`` ``/\\`` for ``&``; ``||`` ``\\/`` for ``|``; ``=>`` for ``->``;
``<=>`` for ``<->``; ``[]`` for ``G``; ``<>`` for ``F``; ``~`` for ``!``; ``1``/``0`` alone for
``true``/``false``.
"""

from __future__ import annotations

import re

from tlkit.formula import (
    Always,
    And,
    Eventually,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Release,
    Then,
    Until,
    WeakNext,
)

__all__ = ["KEYWORDS", "BINARY_OPERATORS", "UNARY_OPERATORS", "PRECEDENCE", "TOKEN"]

#: Binary operator spelling -> (node type, level, right associative).
BINARY_OPERATORS: dict[str, tuple[type, int, bool]] = {
    "->": (Implies, 1, True),
    "<->": (Iff, 1, True),
    "|": (Or, 2, False),
    "&": (And, 3, False),
    "U": (Until, 4, True),
    "R": (Release, 4, True),
    "T": (Then, 4, True),
}
#: Unary operator spelling -> node type.
UNARY_OPERATORS: dict[str, type] = {
    "!": Not, "X": Next, "WX": WeakNext, "F": Eventually, "G": Always,
}
ALIASES = {
    "&&": "&", "/\\": "&", "||": "|", "\\/": "|", "=>": "->", "<=>": "<->",
    "[]": "G", "<>": "F", "~": "!",
}
#: Words that cannot be bare proposition names (quote them: ``"F"``).
KEYWORDS = frozenset({"true", "false", "X", "WX", "F", "G", "U", "R", "T"})
#: Node type -> (spelling, level, right associative); level 5 for unary and atoms is 6.
PRECEDENCE: dict[type, tuple[str, int, bool]] = {
    node: (spelling, level, right) for spelling, (node, level, right) in BINARY_OPERATORS.items()
}
UNARY_LEVEL = 5
ATOM_LEVEL = 6

# Longest spellings first, so that "<=>" wins over "<=" and "<->" over "<".
_SYMBOLS = sorted(
    ["<->", "<=>", "->", "=>", "&&", "||", "/\\", "\\/", "[]", "<>", "<=", ">=", "<", ">",
     "&", "|", "!", "~", "(", ")", "+", "-", "*", "==", "!=", "="],
    key=len, reverse=True,
)
TOKEN = re.compile(
    r"(?P<space>\s+)"
    r"|(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_.]*)"
    r'|(?P<quoted>"[^"\n\r]*")'
    r"|(?P<symbol>" + "|".join(re.escape(s) for s in _SYMBOLS) + ")"
)
