"""Formula nodes to text: tlkit's own syntax (:func:`to_text`) and Spot's (:func:`to_spot`).

``parse(to_text(f)) == f`` for every formula. :func:`to_spot` emits text for Spot's LTLf
front end (``spot.from_ltlf``): TLTL's strong next becomes ``X[!]``, ``p T q`` becomes
``F(p & X[!] F q)``, negation is pushed to the atoms here (Spot's own normal form treats
``X`` as self-dual, which is wrong on finite traces), and every atom gets a quoted,
clash-free proposition name, with the mapping kept.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from tlkit.formula import (
    CHAINS,
    Always,
    And,
    Const,
    Eventually,
    Formula,
    Iff,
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
    is_identifier,
)
from tlkit.normal import nnf
from tlkit.syntax import ATOM_LEVEL, PRECEDENCE, UNARY_LEVEL

__all__ = ["to_text", "format_number", "predicate_text", "SpotFormula", "to_spot", "spot_name"]

_UNARY_TEXT = {Not: "!", Next: "X ", WeakNext: "WX ", Eventually: "F ", Always: "G "}


def format_number(value: float) -> str:
    """The shortest text that reads back as the same float (``3`` for 3.0)."""
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def _name_text(name: str) -> str:
    return name if is_identifier(name) else f'"{name}"'


def predicate_text(p: Predicate) -> str:
    """``2*x - y <= 3`` for a predicate."""
    parts: list[str] = []
    for i, (coef, name) in enumerate(p.terms):
        magnitude = abs(coef)
        body = _name_text(name) if magnitude == 1 else f"{format_number(magnitude)}*{_name_text(name)}"
        if i == 0:
            parts.append(("-" if coef < 0 else "") + body)
        else:
            parts.append(("- " if coef < 0 else "+ ") + body)
    return f"{' '.join(parts)} {p.op} {format_number(p.bound)}"


def _level(f: Formula) -> int:
    if isinstance(f, (Const, Prop, Predicate)):
        return ATOM_LEVEL
    if type(f) in PRECEDENCE:
        return PRECEDENCE[type(f)][1]
    return UNARY_LEVEL


def to_text(f: Formula) -> str:
    """Print ``f`` in tlkit's syntax; ``parse(to_text(f)) == f``.

    Parentheses stand where the grammar needs them, and also around temporal operands of
    ``&``/``|`` and around predicates under an operator, which the eye needs.

    Example:
        >>> from tlkit import parse, to_text
        >>> to_text(parse("((F a)) & b U c & !(x<=2)"))
        'F a & (b U c) & !(x <= 2)'
    """
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Prop):
        return _name_text(f.name)
    if isinstance(f, Predicate):
        return predicate_text(f)
    kind = type(f)
    if kind in _UNARY_TEXT:
        arg = f.arg  # type: ignore[union-attr]
        inner = to_text(arg)
        if _level(arg) < UNARY_LEVEL or isinstance(arg, Predicate):  # "!(x <= 3)" reads better
            inner = f"({inner})"
        return _UNARY_TEXT[kind] + inner
    spelling, level, right_assoc = PRECEDENCE[kind]
    if isinstance(f, CHAINS):  # flat: no operand is a chain of its own kind
        texts = (_operand_text(operand, level, same_level_ok=False) for operand in f.operands)
        return f" {spelling} ".join(texts)
    left, right = f.left, f.right  # type: ignore[union-attr]
    left_text, right_text = to_text(left), to_text(right)
    if _needs_parens(left, level, same_level_ok=not right_assoc):
        left_text = f"({left_text})"
    if _needs_parens(right, level, same_level_ok=right_assoc):
        right_text = f"({right_text})"
    return f"{left_text} {spelling} {right_text}"


def _operand_text(child: Formula, level: int, same_level_ok: bool) -> str:
    text = to_text(child)
    return f"({text})" if _needs_parens(child, level, same_level_ok) else text


def _needs_parens(child: Formula, level: int, same_level_ok: bool) -> bool:
    child_level = _level(child)
    if child_level < level or (child_level == level and not same_level_ok):
        return True
    # Not needed by the grammar, but "a & (b U c)" and "(x <= 1) U b" read better.
    temporal = PRECEDENCE[Until][1]
    if level in (PRECEDENCE[And][1], PRECEDENCE[Or][1]) and child_level == temporal:
        return True
    return level == temporal and isinstance(child, Predicate)


@dataclass(frozen=True, slots=True)
class SpotFormula:
    """A formula in Spot's syntax with the table from Spot proposition names to atoms.

    Attributes:
        text: input for ``spot.from_ltlf`` (names always double-quoted).
        atoms: Spot proposition name -> the :class:`Prop` or :class:`Predicate` it stands for.
    """

    text: str
    atoms: Mapping[str, Prop | Predicate] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "atoms", MappingProxyType(dict(self.atoms)))


def _atom_names(f: Formula) -> dict[Prop | Predicate, str]:
    found = atoms(f)
    taken = {a.name for a in found if isinstance(a, Prop)}
    names: dict[Prop | Predicate, str] = {}
    counter = 0
    for atom in found:
        if isinstance(atom, Prop):
            names[atom] = atom.name
            continue
        while f"p{counter}" in taken:
            counter += 1
        names[atom] = f"p{counter}"
        taken.add(f"p{counter}")
    return names


def spot_name(name: str) -> str:
    r"""A proposition name as Spot's parser reads it: double-quoted, a backslash doubled.

    Spot reads ``\`` inside quotes as an escape (``"a\q"`` is ``aq`` to it); tlkit's names
    may hold any character but a double quote or a line break, a backslash included
    (:class:`tlkit.formula.Prop`), so the backslash is escaped and nothing else needs to be.

    Example:
        >>> print(spot_name(r"a\q"))
        "a\\q"
    """
    return '"' + name.replace("\\", "\\\\") + '"'


def to_spot(f: Formula) -> SpotFormula:
    """Translate ``f`` into Spot's LTLf syntax.

    Predicates become fresh propositions ``p0, p1, ...`` (skipping names the formula uses).

    Example:
        >>> from tlkit import parse, to_spot
        >>> s = to_spot(parse("!X a & (x <= 2) T b"))
        >>> s.text
        '(X !"a") & (F ("p0" & X[!] F "b"))'
        >>> dict(s.atoms)["p0"]
        Predicate(terms=((1.0, 'x'),), op='<=', bound=2.0)
    """
    names = _atom_names(f)
    return SpotFormula(_spot(nnf(f, keep_iff=True), names), {name: atom for atom, name in names.items()})


def _spot(f: Formula, names: Mapping[Prop | Predicate, str]) -> str:
    if isinstance(f, Const):
        return "1" if f.value else "0"
    if isinstance(f, (Prop, Predicate)):
        return spot_name(names[f])
    if isinstance(f, Not):  # nnf leaves negation on atoms only
        return "!" + _spot(f.arg, names)
    if isinstance(f, Next):
        return f"X[!] {_group(f.arg, names)}"
    if isinstance(f, WeakNext):
        return f"X {_group(f.arg, names)}"
    if isinstance(f, Eventually):
        return f"F {_group(f.arg, names)}"
    if isinstance(f, Always):
        return f"G {_group(f.arg, names)}"
    if isinstance(f, Then):
        return f"F ({_group(f.left, names)} & X[!] F {_group(f.right, names)})"
    spelling = {And: "&", Or: "|", Iff: "<->", Until: "U", Release: "R"}[type(f)]
    if isinstance(f, CHAINS):  # one flat chain for Spot too: its parser builds n-ary nodes
        return f" {spelling} ".join(_group(operand, names) for operand in f.operands)
    return f"{_group(f.left, names)} {spelling} {_group(f.right, names)}"


def _group(f: Formula, names: Mapping[Prop | Predicate, str]) -> str:
    text = _spot(f, names)
    if isinstance(f, (Const, Prop, Predicate)) or (isinstance(f, Not)):
        return text
    return f"({text})"
