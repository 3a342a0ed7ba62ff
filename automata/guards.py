"""Edge guards: sets of valuations, their readable sum-of-products form, and back.

A *valuation* of ``P`` propositions is an integer ``v`` in ``[0, 2**P)`` whose bit ``i`` is
set iff proposition ``i`` holds. A *cube* is a pair ``(mask, value)`` of such integers: the
valuations ``v`` with ``v & mask == value`` (the conjunction of one literal per set bit of
``mask``). A guard is a set of valuations; :func:`guard_cubes` gives it as an irredundant
sum of products (Minato-Morreale ISOP, the algorithm behind Spot's ``bdd_to_formula``)
over the propositions it depends on, so the printed guard is a function of the set alone,
whichever pipeline produced it.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import numpy as np

from tlkit.errors import InvalidAutomatonError
from tlkit.formula import FALSE, TRUE, And, Const, Formula, Iff, Implies, Not, Or, Prop, conjoin, disjoin, is_identifier

__all__ = [
    "Cube",
    "valuation_order",
    "valuation_rank",
    "support",
    "guard_cubes",
    "cubes_formula",
    "cubes_text",
    "shown_names",
    "parse_sop",
    "row_guards",
    "evaluate_guard",
    "formula_cubes",
    "cube_valuations",
]

Cube = tuple[int, int]


def valuation_order(n_props: int) -> np.ndarray:
    """All valuations sorted fewest-true first, then by the propositions' order.

    This is the order in which states are discovered when they are numbered: for
    ``F a & F b & F c`` the initial state's successors come in the order a, b, c, ab, ac,
    bc, abc, which is the numbering of the paper's Fig. 4.
    """
    return np.argsort(valuation_rank(n_props))


@functools.lru_cache(maxsize=4)
def valuation_rank(n_props: int) -> np.ndarray:
    """Each valuation's position key in :func:`valuation_order` (distinct int64s, read-only):
    the number of true propositions, then, for equal counts, the set whose lowest differing
    proposition is true first, which is the larger bit-reversed integer."""
    v = np.arange(1 << n_props, dtype=np.int64)
    count = np.zeros_like(v)
    reverse = np.zeros_like(v)
    for i in range(n_props):
        bit = (v >> i) & 1
        count += bit
        reverse |= bit << (n_props - 1 - i)
    rank = (count << n_props) | (((1 << n_props) - 1) - reverse)
    rank.setflags(write=False)
    return rank


def support(member: np.ndarray) -> tuple[int, ...]:
    """The propositions a guard (boolean array over valuations) depends on."""
    n_props = int(member.size).bit_length() - 1
    used = []
    for i in range(n_props):
        halves = member.reshape(-1, 2, 1 << i)
        if not np.array_equal(halves[:, 0, :], halves[:, 1, :]):
            used.append(i)
    return tuple(used)


def guard_cubes(member: np.ndarray) -> list[Cube]:
    """An irredundant sum of products for the valuations where ``member`` is true.

    Args:
        member: boolean array of length ``2**P``, indexed by valuation.

    Returns:
        Cubes over the ``P`` propositions; ``[]`` for the empty set, ``[(0, 0)]`` for all.
    """
    if not member.any():
        return []
    if member.all():
        return [(0, 0)]
    used = support(member)
    local = np.arange(1 << len(used), dtype=np.int64)
    index = np.zeros_like(local)
    for k, var in enumerate(used):
        index |= ((local >> k) & 1) << var
    packed = np.packbits(member[index].astype(np.uint8), bitorder="little")
    truth = int.from_bytes(packed.tobytes(), "little")
    cubes, _ = _isop(truth, truth, len(used), {})
    return [(_spread(m, used), _spread(v, used)) for m, v in cubes]


def _spread(bits: int, used: tuple[int, ...]) -> int:
    out = 0
    for k, var in enumerate(used):
        if bits >> k & 1:
            out |= 1 << var
    return out


def _isop(lower: int, upper: int, n: int, memo: dict) -> tuple[tuple[Cube, ...], int]:
    """Minato-Morreale: cubes C with lower <= C <= upper, and C's truth table.

    Truth tables are integers over ``2**n`` bits; the top variable ``n - 1`` splits a
    table into its low half (variable false) and high half (variable true).
    """
    if lower == 0:
        return (), 0
    full = (1 << (1 << n)) - 1
    if upper == full:
        return ((0, 0),), full
    key = (lower, upper, n)
    if key in memo:
        return memo[key]
    half = 1 << (n - 1)
    low = (1 << half) - 1
    bit = 1 << (n - 1)
    l0, l1, u0, u1 = lower & low, lower >> half, upper & low, upper >> half
    c0, r0 = _isop(l0 & ~u1 & low, u0, n - 1, memo)
    c1, r1 = _isop(l1 & ~u0 & low, u1, n - 1, memo)
    rest = ((l0 & ~r0) | (l1 & ~r1)) & low
    cs, rs = _isop(rest, u0 & u1, n - 1, memo)
    cubes = tuple((m | bit, v) for m, v in c0) + tuple((m | bit, v | bit) for m, v in c1) + cs
    result = cubes, (r0 | rs) | ((r1 | rs) << half)
    memo[key] = result
    return result


def _cube_key(cube: Cube) -> tuple:
    mask, value = cube
    literals = [(i, 0 if value >> i & 1 else 1) for i in range(mask.bit_length()) if mask >> i & 1]
    return (len(literals), literals)


def cubes_formula(cubes: Sequence[Cube], names: Sequence[str]) -> Formula:
    """A sum of products as a formula over ``Prop(names[i])``, literals in proposition order.

    Example:
        >>> from tlkit import to_text
        >>> to_text(cubes_formula([(0b11, 0b01), (0b100, 0b100)], ["a", "b", "c"]))
        'c | a & !b'
    """
    if not cubes:
        return FALSE
    terms = []
    for mask, value in sorted(cubes, key=_cube_key):
        literals = [
            Prop(names[i]) if value >> i & 1 else Not(Prop(names[i]))
            for i in range(mask.bit_length())
            if mask >> i & 1
        ]
        terms.append(conjoin(literals))
    return disjoin(terms)


def cubes_text(cubes: Sequence[Cube], names: Sequence[str], *, shown: Sequence[str] | None = None) -> str:
    """``to_text(cubes_formula(cubes, names))``, without building the formula.

    Args:
        cubes: the sum of products.
        names: proposition names by bit.
        shown: the names as printed (quoted where needed); pass
            :func:`shown_names` once when printing many guards.

    Example:
        >>> cubes_text([(0b11, 0b01), (0b100, 0b100)], ["a", "b", "c"])
        'c | a & !b'
    """
    if not cubes:
        return "false"
    shown = shown_names(names) if shown is None else shown
    terms = []
    for mask, value in (cubes if len(cubes) == 1 else sorted(cubes, key=_cube_key)):
        literals = [
            shown[i] if value >> i & 1 else "!" + shown[i] for i in range(mask.bit_length()) if mask >> i & 1
        ]
        terms.append(" & ".join(literals) if literals else "true")
    return " | ".join(terms)


def shown_names(names: Sequence[str]) -> list[str]:
    """Proposition names as tlkit prints them (quoted unless a plain identifier)."""
    return [name if is_identifier(name) else f'"{name}"' for name in names]


def parse_sop(
    text: str, index: Mapping[str, int], literals: dict[str, tuple[Formula, int, bool]] | None = None
) -> tuple[Formula, list[Cube]] | None:
    """Parse a guard written as ``l & l | l & l ...`` (literals ``a`` / ``!a``) quickly.

    Returns the same formula :func:`tlkit.parse` would, with its cubes, or None when the
    text has any other shape (the caller then uses the full parser).

    Args:
        text: the guard.
        index: proposition name -> bit.
        literals: a dictionary kept across calls (one per automaton) in which each
            literal's formula is built and checked once, not once per guard.
    """
    if text in ("true", "false"):
        return (TRUE, [(0, 0)]) if text == "true" else (FALSE, [])
    literals = {} if literals is None else literals
    terms: list[Formula] = []
    cubes: list[Cube] = []
    for term_text in text.split(" | "):
        parts: list[Formula] = []
        mask = value = 0
        empty = False
        for literal_text in term_text.split(" & "):
            known = literals.get(literal_text)
            if known is None:
                known = _literal(literal_text, index)
                if known is None:
                    return None
                literals[literal_text] = known
            literal, bit, positive = known
            parts.append(literal)
            empty |= bool(mask & bit) and bool(value & bit) != positive
            mask, value = mask | bit, value | (bit if positive else 0)
        terms.append(conjoin(parts))  # one flat chain, built once
        if not empty:
            cubes.append((mask, value))
    return disjoin(terms), cubes


def _literal(text: str, index: Mapping[str, int]) -> tuple[Formula, int, bool] | None:
    positive = not text.startswith("!")
    name = text if positive else text[1:]
    if name not in index or not is_identifier(name):
        return None
    return (Prop(name) if positive else Not(Prop(name))), 1 << index[name], positive


def cube_valuations(cube: Cube, n_props: int) -> np.ndarray:
    """Every valuation of ``n_props`` propositions in ``cube``, ascending."""
    mask, value = cube
    free = [i for i in range(n_props) if not mask >> i & 1]
    local = np.arange(1 << len(free), dtype=np.int64)
    out = np.full(local.shape, value, dtype=np.int64)
    for k, var in enumerate(free):
        out |= ((local >> k) & 1) << var
    return out


def formula_cubes(f: Formula, index: Mapping[str, int]) -> list[Cube] | None:
    """The cubes of ``f`` if it is written as a sum of products of literals, else None."""
    cubes = []
    for term in _flatten(f, Or):
        if term == FALSE:
            continue
        mask = value = 0
        for literal in _flatten(term, And):
            if literal == TRUE:
                continue
            positive = isinstance(literal, Prop)
            atom = literal if positive else getattr(literal, "arg", None)
            if not isinstance(literal, (Prop, Not)) or not isinstance(atom, Prop) or atom.name not in index:
                return None
            bit = 1 << index[atom.name]
            if mask & bit and bool(value & bit) != positive:
                mask = -1  # a contradiction: the term is empty
                break
            mask |= bit
            value |= bit if positive else 0
        if mask != -1:
            cubes.append((mask, value))
    return cubes


def _flatten(f: Formula, kind: type[And | Or]) -> list[Formula]:
    out, stack = [], [f]
    while stack:
        node = stack.pop()
        if isinstance(node, kind):
            stack.extend((node.right, node.left))
        else:
            out.append(node)
    return out


def evaluate_guard(f: Formula, index: Mapping[str, int], n_props: int, where: str) -> np.ndarray:
    """The valuations (boolean array of length ``2**n_props``) where guard ``f`` holds.

    Raises:
        InvalidAutomatonError: ``f`` uses a temporal operator, a predicate or an unknown
            proposition (``where`` names the field in the message).
    """
    v = np.arange(1 << n_props, dtype=np.int64)

    def walk(node: Formula) -> np.ndarray:
        if isinstance(node, Const):
            return np.full(v.shape, node.value)
        if isinstance(node, Prop):
            if node.name not in index:
                raise InvalidAutomatonError(f"{where}: unknown proposition {node.name!r}")
            return ((v >> index[node.name]) & 1).astype(bool)
        if isinstance(node, Not):
            return ~walk(node.arg)
        if isinstance(node, (And, Or, Implies, Iff)):
            left, right = walk(node.left), walk(node.right)
            if isinstance(node, And):
                return left & right
            if isinstance(node, Or):
                return left | right
            return (~left | right) if isinstance(node, Implies) else (left == right)
        raise InvalidAutomatonError(
            f"{where}: a guard is a Boolean combination of proposition names, found {type(node).__name__}"
        )

    return walk(f)


def row_guards(rows: np.ndarray) -> list[list[tuple[int, list[Cube]]]]:
    """For each row (a state's next state per valuation), its targets and their guards.

    Guards that are single cubes (most of them) are recognized for all rows at once; only
    the others go through :func:`guard_cubes`.

    Returns:
        Per row, ``(target, cubes)`` pairs in increasing target order.
    """
    n_rows, width = rows.shape
    n_props = width.bit_length() - 1
    full = width - 1
    valuations = np.arange(width, dtype=np.int64)
    key = rows + np.arange(n_rows, dtype=np.int64)[:, None] * (int(rows.max(initial=0)) + 1)
    flat = key.reshape(-1)
    order = np.argsort(flat, kind="stable")
    starts = np.flatnonzero(np.r_[True, flat[order][1:] != flat[order][:-1]])
    members = np.tile(valuations, n_rows)[order]
    both = np.bitwise_and.reduceat(members, starts)
    either = np.bitwise_or.reduceat(members, starts)
    counts = np.diff(np.r_[starts, flat.size])
    fixed = ~(both ^ either) & full
    free = n_props - _popcount(fixed)
    is_cube = counts == (1 << free)
    owner = (order[starts] // width).tolist()
    target = rows.reshape(-1)[order[starts]].tolist()
    fixed_list, both_list, cube_list = fixed.tolist(), both.tolist(), is_cube.tolist()
    out: list[list[tuple[int, list[Cube]]]] = [[] for _ in range(n_rows)]
    for k, row in enumerate(owner):
        if cube_list[k]:
            cubes = [(fixed_list[k], both_list[k])]
        else:
            cubes = guard_cubes(rows[row] == target[k])
        out[row].append((target[k], cubes))
    return out


def _popcount(x: np.ndarray) -> np.ndarray:
    count = np.zeros_like(x)
    x = x.copy()
    while x.any():
        count += x & 1
        x >>= 1
    return count
