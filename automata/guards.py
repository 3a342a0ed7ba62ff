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
from dataclasses import dataclass

import numpy as np

from automata.delta import spread_index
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
    "EdgeCubes",
    "LetterClasses",
    "edge_cubes",
    "cube_texts",
    "guard_columns",
    "guard_texts",
    "join_columns",
    "int_texts",
    "popcount",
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
    packed = np.packbits(member[spread_index(used)].astype(np.uint8), bitorder="little")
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
    out = np.array([value & mask], dtype=np.int64)
    for var in range(n_props):  # doubling: 2**free entries written in all, not free x 2**free
        if not mask >> var & 1:
            out = np.concatenate([out, out | (1 << var)])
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
    free = n_props - popcount(fixed)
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


def popcount(x: np.ndarray) -> np.ndarray:
    """The number of set bits of each (non-negative) integer."""
    count = np.zeros_like(x)
    x = x.copy()
    while x.any():
        count += x & 1
        x >>= 1
    return count


@dataclass(frozen=True, slots=True, eq=False)
class EdgeCubes:
    """Every edge of an automaton and its guard's cubes, as arrays (no object per edge).

    Edges are sorted by source then target, one per connected pair; edge ``e``'s guard is
    the sum of cubes ``start[e]:start[e + 1]``, in :func:`cubes_text`'s order (an
    irredundant sum of products when made by :func:`edge_cubes`).

    Attributes:
        source, target: ``(n_edges,)`` int64.
        start: ``(n_edges + 1,)`` int64 offsets into the cube arrays.
        mask, value: ``(n_cubes,)`` int64; cube ``k`` holds on valuations ``v & mask == value``.
    """

    source: np.ndarray
    target: np.ndarray
    start: np.ndarray
    mask: np.ndarray
    value: np.ndarray

    @property
    def n_edges(self) -> int:
        return int(self.source.size)

    @property
    def cube_edge(self) -> np.ndarray:
        """The edge of each cube."""
        return np.repeat(np.arange(self.n_edges, dtype=np.int64), np.diff(self.start))

    def single(self) -> bool:
        """Whether every guard is one cube."""
        return int(self.start[-1]) == self.n_edges

    def cubes(self, edge: int) -> list[Cube]:
        lo, hi = int(self.start[edge]), int(self.start[edge + 1])
        return list(zip(self.mask[lo:hi].tolist(), self.value[lo:hi].tolist(), strict=True))

    @staticmethod
    def concatenate(parts: Sequence[EdgeCubes]) -> EdgeCubes:
        if not parts:
            empty = np.zeros(0, dtype=np.int64)
            return EdgeCubes(empty, empty, np.zeros(1, dtype=np.int64), empty, empty)
        offsets = np.cumsum([0] + [int(p.start[-1]) for p in parts[:-1]])
        total = np.array([sum(int(p.start[-1]) for p in parts)], dtype=np.int64)
        start = np.concatenate([p.start[:-1] + o for p, o in zip(parts, offsets, strict=True)] + [total])
        source, target, mask, value = (np.concatenate([getattr(p, f) for p in parts])
                                       for f in ("source", "target", "mask", "value"))
        return EdgeCubes(source, target, start, mask, value)


@dataclass(frozen=True, slots=True, eq=False)
class LetterClasses:
    """Letters (classes of valuations that no guard tells apart) and what edges need of them.

    Attributes:
        letters: ``(2**n_props,)`` the letter of each valuation; every letter occurs.
        both, either: per letter, the AND and the OR of its valuations.
        size: per letter, its number of valuations.
        pairs: per proposition ``i``, the distinct pairs ``(a, b)`` of letters of two
            valuations that differ in bit ``i`` only, as two arrays.
    """

    letters: np.ndarray
    both: np.ndarray
    either: np.ndarray
    size: np.ndarray
    pairs: tuple[tuple[np.ndarray, np.ndarray], ...]

    @property
    def n_props(self) -> int:
        return int(self.letters.size).bit_length() - 1

    @staticmethod
    def of(letters: np.ndarray | None, n_props: int) -> LetterClasses:
        """The classes of ``letters`` (None: every valuation its own letter)."""
        v = np.arange(1 << n_props, dtype=np.int64)
        if letters is None:
            pairs = tuple((v[v >> i & 1 == 0], v[v >> i & 1 == 0] | 1 << i) for i in range(n_props))
            return LetterClasses(v, v, v, np.ones_like(v), pairs)
        letters = np.asarray(letters, dtype=np.int64)
        count = int(letters.max(initial=0)) + 1
        if n_props >= COMPILED_LETTERS_FROM and count * count <= MAX_PAIR_TABLE:
            both, either, size, codes, starts = _compiled(_letter_classes_python)(letters, count, n_props)
            split = np.split(codes, starts[1:-1])
            return LetterClasses(letters, both, either, size, tuple((c // count, c % count) for c in split))
        small = letters.astype(np.uint16) if count <= 1 << 16 else letters  # numpy sorts 16 bits by radix
        order = np.argsort(small, kind="stable")
        starts = np.flatnonzero(np.r_[True, small[order][1:] != small[order][:-1]])
        both = np.bitwise_and.reduceat(order, starts)
        either = np.bitwise_or.reduceat(order, starts)
        size = np.diff(np.r_[starts, v.size])
        found = []
        for i in range(n_props):
            halves = letters.reshape(-1, 2, 1 << i)
            a, b = halves[:, 0, :], halves[:, 1, :]
            differ = a != b
            a, b = a[differ], b[differ]
            codes = np.minimum(a, b) * count + np.maximum(a, b)
            if count * count <= 8 * codes.size:  # a table of every pair is smaller than a sort
                seen = np.zeros(count * count, dtype=bool)
                seen[codes] = True
                codes = np.flatnonzero(seen)
            else:
                codes = np.unique(codes)
            found.append((codes // count, codes % count))
        return LetterClasses(letters, both, either, size, tuple(found))


def edge_cubes(rows: np.ndarray, first_state: int = 0, classes: LetterClasses | None = None) -> EdgeCubes:
    """The edges of consecutive states ``first_state, first_state + 1, ...`` given their rows,
    guards as irredundant sums of products.

    Args:
        rows: next state per valuation, or per letter of ``classes``.
        classes: the letters the rows are over (None: rows over all valuations).

    Vectorized: the single-cube guards (most of them) are recognized for all rows at once,
    with no Python object per edge, from the letters' AND, OR and sizes; only the others
    get their support (from the letter pairs each proposition separates) and an ISOP over
    it, so no step costs ``2**n_props`` per edge.
    """
    n_rows, width = rows.shape
    if classes is None:
        classes = _identity_classes(width.bit_length() - 1)
    n_props = classes.n_props
    full = (1 << n_props) - 1
    key = rows + np.arange(n_rows, dtype=np.int64)[:, None] * (int(rows.max(initial=0)) + 1)
    flat = key.reshape(-1)
    order = np.argsort(flat)
    ordered = flat[order]
    starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
    letter = order % width
    both = np.bitwise_and.reduceat(classes.both[letter], starts)
    either = np.bitwise_or.reduceat(classes.either[letter], starts)
    counts = np.add.reduceat(classes.size[letter], starts)
    fixed = ~(both ^ either) & full
    is_cube = counts == (np.int64(1) << (n_props - popcount(fixed)))
    owner = order[starts] // width
    target = rows.reshape(-1)[order[starts]]
    n_cubes = np.ones(starts.size, dtype=np.int64)
    mask, value = fixed, both
    others = np.flatnonzero(~is_cube)
    if others.size:
        counts, other_mask, other_value = _other_guards(rows, owner[others], target[others], classes)
        n_cubes[others] = counts
        start = np.r_[0, np.cumsum(n_cubes)]
        mask, value = np.repeat(fixed, n_cubes), np.repeat(both, n_cubes)
        where = np.repeat(start[others] - np.r_[0, np.cumsum(counts)[:-1]], counts) + np.arange(int(counts.sum()))
        mask[where], value[where] = other_mask, other_value
    return EdgeCubes(owner + first_state, target, np.r_[0, np.cumsum(n_cubes)].astype(np.int64), mask, value)


@functools.lru_cache(maxsize=4)
def _identity_classes(n_props: int) -> LetterClasses:
    return LetterClasses.of(None, n_props)


def _other_guards(rows: np.ndarray, owners: np.ndarray, targets: np.ndarray, classes: LetterClasses,
                  compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The irredundant sums of products of the guards that are not one cube: per guard its
    number of cubes, and the cubes, each guard's in :func:`cubes_text`'s order.

    Each guard's ISOP is taken over its own support (from the letter pairs each proposition
    separates, for all rows at once); many guards, or large supports, go through the
    compiled twin of :func:`_isop` (:func:`_isops_python`), a few small ones through
    :func:`_isop` itself (``compiled``: which one, None to decide by the work).
    """
    if compiled is None:
        compiled = owners.size * ((1 << classes.n_props) + 1024) > COMPILED_FROM
    if compiled:
        letters = classes.letters
        pair_start = np.r_[0, np.cumsum([a.size for a, _ in classes.pairs])].astype(np.int64)
        pair_a = np.concatenate([a for a, _ in classes.pairs] + [np.zeros(0, dtype=np.int64)])
        pair_b = np.concatenate([b for _, b in classes.pairs] + [np.zeros(0, dtype=np.int64)])
        out_mask = np.zeros(max(_MIN_CAPACITY, _CUBES_PER_GUARD * owners.size), dtype=np.int64)
        out_value, out_edge = np.zeros_like(out_mask), np.zeros_like(out_mask)
        kernel, table = _compiled_isops(), np.ascontiguousarray(rows, dtype=np.int64)
        edge = total = 0
        while True:
            edge, total = kernel(table, owners, targets, letters, pair_a, pair_b, pair_start, classes.n_props,
                                 out_mask, out_value, out_edge, edge, total)
            if edge == owners.size:
                break
            out_mask, out_value, out_edge = (np.r_[x, np.zeros(3 * x.size, dtype=x.dtype)]
                                             for x in (out_mask, out_value, out_edge))
        out_mask, out_value, out_edge = out_mask[:total], out_value[:total], out_edge[:total]
        counts = np.bincount(out_edge, minlength=owners.size)
    else:
        support = _supports(rows, owners, targets, classes)
        found: list[list[Cube]] = []
        n_props = classes.n_props
        current, full = -1, np.zeros(0)
        for row, target, bits in zip(owners.tolist(), targets.tolist(), support.tolist(), strict=True):
            if row != current:  # owners come in order: one row over all valuations at a time
                current = row
                full = rows[row][classes.letters].reshape((2,) * n_props)  # axis 0 is the last proposition
            used = tuple(i for i in range(n_props) if bits >> i & 1)
            # the valuations with every other proposition false, as a view: 2**len(used) entries copied
            member = (full[tuple(slice(None) if b in used else 0 for b in reversed(range(n_props)))] == target)
            packed = np.packbits(member.reshape(-1).astype(np.uint8), bitorder="little")
            truth = int.from_bytes(packed.tobytes(), "little")
            cubes, _ = _isop(truth, truth, len(used), {})
            found.append([(_spread(m, used), _spread(v, used)) for m, v in cubes])
        counts = np.array([len(c) for c in found], dtype=np.int64)
        out_mask = np.array([m for c in found for m, _ in c], dtype=np.int64)
        out_value = np.array([v for c in found for _, v in c], dtype=np.int64)
        out_edge = np.repeat(np.arange(owners.size), counts)
    order = _text_order(out_edge, out_mask, out_value, classes.n_props)
    return counts, out_mask[order], out_value[order]


def _supports(rows: np.ndarray, owners: np.ndarray, targets: np.ndarray, classes: LetterClasses) -> np.ndarray:
    """Per guard (``owners[e]``'s valuations to ``targets[e]``, in increasing (owner, target)
    order), the bit mask of the propositions it depends on: bit ``i`` when two letters that
    some pair of valuations differing in bit ``i`` only falls into lead one to the target
    and the other elsewhere."""
    distinct = np.unique(owners)
    sub = rows[distinct]
    span = int(rows.max(initial=0)) + 1
    keys = owners * span + targets
    support = np.zeros(owners.size, dtype=np.int64)
    for i, (a, b) in enumerate(classes.pairs):
        x, y = sub[:, a], sub[:, b]
        differ = x != y
        where, _ = np.nonzero(differ)
        if not where.size:
            continue
        row = distinct[where]
        found = np.unique(np.r_[row * span + x[differ], row * span + y[differ]])
        at = np.searchsorted(keys, found)
        hit = at < keys.size
        hit[hit] = keys[at[hit]] == found[hit]
        support[at[hit]] |= np.int64(1) << i
    return support


def _text_order(edge: np.ndarray, mask: np.ndarray, value: np.ndarray, n_props: int) -> np.ndarray:
    """The order that sorts the cubes of each edge as :func:`cubes_text` prints them
    (:func:`_cube_key`: fewer literals first, then by their propositions and signs in order)."""
    count = np.zeros(mask.size, dtype=np.int64)  # literals so far: the column of the next one
    literals = np.zeros((mask.size, max(n_props, 1)), dtype=np.int16)
    for i in range(n_props):
        has = np.flatnonzero(mask >> i & 1)
        literals[has, count[has]] = 2 * i + 1 - (value[has] >> i & 1)
        count[has] += 1
    keys = np.vstack([literals.T[::-1], count[None, :], edge[None, :]])  # lexsort: the last key first
    return np.lexsort(keys)


# -- the ISOPs of many guards at once, compiled ---------------------------------------------
#: Above this much work (the guards times the valuations, plus a constant per guard),
#: :func:`_other_guards` uses the compiled twin of the ISOP (numba) instead of
#: :func:`_isop`; below it, the import and start-up of numba cost more than they save.
COMPILED_FROM = 1 << 22
#: From this many propositions (2**17 valuations), :meth:`LetterClasses.of` uses its compiled
#: twin (:func:`_letter_classes_python`) when a table of every pair of letters fits
#: :data:`MAX_PAIR_TABLE` entries: numpy's passes over every valuation, one per
#: proposition, then take longer than importing numba.
COMPILED_LETTERS_FROM = 17
MAX_PAIR_TABLE = 1 << 26
#: The ISOP kernel's first output arrays (grown fourfold while too short).
_MIN_CAPACITY, _CUBES_PER_GUARD = 1 << 14, 64


def _compiled(function):
    """The numba version of a kernel of this module (:func:`tlkit.jit.compiled`: compiled once per process,
    cached on disk, numba imported only when there is much work)."""
    from tlkit.jit import compiled

    return compiled(function)


def _compiled_isops():
    return _compiled(_isops_python)


def _letter_classes_python(letters, count, n_props):  # pragma: no cover - compiled by numba
    """:meth:`LetterClasses.of`'s ``both``, ``either`` and ``size``, and its pairs as codes
    ``a * count + b`` (``a < b``), sorted, proposition ``i``'s at ``starts[i]:starts[i + 1]``:
    one pass over the valuations, and one per proposition, marking pairs in a table."""
    both = np.full(count, -1, dtype=np.int64)
    either = np.zeros(count, dtype=np.int64)
    size = np.zeros(count, dtype=np.int64)
    for v in range(letters.size):
        letter = letters[v]
        both[letter] &= v
        either[letter] |= v
        size[letter] += 1
    seen = np.zeros(count * count, dtype=np.bool_)
    found = np.zeros(min(count * count, max(letters.size >> 1, 1)), dtype=np.int64)  # one proposition's pairs
    codes = np.zeros(0, dtype=np.int64)
    starts = np.zeros(n_props + 1, dtype=np.int64)
    for i in range(n_props):
        bit = 1 << i
        m = 0
        for v in range(letters.size):
            if v & bit:
                continue
            a, b = letters[v], letters[v | bit]
            if a != b:
                code = a * count + b if a < b else b * count + a
                if not seen[code]:
                    seen[code] = True
                    found[m] = code
                    m += 1
        mine = np.sort(found[:m])
        for k in range(m):
            seen[mine[k]] = False
        codes = np.concatenate((codes, mine))
        starts[i + 1] = codes.size
    return both, either, size, codes, starts


def _isops_python(rows, owners, targets, letters, pair_a, pair_b, pair_start, n_props, out_mask, out_value,
                  out_edge, first_edge, first_position):  # pragma: no cover - compiled by numba
    """The irredundant sums of products of many guards: guard ``e`` is the valuations ``v``
    with ``rows[owners[e], letters[v]] == targets[e]`` (owners in increasing order). Its
    cubes, over the original propositions, go to ``out_mask``/``out_value`` with ``e`` in
    ``out_edge`` (in Minato-Morreale's order, unsorted), from guard ``first_edge`` (a row's
    first) and position ``first_position`` on. Returns ``(e, position)``: where it stopped;
    ``e < owners.size`` when the arrays are too short for the cubes of the row of guard
    ``e``, so that the caller continues from there with longer ones.

    The same steps as :func:`_isop` (the reference, replayed against this in the tests): the
    supports of a row's guards from the letter pairs ``pair_a[p], pair_b[p]`` that
    proposition ``i`` separates (``pair_start[i] <= p < pair_start[i + 1]``), as
    :func:`_supports` finds them; the row's target on the valuations that spread each
    distinct support (every other proposition false), read once per support, which writes the
    truth tables of all the row's guards of that support at once (bit ``j`` for the valuation
    spreading ``j``); then the recursion on the top variable with one frame per level held in arrays,
    truth tables as 64-bit words (one word up to 6 variables).
    """
    one = np.uint64(1)
    ones = ~np.uint64(0)
    top = n_props
    width = (1 if top <= 6 else 1 << (top - 6))
    lower = np.zeros((top + 1, width), dtype=np.uint64)
    upper = np.zeros((top + 1, width), dtype=np.uint64)
    r0 = np.zeros((top + 1, width), dtype=np.uint64)
    r1 = np.zeros((top + 1, width), dtype=np.uint64)
    rs = np.zeros((top + 1, width), dtype=np.uint64)
    result = np.zeros((top + 1, width), dtype=np.uint64)
    phase = np.zeros(top + 1, dtype=np.int64)
    prefix_mask = np.zeros(top + 1, dtype=np.int64)
    prefix_value = np.zeros(top + 1, dtype=np.int64)
    used = np.zeros(top + 1, dtype=np.int64)
    supports = np.zeros(rows.max() + 1, dtype=np.int64)
    slot_of = np.full(rows.max() + 1, -1, dtype=np.int64)  # a target's guard in the support's group
    tables = np.zeros((1, 1), dtype=np.uint64)
    group = 0
    capacity = out_mask.size
    position = first_position
    row_first = first_edge
    while row_first < owners.size:
        current = owners[row_first]
        row_end = row_first
        while row_end < owners.size and owners[row_end] == current:
            row_end += 1
        row_position = position
        for x in range(supports.size):
            supports[x] = 0
        for i in range(n_props):
            for p in range(pair_start[i], pair_start[i + 1]):
                a, b = rows[current, pair_a[p]], rows[current, pair_b[p]]
                if a != b:
                    supports[a] |= 1 << i
                    supports[b] |= 1 << i
        edge_support = np.zeros(row_end - row_first, dtype=np.int64)
        for x in range(row_first, row_end):
            edge_support[x - row_first] = supports[targets[x]]
        by_support = np.argsort(edge_support)  # guards of one support share one pass over their row
        held = -1
        for y in range(by_support.size):
            e = row_first + by_support[y]
            support = edge_support[by_support[y]]
            k = 0
            for i in range(n_props):
                if support >> i & 1:
                    used[k] = i
                    k += 1
            w = (1 if k <= 6 else 1 << (k - 6))
            if support != held:  # the truth tables of every guard of this support, in one pass
                held = support
                group = y
                group_end = y
                while group_end < by_support.size and edge_support[by_support[group_end]] == support:
                    group_end += 1
                if tables.shape[0] < group_end - group or tables.shape[1] < w:
                    tables = np.zeros((max(tables.shape[0], group_end - group), max(tables.shape[1], w)),
                                      dtype=np.uint64)
                for g in range(group_end - group):
                    slot_of[targets[row_first + by_support[group + g]]] = g
                    for x in range(w):
                        tables[g, x] = 0
                v = 0
                for j in range(1 << k):
                    g = slot_of[rows[current, letters[v]]]
                    if g >= 0:
                        tables[g, j >> 6] |= one << np.uint64(j & 63)
                    v = ((v | ~support) + 1) & support
                for g in range(group_end - group):
                    slot_of[targets[row_first + by_support[group + g]]] = -1
            for x in range(w):
                lower[k, x] = tables[y - group, x]
                upper[k, x] = lower[k, x]
            level = k
            prefix_mask[k] = 0
            prefix_value[k] = 0
            state = 0  # 0: enter the frame at level, 1: call its next child, 2: return from it
            while True:
                if state == 0:
                    w = (1 if level <= 6 else 1 << (level - 6))
                    empty = True
                    for x in range(w):
                        if lower[level, x] != 0:
                            empty = False
                            break
                    if empty:
                        for x in range(w):
                            result[level, x] = 0
                        state = 2
                        continue
                    if level >= 6:
                        full = True
                        for x in range(w):
                            if upper[level, x] != ones:
                                full = False
                                break
                        all_ones = ones
                    else:
                        all_ones = (one << np.uint64(1 << level)) - one
                        full = upper[level, 0] == all_ones
                    if full:
                        if position == capacity:
                            return row_first, row_position
                        out_mask[position] = prefix_mask[level]
                        out_value[position] = prefix_value[level]
                        out_edge[position] = e
                        position += 1
                        for x in range(w):
                            result[level, x] = all_ones
                        state = 2
                        continue
                    phase[level] = 0
                    state = 1
                if state == 1:
                    n = level
                    child = n - 1
                    bit = 1 << used[child]
                    f = phase[n]
                    if n > 6:
                        h = 1 << (n - 7)
                        for x in range(h):
                            l0, l1 = lower[n, x], lower[n, h + x]
                            u0, u1 = upper[n, x], upper[n, h + x]
                            if f == 0:
                                lower[child, x] = l0 & ~u1
                                upper[child, x] = u0
                            elif f == 1:
                                lower[child, x] = l1 & ~u0
                                upper[child, x] = u1
                            else:
                                lower[child, x] = (l0 & ~r0[n, x]) | (l1 & ~r1[n, x])
                                upper[child, x] = u0 & u1
                    else:
                        half = np.uint64(1 << (n - 1))
                        low = (one << half) - one
                        l0, l1 = lower[n, 0] & low, lower[n, 0] >> half
                        u0, u1 = upper[n, 0] & low, upper[n, 0] >> half
                        if f == 0:
                            lower[child, 0] = l0 & ~u1 & low
                            upper[child, 0] = u0
                        elif f == 1:
                            lower[child, 0] = l1 & ~u0 & low
                            upper[child, 0] = u1
                        else:
                            lower[child, 0] = ((l0 & ~r0[n, 0]) | (l1 & ~r1[n, 0])) & low
                            upper[child, 0] = u0 & u1
                    prefix_mask[child] = prefix_mask[n] | (bit if f < 2 else 0)
                    prefix_value[child] = prefix_value[n] | (bit if f == 1 else 0)
                    level = child
                    state = 0
                    continue
                # state 2: the frame at level has its result
                if level == k:
                    break
                parent = level + 1
                w = (1 if level <= 6 else 1 << (level - 6))
                f = phase[parent]
                for x in range(w):
                    if f == 0:
                        r0[parent, x] = result[level, x]
                    elif f == 1:
                        r1[parent, x] = result[level, x]
                    else:
                        rs[parent, x] = result[level, x]
                phase[parent] = f + 1
                level = parent
                if f < 2:
                    state = 1
                    continue
                if level > 6:
                    h = 1 << (level - 7)
                    for x in range(h):
                        result[level, x] = r0[level, x] | rs[level, x]
                        result[level, h + x] = r1[level, x] | rs[level, x]
                else:
                    half = np.uint64(1 << (level - 1))
                    result[level, 0] = (r0[level, 0] | rs[level, 0]) | ((r1[level, 0] | rs[level, 0]) << half)
                state = 2
        row_first = row_end
    return owners.size, position


#: Propositions per lookup table in :func:`cube_texts` (tables of 4**CHUNK_BITS strings).
CHUNK_BITS = 4


def cube_texts(mask: np.ndarray, value: np.ndarray, positive: Sequence[str], negative: Sequence[str],
               *, sep: str, empty: str) -> list[np.ndarray]:
    """The text of each cube, as columns of pieces whose row-wise concatenation is the cube's
    literals in proposition order joined by ``sep`` (see :func:`join_columns`).

    Args:
        mask, value: the cubes.
        positive, negative: each proposition's literal when true and when false.
        sep: between literals (``" & "``, ``"&"``).
        empty: the text of the cube with no literal (``true``, ``t``).

    Returns:
        Object arrays of strings, one per group of :data:`CHUNK_BITS` propositions, looked up
        in tables of that group's literals: a few array operations in all, none per cube.
    """
    n_props = len(positive)
    columns = []
    for low in range(0, n_props, CHUNK_BITS):
        bits = range(low, min(low + CHUNK_BITS, n_props))
        width = len(bits)
        table = np.empty(2 << (2 * width), dtype=object)  # [without a leading sep, with one]
        for m in range(1 << width):
            for v in range(1 << width):
                text = sep.join((positive[b] if v >> k & 1 else negative[b]) for k, b in enumerate(bits) if m >> k & 1)
                table[m << width | v] = text
                table[(1 << 2 * width) + (m << width | v)] = sep + text if text else ""
        code = ((mask >> low) & ((1 << width) - 1)) << width | ((value & mask) >> low) & ((1 << width) - 1)
        after = (mask & ((1 << low) - 1)) != 0  # an earlier literal: this group's text follows a sep
        columns.append(table[code + after * (1 << 2 * width)])
    if not columns:
        return [np.full(mask.shape, empty, dtype=object)]
    columns[0] = np.where(mask == 0, empty, columns[0])
    return columns


def join_columns(columns: Sequence[np.ndarray | str], *, end: str = "") -> str:
    """The concatenation, row by row, of equally long columns of strings (or one string
    repeated), each row followed by ``end``: one ``str.join`` over every piece."""
    rows = next(len(c) for c in columns if not isinstance(c, str))
    grid = np.empty((rows, len(columns) + bool(end)), dtype=object)
    for k, column in enumerate(columns):
        grid[:, k] = column
    if end:
        grid[:, -1] = end
    return "".join(grid.reshape(-1).tolist())


def int_texts(values: np.ndarray) -> np.ndarray:
    """``str`` of each non-negative integer, as an object array (by table lookup when small)."""
    top = int(values.max(initial=0))
    if top < 1 << 20 and top < 4 * values.size:
        return np.array([str(i) for i in range(top + 1)], dtype=object)[values]
    return values.astype(str).astype(object)


def guard_columns(edges: EdgeCubes, positive: Sequence[str], negative: Sequence[str], *,
                  sep: str, empty: str, either: str, none: str) -> list[np.ndarray]:
    """Each edge's guard as columns of pieces (:func:`join_columns`): its cubes' texts joined
    by ``either`` (``none`` if it has no cube)."""
    columns = cube_texts(edges.mask, edges.value, positive, negative, sep=sep, empty=empty)
    if edges.single():
        return columns
    first = edges.start[:-1].clip(max=max(edges.mask.size - 1, 0))
    out = [c[first] if c.size else np.full(edges.n_edges, "", dtype=object) for c in columns]
    counts = np.diff(edges.start)
    for e in np.flatnonzero(counts != 1).tolist():
        lo, hi = int(edges.start[e]), int(edges.start[e + 1])
        texts = ["".join(c[k] for c in columns) for k in range(lo, hi)]
        out[0][e] = either.join(texts) if texts else none
        for c in out[1:]:
            c[e] = ""
    return out


def guard_texts(edges: EdgeCubes, positive: Sequence[str], negative: Sequence[str], *,
                sep: str, empty: str, either: str, none: str) -> list[str]:
    """Each edge's guard as text (see :func:`guard_columns`)."""
    columns = guard_columns(edges, positive, negative, sep=sep, empty=empty, either=either, none=none)
    if len(columns) == 1:
        return columns[0].tolist()
    out = columns[0]
    for column in columns[1:]:
        out = out + column
    return out.tolist()
