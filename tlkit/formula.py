"""The immutable abstract syntax of TLTL formulas.

Nodes carry structure only; printing (:mod:`tlkit.printer`), normal forms
(:mod:`tlkit.normal`) and semantics (:mod:`tlkit.semantics`) are functions over them.
Every node is a frozen, slotted dataclass: equal structure means equal value, and nodes
hash, so they can be dictionary keys and set members.

``&`` and ``|`` are n-ary and flat: ``a & b & c`` is one node ``And(a, b, c)`` whatever
the grouping it was built with (``And(And(a, b), c)`` is the same value), so a chain of
10,000 conjuncts is one level deep and nothing recurses per operand. The other connectives
are binary. :func:`children` and :func:`rebuild` walk and rebuild any node.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import FrozenInstanceError, dataclass
from typing import cast

__all__ = [
    "Formula",
    "Atom",
    "Const",
    "TRUE",
    "FALSE",
    "Prop",
    "Predicate",
    "Not",
    "Next",
    "WeakNext",
    "Eventually",
    "Always",
    "And",
    "Or",
    "Implies",
    "Iff",
    "Until",
    "Release",
    "Then",
    "UNARY",
    "BINARY",
    "CHAINS",
    "COMPARISONS",
    "children",
    "rebuild",
    "conjuncts",
    "disjuncts",
    "conjoin",
    "disjoin",
    "atoms",
    "signals",
    "subformulas",
    "size",
]

#: The comparison operators a predicate may use.
COMPARISONS = ("<=", "<", ">=", ">")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*\Z")
#: A lone surrogate: a byte that was not text in the locale it was read in (Python's
#: ``surrogateescape``); no file, Spot or terminal can hold it.
SURROGATE = re.compile("[\ud800-\udfff]")
#: Why a name can hold a byte that is not text, and the cure.
NOT_UTF8 = " (the command line's locale is not UTF-8: set LC_ALL=C.UTF-8 or PYTHONUTF8=1)"


def _check_name(kind: str, name: object) -> None:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{kind} name must be a non-empty string, found {name!r}")
    if '"' in name or "\n" in name or "\r" in name:
        raise ValueError(f"{kind} name must not contain a double quote or a line break, found {name!r}")
    if SURROGATE.search(name):
        raise ValueError(f"{kind} name {name!r} holds a byte that is not UTF-8 text{NOT_UTF8}")


@dataclass(frozen=True, slots=True)
class Const:
    """``true`` or ``false``."""

    value: bool

    def __post_init__(self) -> None:
        if not isinstance(self.value, bool):
            raise TypeError(f"Const takes a bool, found {self.value!r}")


TRUE = Const(True)
FALSE = Const(False)


@dataclass(frozen=True, slots=True)
class Prop:
    """A proposition; its signal's value is its robustness (true iff > 0)."""

    name: str

    def __post_init__(self) -> None:
        _check_name("proposition", self.name)


@dataclass(frozen=True, slots=True)
class Predicate:
    """A linear predicate ``sum(coef * signal) OP bound`` (paper eq. 2.4: ``f(s) <= c``).

    Attributes:
        terms: ``(coefficient, signal name)`` pairs, in the order written.
        op: one of ``<=``, ``<``, ``>=``, ``>``.
        bound: the constant on the right.
    """

    terms: tuple[tuple[float, str], ...]
    op: str
    bound: float

    def __post_init__(self) -> None:
        if not isinstance(self.terms, tuple) or not self.terms:
            raise ValueError(f"predicate needs a non-empty tuple of terms, found {self.terms!r}")
        for term in self.terms:
            if not (isinstance(term, tuple) and len(term) == 2):
                raise ValueError(f"predicate term must be (coefficient, signal), found {term!r}")
            coef, name = term
            _check_name("signal", name)
            if isinstance(coef, bool) or not isinstance(coef, int | float) or not math.isfinite(coef):
                raise ValueError(f"predicate coefficient must be a finite number, found {coef!r}")
        if self.op not in COMPARISONS:
            raise ValueError(f"predicate operator must be one of {', '.join(COMPARISONS)}, found {self.op!r}")
        if isinstance(self.bound, bool) or not isinstance(self.bound, int | float) or not math.isfinite(self.bound):
            raise ValueError(f"predicate bound must be a finite number, found {self.bound!r}")
        object.__setattr__(self, "terms", tuple((float(c), n) for c, n in self.terms))
        object.__setattr__(self, "bound", float(self.bound))

    @property
    def upper(self) -> bool:
        """True for ``<=``/``<`` (robustness ``bound - lhs``), False for ``>=``/``>``."""
        return self.op in ("<=", "<")

    @property
    def strict(self) -> bool:
        return self.op in ("<", ">")

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(name for _, name in self.terms))


@dataclass(frozen=True, slots=True)
class _Unary:
    arg: Formula

    def __post_init__(self) -> None:
        if not isinstance(self.arg, _NODE_TYPES):
            raise TypeError(f"{type(self).__name__} takes a formula, found {self.arg!r}")


@dataclass(frozen=True, slots=True)
class _Binary:
    left: Formula
    right: Formula

    def __post_init__(self) -> None:
        for side in (self.left, self.right):
            if not isinstance(side, _NODE_TYPES):
                raise TypeError(f"{type(self).__name__} takes formulas, found {side!r}")


class Not(_Unary):
    """``!p``."""

    __slots__ = ()


class Next(_Unary):
    """``X p``: strong next (false at the last step)."""

    __slots__ = ()


class WeakNext(_Unary):
    """``WX p``: weak next (true at the last step); arises only from negating ``X``."""

    __slots__ = ()


class Eventually(_Unary):
    """``F p``."""

    __slots__ = ()


class Always(_Unary):
    """``G p``."""

    __slots__ = ()


class _Chain:
    """An associative connective over two or more operands, kept flat.

    ``And(a, And(b, c))``, ``And(And(a, b), c)`` and ``And(a, b, c)`` are one value with
    ``operands == (a, b, c)``; operands of another type (``Or`` under ``And``) stay nodes.
    ``left`` and ``right`` read it as the left-nested binary tree it abbreviates. Immutable,
    equal and hashed by type and operands, like the dataclass nodes (a plain class, since
    the dataclass machinery has no place for a variadic constructor).
    """

    __slots__ = ("operands", "_hash")
    operands: tuple[Formula, ...]
    _hash: int

    def __init__(self, *operands: Formula) -> None:
        flat: list[Formula] = []
        for operand in operands:
            if type(operand) is type(self):
                flat.extend(operand.operands)
            elif isinstance(operand, _NODE_TYPES):
                flat.append(operand)
            else:
                raise TypeError(f"{type(self).__name__} takes formulas, found {operand!r}")
        if len(flat) < 2:
            raise TypeError(f"{type(self).__name__} takes at least two formulas, found {len(flat)}")
        object.__setattr__(self, "operands", tuple(flat))
        object.__setattr__(self, "_hash", hash((type(self).__name__, self.operands)))

    def __setattr__(self, name: str, value: object) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._hash == other._hash and self.operands == other.operands

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(map(repr, self.operands))})"

    def __reduce__(self) -> tuple[type, tuple[Formula, ...]]:
        return type(self), self.operands

    @property
    def left(self) -> Formula:
        """All operands but the last (one operand alone, or a chain of them)."""
        rest = self.operands[:-1]
        return rest[0] if len(rest) == 1 else cast("Formula", type(self)(*rest))  # every chain is an And or an Or

    @property
    def right(self) -> Formula:
        """The last operand."""
        return self.operands[-1]


class And(_Chain):
    """``p & q & ...``."""

    __slots__ = ()


class Or(_Chain):
    """``p | q | ...``."""

    __slots__ = ()


class Implies(_Binary):
    """``p -> q``."""

    __slots__ = ()


class Iff(_Binary):
    """``p <-> q``."""

    __slots__ = ()


class Until(_Binary):
    """``p U q``: q at some step, p at every step before it."""

    __slots__ = ()


class Release(_Binary):
    """``p R q``: the dual of until, ``!(!p U !q)``; arises from negating ``U``."""

    __slots__ = ()


class Then(_Binary):
    """``p T q``: p at some step strictly before a step where q holds (TLTL "then")."""

    __slots__ = ()


Atom = Const | Prop | Predicate
Formula = (
    Const | Prop | Predicate | Not | Next | WeakNext | Eventually | Always
    | And | Or | Implies | Iff | Until | Release | Then
)
UNARY = (Not, Next, WeakNext, Eventually, Always)
#: The connectives of the grammar's binary operators; And and Or are n-ary chains among them.
BINARY = (And, Or, Implies, Iff, Until, Release, Then)
CHAINS = (And, Or)
_NODE_TYPES = (Const, Prop, Predicate, *UNARY, *BINARY)


def children(f: Formula) -> tuple[Formula, ...]:
    """The direct subformulas of ``f``: none for an atom, ``(arg,)``, ``(left, right)``,
    or every operand of an ``&``/``|`` chain."""
    if isinstance(f, (Const, Prop, Predicate)):
        return ()
    if isinstance(f, _Chain):
        return f.operands
    if isinstance(f, _Binary):
        return (f.left, f.right)
    return (f.arg,)


def rebuild(f: Formula, new_children: Iterable[Formula]) -> Formula:
    """A node of ``f``'s type over ``new_children`` (as many as :func:`children` gives);
    an atom is returned as it is."""
    if isinstance(f, (Const, Prop, Predicate)):
        return f
    return type(f)(*new_children)


def conjuncts(f: Formula) -> tuple[Formula, ...]:
    """The top-level conjuncts of ``f``, left to right (``(f,)`` if it is no conjunction)."""
    return f.operands if isinstance(f, And) else (f,)


def disjuncts(f: Formula) -> tuple[Formula, ...]:
    """The top-level disjuncts of ``f``, left to right."""
    return f.operands if isinstance(f, Or) else (f,)


def conjoin(parts: Iterable[Formula]) -> Formula:
    """``parts[0] & parts[1] & ...`` (one flat chain); ``true`` for no parts."""
    parts = tuple(parts)
    return TRUE if not parts else parts[0] if len(parts) == 1 else And(*parts)


def disjoin(parts: Iterable[Formula]) -> Formula:
    """``parts[0] | parts[1] | ...`` (one flat chain); ``false`` for no parts."""
    parts = tuple(parts)
    return FALSE if not parts else parts[0] if len(parts) == 1 else Or(*parts)


def subformulas(f: Formula) -> Iterator[Formula]:
    """Every node of ``f`` in post-order (children before parents), duplicates included."""
    stack: list[tuple[Formula, bool]] = [(f, False)]
    while stack:
        node, expanded = stack.pop()
        if expanded or isinstance(node, (Const, Prop, Predicate)):
            yield node
            continue
        stack.append((node, True))
        stack.extend((child, False) for child in reversed(children(node)))


def atoms(f: Formula) -> tuple[Prop | Predicate, ...]:
    """The distinct propositions and predicates of ``f`` in order of first appearance."""
    seen: dict[Prop | Predicate, None] = {}
    for node in subformulas(f):
        if isinstance(node, (Prop, Predicate)):
            seen.setdefault(node, None)
    return tuple(seen)


def signals(f: Formula) -> tuple[str, ...]:
    """The names of the signals a trace must provide to evaluate ``f``."""
    names: dict[str, None] = {}
    for atom in atoms(f):
        for name in (atom.signals if isinstance(atom, Predicate) else (atom.name,)):
            names.setdefault(name, None)
    return tuple(names)


def size(f: Formula) -> int:
    """The number of nodes of ``f`` (a chain ``a & b & c`` is one node with three operands)."""
    return sum(1 for _ in subformulas(f))


def is_identifier(name: str) -> bool:
    """Whether ``name`` can be written bare (not a keyword, identifier characters only)."""
    from tlkit.syntax import KEYWORDS

    return bool(_IDENTIFIER.match(name)) and name not in KEYWORDS
