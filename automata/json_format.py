"""The FSA file: deterministic JSON, both ways, validated field by field.

Layout (version 1; keys sorted, one state/edge/proposition per line, UTF-8)::

    {
      "content_hash": "<sha256 hex of the content below, provenance excluded>",
      "edges": [{"guard": "a & !b", "source": 0, "target": 1}, ...],
      "format": "tlkit-fsa",
      "formula": "F a & F b",          # as given (null if unknown)
      "properties": {"complete": true, "cosafe": true, "deterministic": true,
                     "n_edges": 9, "n_states": 4, "terminal": true},
      "propositions": [{"name": "a", "predicate": "a"}, {"name": "p0", "predicate": "x <= 3"}],
      "spot_formula": "(F \\"a\\") & (F \\"b\\")",   # as sent to Spot (null if unknown)
      "spot_version": "2.13",          # provenance
      "states": [{"accepting": false, "id": 0, "initial": true, "name": "q0", "trap": false}, ...],
      "tlkit_version": "0.1.0",        # provenance
      "version": 1
    }

``propositions`` is a list because its order is the bit order of valuations. Edges are
sorted by source then target, one per connected pair. The content hash covers every
field but itself and the two provenance fields (so the same automaton hashes alike
whichever tool version wrote it); it is SHA-256 over the compact sorted-key JSON of
those fields.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from automata.delta import DenseDelta
from automata.fsa import FSA, Edge, State
from automata.guards import evaluate_guard, formula_cubes, parse_sop
from automata.tables import fill_table
from tlkit import __version__ as TLKIT_VERSION
from tlkit import jsonfile
from tlkit.errors import AutomatonTooLargeError, InvalidAutomatonError, ParseError
from tlkit.files import atomic_write
from tlkit.formula import Predicate, Prop
from tlkit.normal import is_cosafe
from tlkit.parser import parse

__all__ = [
    "FORMAT", "VERSION", "DEFAULT_MAX_FILE_STATES", "to_json", "from_json", "load", "save", "content_hash", "document",
]

FORMAT = "tlkit-fsa"
VERSION = 1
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
_STATE_FIELDS = {"id": int, "name": str, "initial": bool, "accepting": bool, "trap": bool}
_EDGE_FIELDS = {"source": int, "target": int, "guard": str}
_PROPERTY_FIELDS = {
    "deterministic": bool, "complete": bool, "cosafe": (bool, type(None)), "terminal": bool,
    "n_states": int, "n_edges": int,
}


def _content(fsa: FSA) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "version": VERSION,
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


def _list_items(fsa: FSA) -> dict[str, tuple[list[str], list[str]]]:
    """The states' and edges' JSON objects, compact (for the hash) and spaced (for the file).

    Written by hand rather than by ``json.dumps`` per object: the same text (sorted keys,
    the same separators, tested against ``json.dumps``), at a fraction of the cost for
    files with 10^5-10^6 objects.
    """
    flag = {True: "true", False: "false"}
    states = [
        (flag[s.accepting], s.id, flag[s.initial], _dumps(s.name), flag[s.trap]) for s in fsa.states
    ]
    shown: dict[str, str] = {}
    edges = []
    for q, t, g in fsa.edge_records():
        text = shown.get(g)
        if text is None:
            text = shown[g] = _dumps(g)
        edges.append((text, q, t))
    out = {}
    for key, rows, pattern in (("states", states, _STATE_ITEM), ("edges", edges, _EDGE_ITEM)):
        compact = pattern.replace(", ", ",").replace("{c}", ":")
        spaced = pattern.replace("{c}", ": ")
        out[key] = ([compact.format(*r) for r in rows], [spaced.format(*r) for r in rows])
    return out


def _scalars(fsa: FSA) -> dict[str, Any]:
    return {
        "format": FORMAT, "version": VERSION, "formula": fsa.formula, "spot_formula": fsa.spot_formula,
        "propositions": [{"name": n, "predicate": p} for n, p in fsa.propositions.items()],
        "properties": fsa.properties.as_dict(),
    }


def _compact_text(scalars: dict[str, Any], lists: dict[str, tuple[list[str], list[str]]]) -> str:
    parts = {k: jsonfile.dumps(v, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
             for k, v in scalars.items()}
    parts |= {k: "[" + ",".join(compact) + "]" for k, (compact, _) in lists.items()}
    return "{" + ",".join(f"{jsonfile.dumps(k)}:{parts[k]}" for k in sorted(parts)) + "}"


def compute_content_hash(fsa: FSA) -> str:
    """SHA-256 (hex) of the FSA's content as the file stores it (:attr:`FSA.content_hash`
    keeps it once computed)."""
    text = _compact_text(_scalars(fsa), _list_items(fsa))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def content_hash(fsa: FSA) -> str:
    """SHA-256 (hex) of the FSA's content as the file stores it."""
    return fsa.content_hash


def document(fsa: FSA) -> dict[str, Any]:
    """The FSA file as a dictionary (what :func:`to_json` serializes)."""
    doc = _content(fsa)
    doc["spot_version"] = fsa.spot_version
    doc["tlkit_version"] = TLKIT_VERSION
    doc["content_hash"] = fsa.content_hash
    return doc


def to_json(fsa: FSA) -> str:
    """The FSA file text: deterministic (sorted keys, fixed order), ending in a newline.

    Top-level fields one per line, and each state, edge and proposition on a line of its
    own, so files read well and diff line by line. Linear in the number of edges.
    """
    scalars, lists = _scalars(fsa), _list_items(fsa)
    digest = fsa._memo(
        "content_hash", lambda: hashlib.sha256(_compact_text(scalars, lists).encode("utf-8")).hexdigest()
    )
    fields: dict[str, Any] = scalars | {
        "spot_version": fsa.spot_version, "tlkit_version": TLKIT_VERSION, "content_hash": digest,
    }
    rendered = {k: ([_compact(item) for item in v] if isinstance(v, list) else v) for k, v in fields.items()}
    rendered |= {k: spaced for k, (_, spaced) in lists.items()}
    lines = []
    for key in sorted(rendered):
        value = rendered[key]
        if isinstance(value, list) and value:
            items = ",\n".join("    " + item for item in value)
            lines.append(f"  {jsonfile.dumps(key)}: [\n{items}\n  ]")
        else:
            lines.append(f"  {jsonfile.dumps(key)}: {_compact(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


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
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise InvalidAutomatonError(f"not JSON: {error.msg} at line {error.lineno} column {error.colno}") from error
    _check_header(doc)
    _check_fields(doc, _FIELDS, "")
    if len(doc["states"]) > max_states:
        raise AutomatonTooLargeError(
            f"states: the file has {len(doc['states']):,} states, over the limit of {max_states:,} for reading "
            "(max_states; --max-states on the command line)"
        )
    content = {k: v for k, v in doc.items() if k != "content_hash" and k not in _PROVENANCE}
    if verify_hash and _hash(content) != doc["content_hash"]:
        raise InvalidAutomatonError(
            "content_hash: does not match the file's content (edited by hand or damaged); "
            "re-create the file with 'tlkit compile'"
        )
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
    missing = np.flatnonzero(table.reshape(-1) < 0)
    if missing.size:
        q, v = divmod(int(missing[0]), table.shape[1])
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
