"""Normal forms and syntactic classes: negation normal form and syntactic co-safety.

On finite traces negation swaps strong and weak next (``!X p == WX !p``) and until with
release (``!(p U q) == !p R !q``); ``!(p T q) == G(!p | WX G !q)``.
"""

from __future__ import annotations

from tlkit.formula import (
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
    subformulas,
)

__all__ = ["nnf", "is_nnf", "is_cosafe"]

def nnf(f: Formula, *, keep_iff: bool = False) -> Formula:
    """The negation normal form of ``f``: negation on atoms only, no ``->`` or ``<->``.

    The result may contain ``WX``, ``G`` and ``R`` (duals of ``X``, ``F`` and ``U``), and
    is equivalent to ``f`` on every non-empty finite trace.

    Args:
        f: the formula.
        keep_iff: keep ``<->`` (with ``!(p <-> q)`` as ``p <-> !q``) instead of expanding
            it; each expansion copies both operands twice, so nested ``<->`` grow 4x per level.

    Example:
        >>> from tlkit import parse, to_text
        >>> to_text(nnf(parse("!(a U X b)")))
        '!a R WX !b'
    """
    return _nnf(f, False, keep_iff)


def _nnf(f: Formula, negate: bool, keep_iff: bool = False) -> Formula:
    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, (Prop, Predicate)):
        return Not(f) if negate else f
    if isinstance(f, Not):
        return _nnf(f.arg, not negate, keep_iff)
    if isinstance(f, (Next, WeakNext)):
        dual: type[Next | WeakNext] = (WeakNext if type(f) is Next else Next) if negate else type(f)
        return dual(_nnf(f.arg, negate, keep_iff))
    if isinstance(f, (Eventually, Always)):
        temporal: type[Eventually | Always] = (Always if type(f) is Eventually else Eventually) if negate else type(f)
        return temporal(_nnf(f.arg, negate, keep_iff))
    if isinstance(f, (And, Or)):
        chain: type[And | Or] = (Or if type(f) is And else And) if negate else type(f)
        return chain(*(_nnf(operand, negate, keep_iff) for operand in f.operands))
    if isinstance(f, (Until, Release)):
        binary: type[Until | Release] = (Release if type(f) is Until else Until) if negate else type(f)
        return binary(_nnf(f.left, negate, keep_iff), _nnf(f.right, negate, keep_iff))
    if isinstance(f, Implies):
        return _nnf(Or(Not(f.left), f.right), negate, keep_iff)
    if isinstance(f, Iff) and keep_iff:
        return Iff(_nnf(f.left, False, True), _nnf(f.right, negate, True))
    if isinstance(f, Iff):
        both = And(f.left, f.right)
        neither = And(Not(f.left), Not(f.right))
        return _nnf(Or(both, neither), negate, keep_iff)
    if isinstance(f, Then):
        if not negate:
            return Then(_nnf(f.left, False, keep_iff), _nnf(f.right, False, keep_iff))
        return Always(Or(_nnf(f.left, True, keep_iff), WeakNext(Always(_nnf(f.right, True, keep_iff)))))
    raise TypeError(f"not a formula node: {f!r}")


def is_nnf(f: Formula) -> bool:
    """Whether negation in ``f`` stands on atoms only and ``->``/``<->`` are absent."""
    for node in subformulas(f):
        if isinstance(node, (Implies, Iff)):
            return False
        if isinstance(node, Not) and not isinstance(node.arg, (Prop, Predicate)):
            return False
    return True


def is_cosafe(f: Formula) -> bool:
    """Whether ``f`` is syntactically co-safe (scTLTL).

    That is: its negation normal form uses only ``X``, ``F``, ``U``, ``T``, ``&``, ``|``,
    constants and (negated) atoms. Such a formula's bad prefixes are irrelevant: once a
    trace prefix satisfies it, every extension does, so an episode may stop on acceptance.

    Example:
        >>> from tlkit import parse
        >>> is_cosafe(parse("G a -> F b")), is_cosafe(parse("G a"))
        (True, False)
    """
    return _cosafe(f, False, {})


def _cosafe(f: Formula, negate: bool, seen: dict[tuple[Formula, bool], bool]) -> bool:
    """Whether the negation normal form of ``f`` (of ``!f`` if ``negate``) is co-safe.

    Decided on ``f`` itself, memoized per (node, polarity), so that nested ``<->`` (which
    the normal form would copy 4x per level) cost linear time.
    """
    key = (f, negate)
    if key not in seen:
        seen[key] = _cosafe_node(f, negate, seen)
    return seen[key]


def _cosafe_node(f: Formula, negate: bool, seen: dict[tuple[Formula, bool], bool]) -> bool:
    if isinstance(f, (Const, Prop, Predicate)):
        return True
    if isinstance(f, Not):
        return _cosafe(f.arg, not negate, seen)
    # Operators whose normal form is co-safe in one polarity only: (positive, negated).
    one_sided = {Next: (True, False), WeakNext: (False, True), Eventually: (True, False),
                 Always: (False, True), Until: (True, False), Release: (False, True), Then: (True, False)}
    if type(f) in one_sided:
        if not one_sided[type(f)][negate]:
            return False
        children = (f.arg,) if isinstance(f, (Next, WeakNext, Eventually, Always)) else (f.left, f.right)
        return all(_cosafe(child, negate, seen) for child in children)
    if isinstance(f, (And, Or)):
        return all(_cosafe(operand, negate, seen) for operand in f.operands)
    if isinstance(f, Implies):
        return _cosafe(f.left, not negate, seen) and _cosafe(f.right, negate, seen)
    if isinstance(f, Iff):  # (p & q) | (!p & !q), either polarity: every operand both ways
        return all(_cosafe(child, polarity, seen) for child in (f.left, f.right) for polarity in (False, True))
    raise TypeError(f"not a formula node: {f!r}")


