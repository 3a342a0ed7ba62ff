"""HOA text both ways in linear time, without building Spot automata.

Spot's writer and reader go through one BDD per edge (built, then walked back into
valuations), which took 34 s to write and minutes to read for the 531,441 edges of
``F a1 & ... & F a12``. This module prints and parses the text itself: the writer prints
each guard's cubes as an HOA label; the reader parses the header fully (so the
acceptance condition and the initial states are checked, whatever the body) and the body
line by line when it is in the usual explicit-label shape that tlkit and Spot write. A
body in another shape (aliases, implicit labels, several edges on a line) is left to
Spot (:func:`automata.spot_backend.read_hoa`).

Finite-word acceptance: tlkit and Spot's ``to_finite`` write ``Acceptance: 1 Inf(0)``
with final states marked ``{0}``. Any other condition (co-Buchi ``Fin(0)``,
generalized Buchi, ``t``, ...) has no finite-word reading and is refused.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from automata.guards import Cube, EdgeCubes, cube_texts, guard_columns, int_texts, join_columns
from automata.tables import LETTERS_FROM, fill_letters, fill_table
from tlkit.errors import AutomatonTooLargeError, InvalidAutomatonError

__all__ = ["Header", "write_hoa", "read_header", "read_body", "FINITE_ACCEPTANCE"]

FINITE_ACCEPTANCE = "1 Inf(0)"
_COMMENT = (
    "/* tlkit-fsa: a deterministic automaton over FINITE words. final = states marked {0}:\n"
    "   a word is accepted iff its run ends in a state marked {0}. The Buchi header is how\n"
    "   Spot stores state marks; it does not mean infinite-word acceptance here. */\n"
    'tlkit-acceptance: "final = states marked {0}"'
)
_TOKEN = re.compile(
    r'\s+|/\*.*?\*/|"(?:[^"\\]|\\.)*"|[A-Za-z_][A-Za-z0-9_-]*:|v\d+(?:\.\d+)*|[A-Za-z_@][A-Za-z0-9_-]*|\d+|.', re.DOTALL
)
_STATE = re.compile(r'State:\s*(\d+)(?:\s+"((?:[^"\\]|\\.)*)")?(?:\s*\{([\d\s]*)\})?\s*\Z')
_EDGE = re.compile(r"\[([^\]]*)\]\s*(\d+)(?:\s*\{([\d\s]*)\})?\s*\Z")
_LITERAL = re.compile(r"\s*(!?)\s*(\d+)\s*\Z")


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _unquote(token: str) -> str:
    return re.sub(r"\\(.)", r"\1", token[1:-1])


def write_hoa(
    names: Sequence[str],
    state_names: Sequence[str],
    initial: int,
    accepting: Sequence[bool],
    edges: EdgeCubes,
    *,
    title: str | None,
    headers: Sequence[tuple[str, Sequence[str]]] = (),
) -> str:
    """A complete deterministic finite automaton as HOA (final states carry mark ``{0}``).

    Args:
        names: proposition names (bit order of the cubes).
        state_names: one name per state.
        initial: the initial state.
        accepting: per state, whether it is final.
        edges: every edge by source, cubes over ``names``.
        title: the ``name:`` header (e.g. the formula).
        headers: extra optional headers ``(key, strings)``; keys start lowercase, so HOA
            readers that do not know them ignore them.
    """
    lines = ["HOA: v1", _COMMENT]
    lines += [f"{key}: " + " ".join(_quote(s) for s in values) for key, values in headers]
    if title is not None:
        lines.append(f"name: {_quote(title)}")
    lines += [
        f"States: {len(state_names)}",
        f"Start: {initial}",
        f"AP: {len(names)}" + "".join(" " + _quote(n) for n in names),
        "acc-name: Buchi",
        f"Acceptance: {FINITE_ACCEPTANCE}",
        "properties: trans-labels explicit-labels state-acc complete",
        "properties: deterministic",
        "--BODY--",
    ]
    head = "\n".join(lines) + "\n"
    return head + _body(edges, state_names, accepting, len(names)) + "--END--\n"


def _body(edges: EdgeCubes, state_names: Sequence[str], accepting: Sequence[bool], n_props: int) -> str:
    """The body: a ``State:`` line before each state's first edge, then one ``[label] target``
    line per edge, printed with a few array operations and one ``str.join``: a row of pieces
    per cube (the line's start or ``" | "``, the cube's literals, and after an edge's last
    cube ``"] target"``), so no step per edge or per cube runs in Python."""
    literals = [str(i) for i in range(n_props)]
    counts = np.diff(edges.start)
    first = np.r_[True, edges.source[1:] != edges.source[:-1]] if edges.n_edges else np.zeros(0, dtype=bool)
    heads = np.full(edges.n_edges, "", dtype=object)
    starts = edges.source[first].tolist()
    heads[first] = [f"State: {q} {_quote(state_names[q])}{' {0}' if accepting[q] else ''}\n[" for q in starts]
    heads[~first] = "["
    listed = set(starts)
    alone = "".join(f"State: {q} {_quote(state_names[q])}{' {0}' if accepting[q] else ''}\n"
                    for q in range(len(state_names)) if q not in listed)  # states without edges (none when complete)
    ends = "] " + int_texts(edges.target) + "\n"
    if edges.single() or not (counts > 0).all():
        labels = guard_columns(edges, literals, ["!" + x for x in literals], sep="&", empty="t", either=" | ",
                               none="f")
        return join_columns([heads, *labels, ends]) + alone
    cubes = cube_texts(edges.mask, edges.value, literals, ["!" + x for x in literals], sep="&", empty="t")
    edge = edges.cube_edge
    opening = np.full(edge.size, " | ", dtype=object)
    opening[edges.start[:-1]] = heads
    closing = np.full(edge.size, "", dtype=object)
    closing[edges.start[1:] - 1] = ends
    return join_columns([opening, *cubes, closing]) + alone


@dataclass(frozen=True, slots=True)
class Header:
    """What an HOA header says, checked for a deterministic finite automaton.

    Attributes:
        n_states: the ``States:`` count (None if absent).
        initial: the one initial state.
        names: the atomic propositions, in order.
        title: the ``name:`` header, or None.
        simple: no aliases, so :func:`read_body` may parse the body.
        complete: the header claims ``properties: complete`` (on line ``complete_line``).
        body_line: the line number of ``--BODY--``.
    """

    n_states: int | None
    initial: int
    names: tuple[str, ...]
    title: str | None
    simple: bool
    complete: bool = False
    complete_line: int = 0
    body_line: int = 0


#: The HOA versions read (v1.1 adds negated properties and other headers this reader ignores).
VERSIONS = ("v1", "v1.1")
#: What the marks of tlkit's files mean, in their ``tlkit-acceptance`` header.
FINAL_MARKS = "final = states marked {0}"
#: ``marks`` values of :func:`read_header`.
MARKS = ("final",)


def _header_fields(head: str) -> list[tuple[str, list[str], int]]:
    """``(key, values, line)`` of each header item."""
    fields: list[tuple[str, list[str], int]] = []
    line = 1
    last = 0
    for match in _TOKEN.finditer(head):
        token = match.group()
        if token.isspace() or token.startswith("/*"):
            continue
        line += head.count("\n", last, match.start())
        last = match.start()
        if token.endswith(":") and not token.startswith('"'):
            fields.append((token[:-1], [], line))
        elif not fields:
            raise InvalidAutomatonError(f"HOA line {line}: expected 'HOA: v1' first, found {token!r}")
        else:
            fields[-1][1].append(token)
    return fields


def read_header(text: str, *, marks: str | None = None) -> tuple[Header, str]:
    """Parse and check the header; also return the body text (after ``--BODY--``).

    Args:
        marks: what the acceptance marks mean when the file does not say (tlkit's files say
            so in a ``tlkit-acceptance`` header): ``"final"``, the states marked ``{0}`` are
            the final states of a finite-word automaton (what Spot's ``to_finite`` writes).
            None: refuse such a file, since ``Acceptance: 1 Inf(0)`` is Buchi acceptance,
            on infinite words, to Spot and most tools.

    Raises:
        InvalidAutomatonError: not HOA v1 or v1.1, no or several initial states, universal
            initial states, an ``AP:`` count that its names contradict, an acceptance
            condition without a finite-word reading or marks whose meaning nobody said,
            or no ``--END--`` after the body (a truncated file). Messages name the line.
    """
    if marks is not None and marks not in MARKS:
        raise ValueError(f"marks must be one of {', '.join(MARKS)} or None, found {marks!r}")
    head, marker, body = text.partition("--BODY--")
    if not marker:
        raise InvalidAutomatonError("HOA: no '--BODY--' line; not an HOA automaton")
    body_line = head.count("\n") + 1
    if "--END--" not in body:
        raise InvalidAutomatonError(
            f"HOA line {body_line + body.count(chr(10)) - (1 if body.endswith(chr(10)) else 0)}: the file ends "
            "without '--END--' after its body (truncated)"
        )
    fields = _header_fields(head)
    if not fields or fields[0][0] != "HOA" or len(fields[0][1]) != 1 or fields[0][1][0] not in VERSIONS:
        found = " ".join([fields[0][0] + ":", *fields[0][1]]) if fields else "nothing"
        line = fields[0][2] if fields else 1
        raise InvalidAutomatonError(f"HOA line {line}: expected 'HOA: v1' or 'HOA: v1.1' first, found {found!r}")
    starts = [(values, line) for key, values, line in fields if key == "Start"]
    if not starts:
        raise InvalidAutomatonError("HOA: no 'Start:' line; a finite automaton has one initial state")
    if len(starts) > 1:
        listed = ", ".join(" ".join(v) for v, _ in starts)
        raise InvalidAutomatonError(
            f"HOA: {len(starts)} 'Start:' lines (initial states {listed}); tlkit reads deterministic "
            "automata, which have exactly one initial state"
        )
    start, start_line = starts[0]
    if len(start) != 1 or not start[0].isdigit():
        raise InvalidAutomatonError(
            f"HOA line {start_line}: 'Start: {' '.join(start)}' is a universal (alternating) initial state; "
            "tlkit reads deterministic automata"
        )
    _check_acceptance([(key, values) for key, values, _ in fields])
    _check_marks(fields, marks)
    values = {key: v for key, v, _ in fields}
    lines = {key: line for key, _, line in fields}
    names = _propositions(values.get("AP", ["0"]), lines.get("AP", 0))
    n_states = values.get("States")
    title = values.get("name")
    complete = [line for key, v, line in fields if key == "properties" and "complete" in v]
    header = Header(
        int(n_states[0]) if n_states and n_states[0].isdigit() else None,
        int(start[0]),
        names,
        _unquote(title[0]) if title and title[0].startswith('"') else None,
        "Alias" not in values,
        bool(complete),
        complete[0] if complete else 0,
        body_line,
    )
    return header, body


def _propositions(values: list[str], line: int) -> tuple[str, ...]:
    """The ``AP:`` names, checked against the count that comes first."""
    if not values or not values[0].isdigit():
        raise InvalidAutomatonError(f"HOA line {line}: 'AP:' starts with the number of propositions")
    names = tuple(_unquote(t) for t in values[1:] if t.startswith('"'))
    if int(values[0]) != len(names) or len(names) != len(values) - 1:
        raise InvalidAutomatonError(
            f"HOA line {line}: 'AP: {values[0]}' declares {int(values[0])} propositions but names {len(names)}"
        )
    return names


def _check_marks(fields: list[tuple[str, list[str], int]], marks: str | None) -> None:
    said = [values for key, values, _ in fields if key == "tlkit-acceptance"]
    if said and said[0] == [_quote(FINAL_MARKS)] or marks == "final":
        return
    raise InvalidAutomatonError(
        "HOA: 'Acceptance: 1 Inf(0)' is Buchi acceptance, on infinite words, to Spot and most tools, and this "
        f"file does not say its marks are final states of a finite-word automaton (tlkit's files do, in "
        f"'tlkit-acceptance: \"{FINAL_MARKS}\"'); if they are (Spot's to_finite), read it with marks=\"final\""
    )


def _check_acceptance(fields: list[tuple[str, list[str]]]) -> None:
    found = [values for key, values in fields if key == "Acceptance"]
    if not found:
        raise InvalidAutomatonError("HOA: no 'Acceptance:' line")
    condition = " ".join(found[0]).replace("( ", "(").replace(" )", ")").replace(" (", "(")
    if condition != FINITE_ACCEPTANCE:
        names = [" ".join(values) for key, values in fields if key == "acc-name"]
        kind = f" ({names[0]})" if names else ""
        raise InvalidAutomatonError(
            f"HOA: 'Acceptance: {condition}'{kind} has no finite-word reading; tlkit reads "
            f"'Acceptance: {FINITE_ACCEPTANCE}' with final states marked {{0}} (as tlkit and Spot's "
            "to_finite write)"
        )


def _marks(text: str | None) -> frozenset[int]:
    return frozenset(int(x) for x in text.split()) if text else frozenset()


class _Labels:
    """HOA labels -> cubes, each distinct label parsed once."""

    def __init__(self, n_props: int) -> None:
        self.n_props = n_props
        self.known: dict[str, list[Cube]] = {}
        self.literals: dict[str, tuple[int, bool] | None] = {}

    def cubes(self, label: str) -> list[Cube]:
        found = self.known.get(label)
        if found is None:
            found = self.known[label] = self._parse(label)
        return found

    def _parse(self, label: str) -> list[Cube]:
        cubes = []
        for term in label.split("|"):
            mask = value = 0
            for literal in term.split("&"):
                word = literal.strip()
                if word == "t":
                    continue
                if word == "f":
                    mask = -1
                    break
                if word in self.literals:
                    known = self.literals[word]
                else:
                    match = _LITERAL.match(word)
                    known = None if match is None else (1 << self._ap(int(match.group(2)), label), not match.group(1))
                    self.literals[word] = known
                if known is None:
                    return self._general(label)
                bit, positive = known
                if mask & bit and bool(value & bit) != positive:
                    mask = -1
                    break
                mask, value = mask | bit, value | (bit if positive else 0)
            if mask != -1:
                cubes.append((mask, value))
        return cubes

    def _ap(self, index: int, label: str) -> int:
        if index >= self.n_props:
            raise InvalidAutomatonError(f"HOA: label [{label}] uses proposition {index}; the AP line lists {self.n_props}")
        return index

    def _general(self, label: str) -> list[Cube]:
        """Any other Boolean label (parentheses, nested negations): evaluated on every valuation."""
        tokens = re.findall(r"\d+|[tf!&|()]|\S", label)
        valuations = np.arange(1 << self.n_props, dtype=np.int64)
        position = 0

        def expect_atom() -> np.ndarray:
            nonlocal position
            token = tokens[position] if position < len(tokens) else "end of label"
            position += 1
            if token == "!":
                return ~expect_atom()
            if token == "(":
                inner = disjunction()
                if position >= len(tokens) or tokens[position] != ")":
                    raise InvalidAutomatonError(f"HOA: label [{label}] has an unclosed parenthesis")
                position += 1
                return inner
            if token in ("t", "f"):
                return np.full(valuations.shape, token == "t")
            if token.isdigit():
                return ((valuations >> self._ap(int(token), label)) & 1).astype(bool)
            raise InvalidAutomatonError(f"HOA: label [{label}]: unexpected {token!r}")

        def conjunction() -> np.ndarray:
            nonlocal position
            out = expect_atom()
            while position < len(tokens) and tokens[position] == "&":
                position += 1
                out = out & expect_atom()
            return out

        def disjunction() -> np.ndarray:
            nonlocal position
            out = conjunction()
            while position < len(tokens) and tokens[position] == "|":
                position += 1
                out = out | conjunction()
            return out

        member = disjunction()
        if position != len(tokens):
            raise InvalidAutomatonError(f"HOA: label [{label}]: unexpected {tokens[position]!r}")
        full = (1 << self.n_props) - 1
        return [(full, int(v)) for v in np.flatnonzero(member)]


def read_body(header: Header, body: str, *, max_states: int, max_entries: int):
    """The body as ``(table, letters, accepting)``, missing transitions as -1; None when the body
    has a shape this reader leaves to Spot.

    The usual body (``State:`` lines, one ``[label] target`` line per edge, labels of
    literals joined by ``&`` and ``|``, as tlkit and Spot write it) is parsed with array
    operations on its bytes (:func:`_body_arrays`); any other explicit-label body line by line.
    Over many propositions (:data:`automata.tables.LETTERS_FROM` valuations) the table is
    given over letters, ``letters`` the letter of each valuation
    (:func:`automata.tables.fill_letters`); else over valuations, ``letters`` None.

    Raises:
        InvalidAutomatonError: nondeterministic, a state with edges of different marks,
            a state number outside ``States:``, or a state without an edge on some
            valuation in a file whose header says ``properties: complete`` (naming the line).
        AutomatonTooLargeError: over ``max_states`` or ``max_entries``.
    """
    if not header.simple:
        return None
    text = body.partition("--END--")[0]
    found = _body_arrays(text, len(header.names))
    if found is None:
        found = _body_lines(text, len(header.names))
    if found is None:
        return None
    (sources, targets, masks, values), state_marks, edge_marks, state_lines = found
    n = _count_states(header, state_marks, targets, max_states, max_entries)
    accepting = np.array([_final(q, state_marks, edge_marks) for q in range(n)], dtype=bool)
    letters = None
    over_letters = fill_letters(n, len(header.names), sources, targets, masks, values) \
        if 1 << len(header.names) >= LETTERS_FROM else None
    if over_letters is not None:
        table, letters = over_letters
    else:  # over valuations, or a clash, which this finds
        table, clash = fill_table(n, len(header.names), sources, targets, masks, values)
        if clash is not None:
            raise InvalidAutomatonError(
                f"HOA: state {sources[clash.cube]} is not deterministic (edges to {targets[clash.cube]} and "
                f"{clash.other_target} on valuation {clash.valuation})"
            )
    if header.complete and (table < 0).any():
        q = int(np.flatnonzero((table < 0).any(axis=1))[0])
        v = int(np.flatnonzero((table[q] if letters is None else table[q][letters]) < 0)[0])
        where = f"line {header.body_line + state_lines[q]}" if q in state_lines else f"state {q} has no 'State:' line"
        raise InvalidAutomatonError(
            f"HOA {where}: state {q} has no edge on valuation {v}, but line {header.complete_line} says "
            "'properties: complete' (a truncated or damaged file)"
        )
    return table, letters, accepting


#: Bytes a label of the usual shape holds.
_LABEL_BYTES = np.zeros(256, dtype=bool)
_LABEL_BYTES[[ord(c) for c in "0123456789!&| t"]] = True


def _body_arrays(text: str, n_props: int):
    """The cubes of a body in the usual shape, from array operations on its bytes (no Python
    step per edge); None for anything else (leading spaces, edge marks, ``f``, parentheses,
    a proposition out of range, a literal twice in a cube), which :func:`_body_lines` reads."""
    raw = text.encode("utf-8")
    data = np.frombuffer(raw, dtype=np.uint8)
    newline = np.flatnonzero(data == 10)
    starts, ends = np.r_[0, newline + 1], np.r_[newline, data.size]
    ends = ends - (data[np.maximum(ends - 1, 0)] == 13) * (ends > starts)  # CRLF
    keep = ends > starts
    line_of = np.flatnonzero(keep)
    starts, ends = starts[keep], ends[keep]
    if not starts.size:
        return None
    first = data[starts]
    is_edge, is_state = first == ord("["), first == ord("S")
    if not (is_edge | is_state).all() or not is_state[0]:
        return None
    state_marks: dict[int, frozenset[int]] = {}
    state_lines: dict[int, int] = {}
    state_ids = []
    for k in np.flatnonzero(is_state).tolist():
        found = _STATE.match(raw[starts[k]:ends[k]].decode("utf-8"))
        if found is None:
            return None
        q = int(found.group(1))
        state_ids.append(q)
        state_marks[q] = _marks(found.group(3))
        state_lines[q] = int(line_of[k])
    e_start, e_end = starts[is_edge], ends[is_edge]
    close = np.flatnonzero(data == ord("]"))
    if close.size != e_start.size or not ((close > e_start) & (close < e_end)).all():
        return None
    label, tail = _inside(data.size, e_start + 1, close), _inside(data.size, close + 1, e_end)
    digit = (data >= 48) & (data <= 57)
    if not _LABEL_BYTES[data[label]].all() or not (digit | (data == 32))[tail].all():
        return None
    bang = np.flatnonzero((data == ord("!")) & label)
    if bang.size and not digit[np.minimum(bang + 1, data.size - 1)].all():
        return None
    true = np.flatnonzero((data == ord("t")) & label)
    if true.size and not ((data[true - 1] == ord("[")) & (data[np.minimum(true + 1, data.size - 1)] == ord("]"))).all():
        return None
    positions = np.flatnonzero(digit)
    run_start = digit & ~np.r_[False, digit[:-1]]
    run_end = digit & ~np.r_[digit[1:], False]
    firsts, lasts = np.flatnonzero(run_start), np.flatnonzero(run_end)
    if (lasts - firsts).max(initial=0) > 15:
        return None
    run = np.cumsum(run_start[positions]) - 1
    numbers = np.add.reduceat((data[positions] - 48).astype(np.int64) * _POWERS[lasts[run] - positions],
                              np.flatnonzero(run_start[positions])) if positions.size else np.zeros(0, np.int64)
    in_label, in_tail = label[firsts], tail[firsts]
    targets = numbers[in_tail]
    if targets.size != e_start.size or (np.searchsorted(e_start, firsts[in_tail], "right") - 1
                                        != np.arange(targets.size)).any():
        return None  # an edge line without its one target
    ap, literal_at = numbers[in_label], firsts[in_label]
    if (ap >= n_props).any():
        return None  # the line-by-line reader names the label
    positive = data[literal_at - 1] != ord("!")
    bar = np.flatnonzero((data == ord("|")) & label)
    cube_at = np.sort(np.r_[e_start + 1, bar + 1])
    cube_edge = np.searchsorted(e_start, cube_at, "right") - 1
    literal_cube = np.searchsorted(cube_at, literal_at, "right") - 1
    counts = np.bincount(literal_cube, minlength=cube_at.size)
    has = counts > 0
    if (~has & ~np.isin(cube_at, true)).any():
        return None  # an empty cube, as in "[]" or "[0 | ]"
    bits = np.int64(1) << ap
    offsets = np.r_[0, np.cumsum(counts)[:-1]][has]
    masks = np.zeros(cube_at.size, dtype=np.int64)
    values = np.zeros(cube_at.size, dtype=np.int64)
    if bits.size:
        masks[has] = np.bitwise_or.reduceat(bits, offsets)
        values[has] = np.bitwise_or.reduceat(np.where(positive, bits, 0), offsets)
        if (np.add.reduceat(bits, offsets) != masks[has]).any():
            return None  # a proposition twice in one cube
    owner = np.searchsorted(starts[is_state], e_start, "right") - 1
    sources = np.array(state_ids, dtype=np.int64)[owner]
    cubes = (sources[cube_edge], targets[cube_edge], masks, values)
    return cubes, state_marks, {}, state_lines


_POWERS = 10 ** np.arange(16, dtype=np.int64)


def _inside(size: int, begin: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Boolean mask of the positions in the disjoint ranges ``[begin, end)``."""
    step = np.zeros(size + 1, dtype=np.int8)
    step[begin] += 1  # ranges are disjoint and non-empty: no position gets two marks
    step[end] -= 1
    return np.cumsum(step[:-1], dtype=np.int8) > 0


def _body_lines(text: str, n_props: int):
    """:func:`read_body`'s cubes, line by line (any explicit-label shape); None for a line in
    a shape left to Spot."""
    labels = _Labels(n_props)
    sources, targets, masks, values = [], [], [], []
    state_marks: dict[int, frozenset[int]] = {}
    edge_marks: dict[int, set[frozenset[int]]] = {}
    state_lines: dict[int, int] = {}
    state = -1
    for number, line in enumerate(text.split("\n")):
        if not line.strip():
            continue
        edge = _EDGE.match(line.strip())
        if edge is not None and state >= 0:
            label, target, marks = edge.groups()
            for mask, value in labels.cubes(label):
                sources.append(state)
                targets.append(int(target))
                masks.append(mask)
                values.append(value)
            edge_marks.setdefault(state, set()).add(_marks(marks))
            continue
        found = _STATE.match(line.strip())
        if found is None:
            return None
        state = int(found.group(1))
        state_marks[state] = _marks(found.group(3))
        state_lines[state] = number
    cubes = tuple(np.array(x, dtype=np.int64) for x in (sources, targets, masks, values))
    return cubes, state_marks, edge_marks, state_lines


def _count_states(header: Header, state_marks, targets: np.ndarray, max_states: int, max_entries: int) -> int:
    mentioned = max([header.initial, *state_marks, int(targets.max(initial=0))]) + 1
    n = header.n_states if header.n_states is not None else mentioned
    if mentioned > n:
        raise InvalidAutomatonError(f"HOA: state {mentioned - 1} is used but 'States: {n}' says there are {n}")
    if n > max_states:
        raise AutomatonTooLargeError(
            f"HOA: {n:,} states, over the limit of {max_states:,} for reading (max_states; --max-states on the "
            "command line)"
        )
    if n << len(header.names) > max_entries:
        raise AutomatonTooLargeError(
            f"HOA: {n:,} states over {len(header.names)} propositions is too large to tabulate "
            f"({n << len(header.names):,} entries; limit {max_entries:,})"
        )
    return n


def _final(state: int, state_marks, edge_marks) -> bool:
    marks = {state_marks.get(state, frozenset()) | m for m in edge_marks.get(state, ())}
    if len(marks) > 1:
        raise InvalidAutomatonError(
            f"HOA: state {state} has edges with different acceptance marks; "
            "tlkit reads state-based acceptance (final = states marked {0})"
        )
    own = next(iter(marks)) if marks else state_marks.get(state, frozenset())
    return 0 in own
