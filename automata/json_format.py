"""The FSA file: deterministic JSON, both ways, validated field by field.

Layout (version 2; keys sorted, UTF-8)::

    {
      "accepting": [3],                # final states, by id
      "content_hash": "<sha256 hex: the automaton's identity, see below>",
      "format": "tlkit-fsa",
      "formula": "F a & F b",          # as given (null if unknown)
      "initial": 0,
      "properties": {"complete": true, "cosafe": true, "deterministic": true,
                     "n_edges": 9, "n_states": 4, "terminal": true},
      "propositions": [{"name": "a", "predicate": "a"}, {"name": "p0", "predicate": "x <= 3"}],
      "spot_formula": "(F \\"a\\") & (F \\"b\\")",   # as sent to Spot (null if unknown)
      "spot_version": "2.13",          # provenance
      "states": ["q0", "q1", "q2", "qf"],   # names, by id
      "tlkit_version": "0.4.0",        # provenance
      "transitions": [                 # one line per state: (target, mask, value) triples
        [0,3,0,1,3,1,2,3,2,3,3,3],
        ...
      ],
      "trap": null,                    # the rejecting sink's id, or null
      "version": 2
    }

``propositions`` is a list because its order is the bit order of valuations. A state's
transitions are *cubes*: the triple ``(target, mask, value)`` sends the state to ``target``
on every valuation ``v`` with ``v & mask == value`` (``mask``: the propositions the cube
mentions, bit ``i`` for ``propositions[i]``; ``value``: those of them that are true), so
``[1,3,1]`` over ``a, b`` is the guard ``a & !b``. The cubes of one edge come together,
targets in increasing order; tlkit writes each guard as an irredundant sum of products.
Guards as numbers keep the file small and fast to read: ``F a1 & ... & F a12`` (4,096
states, 531,441 edges) is 7.6 MB and reads in about a second of CPU time, where version 1,
which spells each guard out (``"guard": "a1 & !a2 & ..."``), is 50 MB and takes 17 s of CPU
time to read (``benchmarks/formats.py --version-1``).

The content hash is the automaton's identity, the same whichever version of the file holds
it and whichever tool version wrote it: SHA-256 over the compact sorted-key JSON of the
automaton's version-1 content (the version-1 fields but ``content_hash`` and the two
provenance fields, ``"version": 1``, each edge as ``{"guard": text, "source", "target"}``
with the guard printed by tlkit), which is what ``FSA.content_hash``, policy files and
reports record. Version 1 files (``edges`` with guard texts, ``states`` as objects) are
still read, and written by ``to_json(fsa, version=1)``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import operator
import os
from pathlib import Path
from typing import Any

import numpy as np

from automata.delta import DenseDelta, LetterDelta
from automata.fsa import FSA, Edge, State
from automata.guards import (
    EdgeCubes,
    cubes_formula,
    evaluate_guard,
    formula_cubes,
    int_texts,
    join_columns,
    parse_sop,
    shown_names,
)
from automata.tables import LETTERS_FROM, distinct_columns, fill_table, keeps_letters
from tlkit import __version__ as TLKIT_VERSION
from tlkit import jsonfile
from tlkit.errors import AutomatonTooLargeError, InvalidAutomatonError, ParseError
from tlkit.files import atomic_write
from tlkit.formula import Predicate, Prop
from tlkit.normal import is_cosafe
from tlkit.parser import parse

__all__ = [
    "FORMAT", "VERSION", "VERSIONS", "DEFAULT_MAX_FILE_STATES", "to_json", "from_json", "load", "save",
    "content_hash", "document",
]

FORMAT = "tlkit-fsa"
#: The version written.
VERSION = 2
#: The versions read.
VERSIONS = (1, 2)
#: The content hash is taken over the version-1 content, whatever version holds it.
_HASH_VERSION = 1
#: Default limit on the states of an FSA file read (``max_states`` of :func:`load`).
DEFAULT_MAX_FILE_STATES = 1_000_000
#: Largest table (states x valuations) a file may describe.
MAX_FILE_ENTRIES = 1 << 26
_PROVENANCE = ("spot_version", "tlkit_version")
_FIELDS = {
    "format": str, "version": int, "formula": (str, type(None)), "spot_formula": (str, type(None)),
    "propositions": list, "states": list, "edges": list, "properties": dict,
    "spot_version": (str, type(None)), "tlkit_version": str, "content_hash": str,
}
_FIELDS_2 = {
    "format": str, "version": int, "formula": (str, type(None)), "spot_formula": (str, type(None)),
    "propositions": list, "states": list, "initial": int, "accepting": list, "trap": (int, type(None)),
    "transitions": list, "properties": dict,
    "spot_version": (str, type(None)), "tlkit_version": str, "content_hash": str,
}
_STATE_FIELDS = {"id": int, "name": str, "initial": bool, "accepting": bool, "trap": bool}
_EDGE_FIELDS = {"source": int, "target": int, "guard": str}
_PROPERTY_FIELDS = {
    "deterministic": bool, "complete": bool, "cosafe": (bool, type(None)), "terminal": bool,
    "n_states": int, "n_edges": int,
}


def _content(fsa: FSA) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "version": _HASH_VERSION,
        "formula": fsa.formula,
        "spot_formula": fsa.spot_formula,
        "propositions": [{"name": n, "predicate": p} for n, p in fsa.propositions.items()],
        "states": [
            {"id": s.id, "name": s.name, "initial": s.initial, "accepting": s.accepting, "trap": s.trap}
            for s in fsa.states
        ],
        "edges": [{"source": q, "target": t, "guard": g} for q, t, g in fsa.edge_records()],
        "properties": fsa.properties.as_dict(),
    }


def _hash(content: dict[str, Any]) -> str:
    text = jsonfile.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _dumps(value: Any) -> str:
    return jsonfile.dumps(value, ensure_ascii=False)


_STATE_ITEM = '{{"accepting"{c}{0}, "id"{c}{1}, "initial"{c}{2}, "name"{c}{3}, "trap"{c}{4}}}'
_EDGE_ITEM = '{{"guard"{c}{0}, "source"{c}{1}, "target"{c}{2}}}'


def _shown(value: Any) -> str:
    """``value`` as JSON for a message; a ``NaN`` or ``Infinity`` read from a file is shown as Python's repr."""
    try:
        return json.dumps(value, ensure_ascii=False, allow_nan=False)
    except ValueError:
        return repr(value)


def _list_items(fsa: FSA, *, spaced: bool = True) -> dict[str, tuple[str, str]]:
    """The version-1 states' and edges' JSON objects, each list's items joined: compact (for
    the hash, joined by ``,``) and spaced (for a version-1 file, one per line; empty unless
    ``spaced``).

    Written by hand rather than by ``json.dumps`` per object: the same text (sorted keys,
    the same separators, tested against ``json.dumps``), at a fraction of the cost for
    files with 10^5-10^6 objects. Edges derived from the table are printed with a few array
    operations (:meth:`FSA.guard_columns`) and one ``str.join``, not one call per edge.
    """
    flag = {True: "true", False: "false"}
    states = [
        (flag[s.accepting], s.id, flag[s.initial], _dumps(s.name), flag[s.trap]) for s in fsa.states
    ]
    compact = _STATE_ITEM.replace(", ", ",").replace("{c}", ":")
    spaced_pattern = _STATE_ITEM.replace("{c}", ": ")
    return {
        "states": (",".join(compact.format(*r) for r in states),
                   _LINE.join(spaced_pattern.format(*r) for r in states) if spaced else ""),
        "edges": (_edge_items(fsa, ",", ":", ","), _edge_items(fsa, ", ", ": ", _LINE) if spaced else ""),
    }


_LINE = ",\n    "


def _edge_items(fsa: FSA, comma: str, colon: str, joiner: str) -> str:
    if fsa.given_edges is not None or "edges" in fsa._cache:
        shown: dict[str, str] = {}
        pattern = _EDGE_ITEM.replace(", ", comma).replace("{c}", colon)
        items = []
        for q, t, g in fsa.edge_records():
            text = shown.get(g)
            if text is None:
                text = shown[g] = _dumps(g)
            items.append(pattern.format(text, q, t))
        return joiner.join(items)
    arrays = fsa.edge_arrays()
    guards = fsa.guard_columns(quote=lambda name: _dumps(name)[1:-1])
    head, middle, tail = (f'{{"guard"{colon}"', f'"{comma}"source"{colon}', f'{comma}"target"{colon}')
    text = join_columns([head, *guards, middle, int_texts(arrays.source), tail, int_texts(arrays.target)],
                        end="}" + joiner)
    return text[:-len(joiner)]


def _scalars(fsa: FSA) -> dict[str, Any]:
    return {
        "format": FORMAT, "version": _HASH_VERSION, "formula": fsa.formula, "spot_formula": fsa.spot_formula,
        "propositions": [{"name": n, "predicate": p} for n, p in fsa.propositions.items()],
        "properties": fsa.properties.as_dict(),
    }


def _compact_pieces(scalars: dict[str, Any], lists: dict[str, tuple[str, str]]) -> list[str]:
    """The compact sorted-key JSON of the content, as pieces whose concatenation is the text
    (a list's items stay one piece, not copied into a larger string)."""
    parts = {k: jsonfile.dumps(v, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
             for k, v in scalars.items()}
    pieces = ["{"]
    for k in sorted([*parts, *lists]):
        pieces += [("," if len(pieces) > 1 else "") + jsonfile.dumps(k) + ":"]
        pieces += [parts[k]] if k in parts else ["[", lists[k][0], "]"]
    return [*pieces, "}"]


def _digest(scalars: dict[str, Any], lists: dict[str, tuple[str, str]]) -> str:
    digest = hashlib.sha256()
    for piece in _compact_pieces(scalars, lists):
        digest.update(piece.encode("utf-8"))
    return digest.hexdigest()


def compute_content_hash(fsa: FSA) -> str:
    """SHA-256 (hex) of the FSA's version-1 content (:attr:`FSA.content_hash` keeps it once
    computed)."""
    return _digest(_scalars(fsa), _list_items(fsa, spaced=False))


def content_hash(fsa: FSA) -> str:
    """SHA-256 (hex) of the FSA's content as the file stores it."""
    return fsa.content_hash


def document(fsa: FSA) -> dict[str, Any]:
    """The FSA file as a dictionary (what :func:`to_json` serializes)."""
    return json.loads(to_json(fsa))


def to_json(fsa: FSA, *, version: int = VERSION) -> str:
    """The FSA file text: deterministic (sorted keys, fixed order), ending in a newline.

    Top-level fields one per line, and each state's transitions (version 2) or each state,
    edge and proposition (version 1) on a line of its own, so files diff line by line.
    Linear in the number of edges.

    Args:
        version: 2 (the default) or 1, the layout earlier tlkit versions read.
    """
    if version not in VERSIONS:
        raise ValueError(f"version must be one of {', '.join(map(str, VERSIONS))}, found {version!r}")
    if version == 1:
        return _to_json_1(fsa)
    scalars = _scalars(fsa) | {
        "version": 2, "spot_version": fsa.spot_version, "tlkit_version": TLKIT_VERSION,
        "content_hash": fsa.content_hash, "initial": fsa.initial, "accepting": sorted(fsa.accepting),
        "trap": fsa.trap,
    }
    rendered = {k: _compact(v) for k, v in scalars.items() if k != "propositions"}
    rendered["propositions"] = _lines([_compact(item) for item in scalars["propositions"]])
    rendered["states"] = "[" + ", ".join(_dumps(s.name) for s in fsa.states) + "]"
    rendered["transitions"] = _transition_lines(fsa)
    return "{\n" + ",\n".join(f"  {jsonfile.dumps(key)}: {rendered[key]}" for key in sorted(rendered)) + "\n}\n"


def _lines(items: list[str]) -> str:
    if not items:
        return "[]"
    return "[\n" + ",\n".join("    " + item for item in items) + "\n  ]"


def _transition_lines(fsa: FSA) -> str:
    """One line per state: its cubes as ``target,mask,value`` triples (array operations only)."""
    arrays = fsa.edge_arrays()
    edge = arrays.cube_edge
    owner = arrays.source[edge]
    last = np.r_[owner[1:] != owner[:-1], True]  # a state's last cube
    ends = np.where(last, "],\n    [", ",").astype(object)
    text = join_columns([int_texts(arrays.target[edge]), ",", int_texts(arrays.mask), ",", int_texts(arrays.value),
                         ends])
    return "[\n    [" + text[:-len(",\n    [")] + "\n  ]"


def _to_json_1(fsa: FSA) -> str:
    scalars, lists = _scalars(fsa), _list_items(fsa)
    digest = fsa._memo("content_hash", lambda: _digest(scalars, lists))
    fields: dict[str, Any] = scalars | {
        "spot_version": fsa.spot_version, "tlkit_version": TLKIT_VERSION, "content_hash": digest,
    }
    rendered = {k: (_lines([_compact(item) for item in v]) if isinstance(v, list) else _compact(v))
                for k, v in fields.items()}
    rendered |= {k: ("[\n    " + spaced + "\n  ]" if spaced else "[]") for k, (_, spaced) in lists.items()}
    return "{\n" + ",\n".join(f"  {jsonfile.dumps(key)}: {rendered[key]}" for key in sorted(rendered)) + "\n}\n"


def _compact(value: Any) -> str:
    return jsonfile.dumps(value, sort_keys=True, ensure_ascii=False, separators=(", ", ": "))


def save(fsa: FSA, path: str | os.PathLike[str]) -> Path:
    """Write the FSA file atomically (a failure leaves no partial file)."""
    return atomic_write(path, to_json(fsa))


def load(path: str | os.PathLike[str], *, max_states: int = DEFAULT_MAX_FILE_STATES) -> FSA:
    """Read and validate an FSA file (see :func:`from_json`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InvalidAutomatonError(f"{path}: not a UTF-8 text file") from error
    try:
        return from_json(text, max_states=max_states)
    except (InvalidAutomatonError, AutomatonTooLargeError) as error:
        raise type(error)(f"{path}: {error}") from error


def from_json(text: str, *, verify_hash: bool = True, max_states: int = DEFAULT_MAX_FILE_STATES) -> FSA:
    """Rebuild an FSA from its file, refusing anything malformed.

    Reading is linear in the file's size and the transition table's.

    Args:
        text: the file's text.
        verify_hash: refuse a file whose ``content_hash`` does not match its content
            (hand-edited or damaged); pass False to accept hand-written files.
        max_states: refuse (before building anything) a file with more states.

    Raises:
        InvalidAutomatonError: the message names the offending field, e.g.
            ``edges[3].guard: ...`` or ``version: 2 is newer than ...``.
        AutomatonTooLargeError: more than ``max_states`` states.
    """
    try:
        doc = jsonfile.loads(text)
    except jsonfile.JSONError as error:
        raise InvalidAutomatonError(str(error)) from None
    _check_header(doc)
    if doc["version"] == 1:
        return _from_json_1(doc, verify_hash, max_states)
    return _from_json_2(doc, verify_hash, max_states)


def _too_many(count: int, max_states: int) -> None:
    if count > max_states:
        raise AutomatonTooLargeError(
            f"states: the file has {count:,} states, over the limit of {max_states:,} for reading "
            "(max_states; --max-states on the command line)"
        )


def _hash_mismatch() -> InvalidAutomatonError:
    return InvalidAutomatonError(
        "content_hash: does not match the file's content (edited by hand or damaged); "
        "re-create the file with 'tlkit compile'"
    )


def _from_json_1(doc: dict[str, Any], verify_hash: bool, max_states: int) -> FSA:
    _check_fields(doc, _FIELDS, "")
    _too_many(len(doc["states"]), max_states)
    fast = _from_json_1_arrays(doc, verify_hash)
    if fast is not None:
        return fast
    content = {k: v for k, v in doc.items() if k != "content_hash" and k not in _PROVENANCE}
    if verify_hash and _hash(content) != doc["content_hash"]:
        raise _hash_mismatch()
    propositions = _read_propositions(doc["propositions"])
    states = _read_states(doc["states"])
    cosafe = _read_formula(doc["formula"])
    edges, table = _read_edges(doc["edges"], propositions, states)
    sinks = frozenset(np.flatnonzero((table == np.arange(len(states))[:, None]).all(axis=1)).tolist())
    for s in states:
        if s.trap and (s.accepting or s.id not in sinks):
            raise InvalidAutomatonError(f"states[{s.id}].trap: state {s.name!r} is not a rejecting sink")
    table.setflags(write=False)
    fsa = FSA(
        doc["formula"], doc["spot_formula"], propositions, states, cosafe, doc["spot_version"],
        sinks, DenseDelta(table), edges,
    )
    _check_properties(doc["properties"], fsa)
    return fsa


def _from_json_1_arrays(doc: dict[str, Any], verify_hash: bool) -> FSA | None:
    """Version 1 with array operations, for a file whose edges are the ones tlkit derives from
    its table (every file tlkit wrote): the guard texts are parsed all at once on their bytes
    (:func:`_guard_arrays`), the table filled cube by cube, and the file's edges then compared
    with those derived from the table, text for text. None when anything differs or is wrong
    (a field, a range, a clash, a guard of another shape): :func:`_from_json_1` then reads the
    file edge by edge, finding and naming what is wrong, or keeping guards as written."""
    try:
        propositions = _read_propositions(doc["propositions"])
        states = _read_states(doc["states"])
        cosafe = _read_formula(doc["formula"])
    except InvalidAutomatonError:
        return None
    n, n_props = len(states), len(propositions)
    columns = _edge_columns(doc["edges"], n)
    if columns is None or n << n_props > MAX_FILE_ENTRIES:
        return None
    source, target, texts, order = columns
    distinct = dict(zip(dict.fromkeys(texts), itertools.count()))  # each distinct text parsed once
    code = np.fromiter(map(distinct.__getitem__, texts), dtype=np.int64, count=len(texts))
    literals = shown_names(list(propositions))
    parsed = _guard_arrays(list(distinct), literals)
    if parsed is None:
        return None
    start, mask, value = parsed  # the cubes of distinct text k are start[k]:start[k + 1]
    counts = np.diff(start)[code]
    cube = np.repeat(start[code] - np.r_[0, np.cumsum(counts)[:-1]], counts) + np.arange(int(counts.sum()))
    table, clash = fill_table(n, n_props, np.repeat(source, counts), np.repeat(target, counts), mask[cube], value[cube])
    if clash is not None or _missing(table) is not None:
        return None
    sinks = frozenset(np.flatnonzero((table == np.arange(n)[:, None]).all(axis=1)).tolist())
    if any(s.trap and (s.accepting or s.id not in sinks) for s in states):
        return None
    table.setflags(write=False)
    fsa = FSA(doc["formula"], doc["spot_formula"], propositions, states, cosafe, doc["spot_version"],
              sinks, DenseDelta(table))
    in_order = bool((order == np.arange(order.size)).all())
    if (counts == 1).all():  # every guard one cube: the cube is the edge's own set of valuations and its ISOP
        first = cube[np.r_[0, np.cumsum(counts)[:-1]]] if in_order else cube[np.r_[0, np.cumsum(counts)[:-1]]][order]
        fsa._cache["edge_arrays"] = EdgeCubes(source[order], target[order], np.arange(order.size + 1, dtype=np.int64),
                                              mask[first], value[first])
    derived = fsa.edge_arrays()
    if not (np.array_equal(source[order], derived.source) and np.array_equal(target[order], derived.target)):
        return None
    shown = fsa.guard_texts()
    if shown != (texts if in_order else [texts[i] for i in order.tolist()]):
        return None
    fsa._cache["n_edges"] = derived.n_edges
    if verify_hash:
        canonical = in_order and _scalars(fsa) == {
            key: doc[key] for key in ("format", "version", "formula", "spot_formula", "propositions", "properties")
        } and doc["states"] == _content_states(fsa)
        # a file in tlkit's order holds exactly the content the hash is taken over
        digest = fsa.content_hash if canonical else _hash(
            {k: v for k, v in doc.items() if k != "content_hash" and k not in _PROVENANCE}
        )
        if digest != doc["content_hash"]:
            raise _hash_mismatch()
    _check_properties(doc["properties"], fsa)
    return fsa


def _content_states(fsa: FSA) -> list[dict[str, Any]]:
    return [{"id": s.id, "name": s.name, "initial": s.initial, "accepting": s.accepting, "trap": s.trap}
            for s in fsa.states]


def _edge_columns(items: list[Any], n: int) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray] | None:
    """The edges' sources, targets and guard texts, checked on whole columns, and the order
    that sorts them by source and target; None when any item is not exactly ``{"guard":
    str, "source": int, "target": int}`` with states in range and no pair twice (the
    edge-by-edge reader names it)."""
    if set(map(type, items)) - {dict} or set(map(len, items)) - {len(_EDGE_FIELDS)}:
        return None
    try:
        rows = list(map(_EDGE_GETTER, items))
    except KeyError:
        return None
    if not rows:
        return None
    sources, targets, texts = zip(*rows, strict=True)
    if set(map(type, sources)) != {int} or set(map(type, targets)) != {int} or set(map(type, texts)) != {str}:
        return None
    try:
        source, target = np.array(sources, dtype=np.int64), np.array(targets, dtype=np.int64)
    except OverflowError:
        return None
    if min(source.min(), target.min()) < 0 or max(source.max(), target.max()) >= n:
        return None
    pair = source * n + target
    order = np.argsort(pair, kind="stable")
    if (pair[order][1:] == pair[order][:-1]).any():
        return None
    return source, target, list(texts), order


_EDGE_GETTER = operator.itemgetter("source", "target", "guard")


def _guard_arrays(texts: list[str], literals: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The cubes of guard texts in the shape tlkit prints (``l & l | l & l``, literals
    ``name`` / ``!name`` with the names as :func:`automata.guards.shown_names` prints them,
    or ``true``), from array operations on the bytes of all texts at once: ``(start, mask,
    value)`` with text ``k``'s cubes at ``start[k]:start[k + 1]``. None for any other shape
    (a literal that is not a proposition, ``false``, a proposition twice in a cube, a line
    break in a text), which the edge-by-edge reader parses."""
    if not texts:
        return np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    joined = "\n".join(texts)
    if joined.count("\n") != len(texts) - 1:
        return None
    data = np.frombuffer(joined.encode("utf-8"), dtype=np.uint8)
    space = data == 32
    sign = (data == ord("&")) | (data == ord("|"))
    # a separator " & " or " | ": its sign, with a space on either side
    at = np.flatnonzero(sign[1:-1] & space[:-2] & space[2:]) + 1 if data.size > 2 else np.zeros(0, np.int64)
    bar = at[data[at] == ord("|")]
    newline = np.flatnonzero(data == 10)
    # tokens run between separators (" & ", " | ", a line break)
    token_end = np.sort(np.r_[at - 1, newline, data.size])
    token_start = np.sort(np.r_[0, at + 2, newline + 1])
    length = token_end - token_start
    if (length <= 0).any():
        return None
    width = int(length.max())
    words = sorted({*literals, *("!" + x for x in literals), "true"}, key=lambda x: x.encode("utf-8"))
    encoded = [x.encode("utf-8") for x in words]
    if width > 256 or max(map(len, encoded)) > 256:
        return None
    width = max(width, max(map(len, encoded)))
    grid = np.zeros((length.size, width), dtype=np.uint8)
    for j in range(int(length.max())):
        has = length > j
        grid[has, j] = data[token_start[has] + j]
    tokens = grid.view(f"S{width}").reshape(-1)
    known = np.array(encoded, dtype=f"S{width}")
    where = np.searchsorted(known, tokens).clip(max=known.size - 1)
    if (known[where] != tokens).any():
        return None  # not a literal of these propositions
    meaning = [(0, 0) if x == "true" else (1 << literals.index(x.lstrip("!")), 0 if x.startswith("!") else 1)
               for x in words]
    bit = np.array([m[0] for m in meaning], dtype=np.int64)[where]
    positive = np.array([m[1] for m in meaning], dtype=np.int64)[where]
    # each token's cube: the separators " | " and line breaks before it
    boundary = np.sort(np.r_[bar, newline])
    cube_of = np.searchsorted(boundary, token_start)
    n_cubes = boundary.size + 1
    per_cube = np.bincount(cube_of, minlength=n_cubes)  # at least one token each: tokens are not empty
    if (bit == 0).any() and (per_cube[cube_of[bit == 0]] != 1).any():
        return None  # "true" beside a literal
    first = np.r_[0, np.cumsum(per_cube)[:-1]]  # tokens come in order, so each cube's are consecutive
    mask = np.bitwise_or.reduceat(bit, first)
    value = np.bitwise_or.reduceat(bit * positive, first)
    if (np.add.reduceat(bit, first) != mask).any():
        return None  # a proposition twice in one cube
    start = np.r_[np.searchsorted(boundary, np.r_[0, newline + 1]), n_cubes].astype(np.int64)
    return start, mask, value


def _from_json_2(doc: dict[str, Any], verify_hash: bool, max_states: int) -> FSA:
    """Version 2: every check on whole arrays; the edges are kept as arrays (no object per
    edge) when their guards are the ones tlkit derives from the table, as tlkit writes them."""
    _check_fields(doc, _FIELDS_2, "")
    names = doc["states"]
    n = len(names)
    _too_many(n, max_states)
    propositions = _read_propositions(doc["propositions"])
    states = _read_states_2(names, doc["initial"], doc["accepting"], doc["trap"])
    cosafe = _read_formula(doc["formula"])
    arrays = _read_transitions(doc["transitions"], n, len(propositions))
    table = _tabulate_2(arrays, states, propositions)
    sinks = frozenset(np.flatnonzero((table == np.arange(n)[:, None]).all(axis=1)).tolist())
    trap = doc["trap"]
    if trap is not None and (states[trap].accepting or trap not in sinks):
        raise InvalidAutomatonError(f"trap: state {states[trap].name!r} is not a rejecting sink")
    table.setflags(write=False)
    delta: DenseDelta | LetterDelta = DenseDelta(table)
    if table.shape[1] >= LETTERS_FROM:  # wide rows: keep the table over letters, if they are few
        columns, letters = distinct_columns(table)
        if keeps_letters(columns.shape[1], table.shape[1]):
            delta = LetterDelta(columns, letters)
    fsa = FSA(doc["formula"], doc["spot_formula"], propositions, states, cosafe, doc["spot_version"],
              sinks, delta)
    if arrays.single():  # every guard one cube: the cube is the edge's own set of valuations and its ISOP
        fsa._cache["edge_arrays"] = arrays
    elif not _same_edges(fsa.edge_arrays(), arrays):  # guards written otherwise: kept as written
        given = tuple(
            Edge(q, t, cubes_formula(arrays.cubes(e), list(propositions)))
            for e, (q, t) in enumerate(zip(arrays.source.tolist(), arrays.target.tolist(), strict=True))
        )
        fsa = FSA(doc["formula"], doc["spot_formula"], propositions, states, cosafe, doc["spot_version"],
                  sinks, delta, given)
    fsa._cache["n_edges"] = arrays.n_edges
    _check_properties(doc["properties"], fsa)
    if verify_hash and fsa.content_hash != doc["content_hash"]:
        raise _hash_mismatch()
    return fsa


def _same_edges(a: EdgeCubes, b: EdgeCubes) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("source", "target", "start", "mask", "value"))


def _read_states_2(names: list[Any], initial: int, accepting: list[Any], trap: int | None) -> tuple[State, ...]:
    n = len(names)
    if not n:
        raise InvalidAutomatonError("states: an automaton has at least one state")
    if set(map(type, names)) != {str} or len(set(names)) != n or "" in names:
        seen: set[Any] = set()
        for i, name in enumerate(names):
            if not isinstance(name, str):
                raise InvalidAutomatonError(f"states[{i}]: expected a state name (str), found {_shown(name)[:60]}")
            if not name or name in seen:
                raise InvalidAutomatonError(f"states[{i}]: {name!r} is empty or used twice")
            seen.add(name)
    if not 0 <= initial < n:
        raise InvalidAutomatonError(f"initial: {initial} is not a state id (0..{n - 1})")
    if trap is not None and not 0 <= trap < n:
        raise InvalidAutomatonError(f"trap: {trap} is not a state id (0..{n - 1})")
    final = set()
    for i, q in enumerate(accepting):
        if type(q) is not int or not 0 <= q < n:
            raise InvalidAutomatonError(f"accepting[{i}]: expected a state id (0..{n - 1}), found {_shown(q)[:60]}")
        if q in final:
            raise InvalidAutomatonError(f"accepting[{i}]: state {q} listed twice")
        final.add(q)
    return tuple(State(i, name, i == initial, i in final, i == trap) for i, name in enumerate(names))


def _read_transitions(rows: list[Any], n: int, n_props: int) -> EdgeCubes:
    """The ``transitions`` field as edges and cubes, every check on whole arrays."""
    if len(rows) != n:
        raise InvalidAutomatonError(f"transitions: {len(rows):,} rows for {n:,} states (one row per state)")
    if n << n_props > MAX_FILE_ENTRIES:
        raise AutomatonTooLargeError(
            f"the file describes {n:,} states over {n_props} propositions, too large to tabulate "
            f"({n << n_props:,} entries; limit {MAX_FILE_ENTRIES:,})"
        )
    if set(map(type, rows)) != {list}:
        q = next(i for i, row in enumerate(rows) if type(row) is not list)
        raise InvalidAutomatonError(f"transitions[{q}]: expected a list of target, mask, value triples, "
                                    f"found {_shown(rows[q])[:60]}")
    lengths = np.fromiter(map(len, rows), dtype=np.int64, count=n)
    bad = np.flatnonzero((lengths % 3 != 0) | (lengths == 0))
    if bad.size:
        q = int(bad[0])
        raise InvalidAutomatonError(f"transitions[{q}]: expected target, mask, value triples (a multiple of 3 "
                                    f"numbers, at least one triple), found {lengths[q]} numbers")
    flat = list(itertools.chain.from_iterable(rows))
    if set(map(type, flat)) != {int}:
        k = next(i for i, x in enumerate(flat) if type(x) is not int)
        q, at = _position(lengths, k)
        raise InvalidAutomatonError(f"transitions[{q}][{at}]: expected an integer, found {_shown(flat[k])[:60]}")
    try:
        cubes = np.array(flat, dtype=np.int64).reshape(-1, 3)
    except OverflowError:
        k = next(i for i, x in enumerate(flat) if not -(1 << 63) <= x < 1 << 63)
        q, at = _position(lengths, k)
        raise InvalidAutomatonError(f"transitions[{q}][{at}]: {flat[k]} is out of range") from None
    target, mask, value = cubes[:, 0], cubes[:, 1], cubes[:, 2]
    source = np.repeat(np.arange(n, dtype=np.int64), lengths // 3)
    width = 1 << n_props
    checks = (
        ((target < 0) | (target >= n), 0, lambda x: f"{x} is not a state id (0..{n - 1})"),
        ((mask < 0) | (mask >= width), 1,
         lambda x: f"mask {x} names a proposition beyond the {n_props} listed (masks are below {width})"),
        ((value < 0) | (value & ~mask != 0), 2, lambda x: "value sets propositions outside its mask"),
    )
    for wrong, column, message in checks:
        if wrong.any():
            k = int(np.flatnonzero(wrong)[0])
            q, at = _position(lengths, 3 * k + column)
            raise InvalidAutomatonError(f"transitions[{q}][{at}]: {message(int(cubes[k, column]))}")
    same = source[1:] == source[:-1]
    back = np.flatnonzero(same & (target[1:] < target[:-1]))
    if back.size:
        q, at = _position(lengths, 3 * int(back[0] + 1))
        raise InvalidAutomatonError(f"transitions[{q}][{at}]: targets must come in increasing order "
                                    "(the cubes of one edge together)")
    new_edge = np.r_[True, ~same | (target[1:] != target[:-1])]
    start = np.r_[np.flatnonzero(new_edge), target.size].astype(np.int64)
    first = start[:-1]
    return EdgeCubes(source[first], target[first], start, mask, value)


def _position(lengths: np.ndarray, k: int) -> tuple[int, int]:
    """Row and index in the row of the ``k``-th number of the flattened transitions."""
    ends = np.cumsum(lengths)
    q = int(np.searchsorted(ends, k, side="right"))
    return q, k - int(ends[q] - lengths[q])


def _tabulate_2(arrays: EdgeCubes, states: tuple[State, ...], propositions: dict[str, str]) -> np.ndarray:
    edge = arrays.cube_edge
    table, clash = fill_table(len(states), len(propositions), arrays.source[edge], arrays.target[edge],
                              arrays.mask, arrays.value)
    if clash is not None:
        q = int(arrays.source[edge[clash.cube]])
        raise InvalidAutomatonError(
            f"transitions[{q}]: the cubes to {states[int(arrays.target[edge[clash.cube]])].name!r} and to "
            f"{states[clash.other_target].name!r} overlap on {_valuation_text(clash.valuation, propositions)} "
            "(the automaton must be deterministic)"
        )
    missing = _missing(table)
    if missing is not None:
        q, v = missing
        raise InvalidAutomatonError(
            f"transitions[{q}]: no cube of state {states[q].name!r} holds on {_valuation_text(v, propositions)} "
            "(the automaton must be complete)"
        )
    return table


def _missing(table: np.ndarray) -> tuple[int, int] | None:
    """The first ``(state, valuation)`` no edge covers, or None."""
    missing = np.flatnonzero(table.reshape(-1) < 0)
    return None if not missing.size else divmod(int(missing[0]), table.shape[1])


def _check_header(doc: Any) -> None:
    if not isinstance(doc, dict):
        raise InvalidAutomatonError(f"expected a JSON object, found {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        raise InvalidAutomatonError(f"format: expected {FORMAT!r}, found {doc.get('format')!r}")
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise InvalidAutomatonError(f"version: expected a positive integer, found {version!r}")
    if version > VERSION:
        raise InvalidAutomatonError(
            f"version: {version} is newer than this tlkit reads ({VERSION}); upgrade tlkit to read this file"
        )


def _check_fields(obj: Any, fields: dict[str, Any], where: str) -> None:
    if not isinstance(obj, dict):
        raise InvalidAutomatonError(f"{where or 'file'}: expected an object, found {type(obj).__name__}")
    prefix = f"{where}." if where else ""
    for key, kind in fields.items():
        if key not in obj:
            raise InvalidAutomatonError(f"{prefix}{key}: missing")
        value = obj[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        bad_bool = isinstance(value, bool) and bool not in kinds
        if bad_bool or not isinstance(value, kinds):
            names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
            raise InvalidAutomatonError(f"{prefix}{key}: expected {names}, found {_shown(value)[:60]}")
    extra = sorted(set(obj) - set(fields))
    if extra:
        raise InvalidAutomatonError(f"{prefix}{extra[0]}: unexpected field")


def _read_propositions(items: list[Any]) -> dict[str, str]:
    out: dict[str, str] = {}
    for i, item in enumerate(items):
        where = f"propositions[{i}]"
        _check_fields(item, {"name": str, "predicate": str}, where)
        name, text = item["name"], item["predicate"]
        try:
            Prop(name)
        except ValueError as error:
            raise InvalidAutomatonError(f"{where}.name: {error}") from error
        if name in out:
            raise InvalidAutomatonError(f"{where}.name: {name!r} listed twice")
        if text != name:
            try:
                atom = parse(text)
            except ParseError as error:
                raise InvalidAutomatonError(f"{where}.predicate: {error.reason} in {text!r}") from error
            if not isinstance(atom, Predicate):
                raise InvalidAutomatonError(f"{where}.predicate: expected a predicate like 'x <= 3', found {text!r}")
        out[name] = text
    return out


def _fields_fast(item: Any, fields: dict[str, Any], keys: frozenset[str]) -> bool:
    """True when ``item`` plainly has exactly ``fields`` with the right types (the common case);
    otherwise :func:`_check_fields` finds what is wrong."""
    return (
        type(item) is dict and item.keys() == keys
        and all(type(item[key]) is kind for key, kind in fields.items())
    )


_STATE_KEYS = frozenset(_STATE_FIELDS)
_EDGE_KEYS = frozenset(_EDGE_FIELDS)


def _read_states(items: list[Any]) -> tuple[State, ...]:
    if not items:
        raise InvalidAutomatonError("states: an automaton has at least one state")
    states = []
    seen: set[str] = set()
    for i, item in enumerate(items):
        if not _fields_fast(item, _STATE_FIELDS, _STATE_KEYS):
            _check_fields(item, _STATE_FIELDS, f"states[{i}]")
        if item["id"] != i:
            raise InvalidAutomatonError(f"states[{i}].id: expected {i} (states are listed by id), found {item['id']}")
        name = item["name"]
        if not name or name in seen:
            raise InvalidAutomatonError(f"states[{i}].name: {name!r} is empty or used twice")
        seen.add(name)
        states.append(State(i, name, item["initial"], item["accepting"], item["trap"]))
    if sum(s.initial for s in states) != 1:
        raise InvalidAutomatonError(f"states: exactly one state must be initial, found {sum(s.initial for s in states)}")
    if sum(s.trap for s in states) > 1:
        raise InvalidAutomatonError("states: at most one state may be the trap")
    return tuple(states)


def _read_formula(formula: str | None) -> bool | None:
    if formula is None:
        return None
    try:
        return is_cosafe(parse(formula))
    except ParseError as error:
        raise InvalidAutomatonError(f"formula: {error.reason} at column {error.column}") from error


def _read_edges(items: list[Any], propositions: dict[str, str], states: tuple[State, ...]):
    """Parse the guards and tabulate them, checking determinism and completeness.

    Linear in the file and the table: guards are parsed once per distinct text, and the
    table is written cube by cube (:func:`automata.tables.fill_table`).
    """
    n, n_props = len(states), len(propositions)
    if n << n_props > MAX_FILE_ENTRIES:
        raise AutomatonTooLargeError(
            f"the file describes {n:,} states over {n_props} propositions, too large to tabulate "
            f"({n << n_props:,} entries; limit {MAX_FILE_ENTRIES:,})"
        )
    index = {name: i for i, name in enumerate(propositions)}
    guards: dict[str, tuple[Any, list, Any]] = {}
    literals: dict = {}
    edges, pairs = [], set()
    cube_edge, cube_mask, cube_value = [], [], []
    for i, item in enumerate(items):
        if not _fields_fast(item, _EDGE_FIELDS, _EDGE_KEYS):
            _check_fields(item, _EDGE_FIELDS, f"edges[{i}]")
        source, target, text = item["source"], item["target"], item["guard"]
        if not (0 <= source < n and 0 <= target < n):
            key, value = ("source", source) if not 0 <= source < n else ("target", target)
            raise InvalidAutomatonError(f"edges[{i}].{key}: {value} is not a state id (0..{n - 1})")
        pair = source * n + target
        if pair in pairs:
            raise InvalidAutomatonError(f"edges[{i}]: a second edge from {source} to {target}; merge their guards")
        pairs.add(pair)
        parsed = guards.get(text)
        if parsed is None:
            parsed = guards[text] = _guard_cubes(text, index, n_props, literals, f"edges[{i}].guard")
        guard, cubes, shown = parsed
        for mask, value in cubes:
            cube_edge.append(i)
            cube_mask.append(mask)
            cube_value.append(value)
        edges.append(Edge(source, target, guard, shown))
    table = _tabulate(edges, cube_edge, cube_mask, cube_value, states, propositions)
    return tuple(sorted(edges, key=lambda e: (e.source, e.target))), table


def _guard_cubes(text: str, index: dict[str, int], n_props: int, literals: dict, where: str) -> tuple[Any, list, Any]:
    """The guard's formula, cubes, and its printed text when that is ``text`` itself."""
    fast = parse_sop(text, index, literals)
    if fast is not None:  # the shape tlkit prints, so to_text gives ``text`` back
        return fast[0], fast[1], text
    guard = _parse_guard(text, where)
    cubes = formula_cubes(guard, index)
    if cubes is None:  # any other Boolean shape: one full cube per valuation where it holds
        full = (1 << n_props) - 1
        cubes = [(full, int(v)) for v in np.flatnonzero(evaluate_guard(guard, index, n_props, where))]
    return guard, cubes, None


def _tabulate(edges, cube_edge, cube_mask, cube_value, states, propositions) -> np.ndarray:
    edge_of = np.array(cube_edge, dtype=np.int64)
    source = np.array([e.source for e in edges], dtype=np.int64)
    target = np.array([e.target for e in edges], dtype=np.int64)
    table, clash = fill_table(
        len(states), len(propositions), source[edge_of], target[edge_of],
        np.array(cube_mask, dtype=np.int64), np.array(cube_value, dtype=np.int64),
    )
    if clash is not None:  # blame the later of the two edges, as a reader of the file would
        one = int(edge_of[clash.cube])
        other = next(k for k, e in enumerate(edges) if (e.source, e.target) == (edges[one].source, clash.other_target))
        i, j = max(one, other), min(one, other)
        raise InvalidAutomatonError(
            f"edges[{i}].guard: overlaps the edge from {states[edges[j].source].name!r} to "
            f"{states[edges[j].target].name!r} on {_valuation_text(clash.valuation, propositions)} "
            "(the automaton must be deterministic)"
        )
    missing = _missing(table)
    if missing is not None:
        q, v = missing
        raise InvalidAutomatonError(
            f"edges: no edge from state {states[q].name!r} on {_valuation_text(v, propositions)} "
            "(the automaton must be complete)"
        )
    return table


def _parse_guard(text: str, where: str):
    try:
        return parse(text)
    except ParseError as error:
        raise InvalidAutomatonError(f"{where}: {error.reason} at column {error.column} in {text!r}") from error


def _valuation_text(v: int, propositions: dict[str, str]) -> str:
    true = [name for i, name in enumerate(propositions) if v >> i & 1]
    return "{" + ", ".join(true) + "}"


def _check_properties(stated: dict[str, Any], fsa: FSA) -> None:
    _check_fields(stated, _PROPERTY_FIELDS, "properties")
    actual = fsa.properties.as_dict()
    for key in _PROPERTY_FIELDS:
        if stated[key] != actual[key]:
            raise InvalidAutomatonError(
                f"properties.{key}: the file says {_shown(stated[key])}, the automaton has {_shown(actual[key])}"
            )
