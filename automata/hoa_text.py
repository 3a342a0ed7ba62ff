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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from automata.guards import Cube
from automata.tables import fill_table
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
    r'\s+|/\*.*?\*/|"(?:[^"\\]|\\.)*"|[A-Za-z_][A-Za-z0-9_-]*:|[A-Za-z_@][A-Za-z0-9_-]*|\d+|.', re.DOTALL
)
_STATE = re.compile(r'State:\s*(\d+)(?:\s+"((?:[^"\\]|\\.)*)")?(?:\s*\{([\d\s]*)\})?\s*\Z')
_EDGE = re.compile(r"\[([^\]]*)\]\s*(\d+)(?:\s*\{([\d\s]*)\})?\s*\Z")
_LITERAL = re.compile(r"\s*(!?)\s*(\d+)\s*\Z")


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _unquote(token: str) -> str:
    return re.sub(r"\\(.)", r"\1", token[1:-1])


def _label(cubes: Sequence[Cube], n_props: int) -> str:
    if not cubes:
        return "f"
    terms = []
    for mask, value in cubes:
        literals = [("" if value >> i & 1 else "!") + str(i) for i in range(n_props) if mask >> i & 1]
        terms.append("&".join(literals) if literals else "t")
    return " | ".join(terms)


def write_hoa(
    names: Sequence[str],
    state_names: Sequence[str],
    initial: int,
    accepting: Sequence[bool],
    edges: Iterable[tuple[int, int, Sequence[Cube]]],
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
        edges: ``(source, target, cubes)`` by source, cubes over ``names``.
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
    labels: dict[tuple[Cube, ...], str] = {}
    current = -1
    for source, target, cubes in edges:
        while current < source:
            current += 1
            mark = " {0}" if accepting[current] else ""
            lines.append(f"State: {current} {_quote(state_names[current])}{mark}")
        key = tuple(cubes)
        label = labels.get(key)
        if label is None:
            label = labels[key] = _label(key, len(names))
        lines.append(f"[{label}] {target}")
    lines.append("--END--")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, slots=True)
class Header:
    """What an HOA header says, checked for a deterministic finite automaton.

    Attributes:
        n_states: the ``States:`` count (None if absent).
        initial: the one initial state.
        names: the atomic propositions, in order.
        title: the ``name:`` header, or None.
        simple: no aliases, so :func:`read_body` may parse the body.
    """

    n_states: int | None
    initial: int
    names: tuple[str, ...]
    title: str | None
    simple: bool


def _header_fields(head: str) -> list[tuple[str, list[str]]]:
    fields: list[tuple[str, list[str]]] = []
    for match in _TOKEN.finditer(head):
        token = match.group()
        if token.isspace() or token.startswith("/*"):
            continue
        if token.endswith(":") and not token.startswith('"'):
            fields.append((token[:-1], []))
        elif not fields:
            raise InvalidAutomatonError(f"HOA: expected 'HOA: v1' first, found {token!r}")
        else:
            fields[-1][1].append(token)
    return fields


def read_header(text: str) -> tuple[Header, str]:
    """Parse and check the header; also return the body text (after ``--BODY--``).

    Raises:
        InvalidAutomatonError: not HOA v1, no or several initial states, universal
            initial states, or an acceptance condition without a finite-word reading.
    """
    head, marker, body = text.partition("--BODY--")
    if not marker:
        raise InvalidAutomatonError("HOA: no '--BODY--' line; not an HOA automaton")
    fields = _header_fields(head)
    if not fields or fields[0] != ("HOA", ["v1"]):
        found = " ".join([fields[0][0] + ":", *fields[0][1]]) if fields else "nothing"
        raise InvalidAutomatonError(f"HOA: expected 'HOA: v1' first, found {found!r}")
    starts = [values for key, values in fields if key == "Start"]
    if not starts:
        raise InvalidAutomatonError("HOA: no 'Start:' line; a finite automaton has one initial state")
    if len(starts) > 1:
        listed = ", ".join(" ".join(v) for v in starts)
        raise InvalidAutomatonError(
            f"HOA: {len(starts)} 'Start:' lines (initial states {listed}); tlkit reads deterministic "
            "automata, which have exactly one initial state"
        )
    if len(starts[0]) != 1 or not starts[0][0].isdigit():
        raise InvalidAutomatonError(
            f"HOA: 'Start: {' '.join(starts[0])}' is a universal (alternating) initial state; "
            "tlkit reads deterministic automata"
        )
    _check_acceptance(fields)
    values = {key: v for key, v in fields}
    names = tuple(_unquote(t) for t in values.get("AP", ["0"])[1:])
    n_states = values.get("States")
    title = values.get("name")
    header = Header(
        int(n_states[0]) if n_states and n_states[0].isdigit() else None,
        int(starts[0][0]),
        names,
        _unquote(title[0]) if title and title[0].startswith('"') else None,
        "Alias" not in values,
    )
    return header, body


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
    """The body as ``(table, accepting)``, missing transitions sent to an added rejecting
    state; None when the body has a shape this reader leaves to Spot.

    Raises:
        InvalidAutomatonError: nondeterministic, a state with edges of different marks,
            or a state number outside ``States:``.
        AutomatonTooLargeError: over ``max_states`` or ``max_entries``.
    """
    if not header.simple:
        return None
    labels = _Labels(len(header.names))
    sources, targets, masks, values = [], [], [], []
    state_marks: dict[int, frozenset[int]] = {}
    edge_marks: dict[int, set[frozenset[int]]] = {}
    state = -1
    for line in body.partition("--END--")[0].splitlines():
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
    n = _count_states(header, state_marks, targets, max_states, max_entries)
    accepting = np.array([_final(q, state_marks, edge_marks) for q in range(n)], dtype=bool)
    table, clash = fill_table(n, len(header.names), np.array(sources, dtype=np.int64),
                              np.array(targets, dtype=np.int64), np.array(masks, dtype=np.int64),
                              np.array(values, dtype=np.int64))
    if clash is not None:
        raise InvalidAutomatonError(
            f"HOA: state {sources[clash.cube]} is not deterministic (edges to {targets[clash.cube]} and "
            f"{clash.other_target} on valuation {clash.valuation})"
        )
    return table, accepting


def _count_states(header: Header, state_marks, targets, max_states: int, max_entries: int) -> int:
    mentioned = max([header.initial, *state_marks, *targets[:1], max(targets, default=0)]) + 1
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
