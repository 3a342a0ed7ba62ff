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
from automata.guards import cube_valuations, evaluate_guard, formula_cubes, parse_sop
from tlkit import __version__ as TLKIT_VERSION
from tlkit.errors import AutomatonTooLargeError, InvalidAutomatonError, ParseError
from tlkit.files import atomic_write
from tlkit.formula import Predicate, Prop
from tlkit.normal import is_cosafe
from tlkit.parser import parse

__all__ = ["FORMAT", "VERSION", "to_json", "from_json", "load", "save", "content_hash", "document"]

FORMAT = "tlkit-fsa"
VERSION = 1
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
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def compute_content_hash(fsa: FSA) -> str:
    """SHA-256 (hex) of the FSA's content as the file stores it (:attr:`FSA.content_hash`
    keeps it once computed)."""
    return _hash(_content(fsa))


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
    own, so files read well and diff line by line.
    """
    lines = []
    for key, value in sorted(document(fsa).items()):
        if isinstance(value, list) and value:
            items = ",\n".join("    " + _compact(item) for item in value)
            lines.append(f"  {json.dumps(key)}: [\n{items}\n  ]")
        else:
            lines.append(f"  {json.dumps(key)}: {_compact(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def _compact(value: Any) -> str:
    return json.dumps(value, sort_keys=True, ensure_ascii=False, separators=(", ", ": "))


def save(fsa: FSA, path: str | os.PathLike[str]) -> Path:
    """Write the FSA file atomically (a failure leaves no partial file)."""
    return atomic_write(path, to_json(fsa))


def load(path: str | os.PathLike[str]) -> FSA:
    """Read and validate an FSA file (see :func:`from_json`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InvalidAutomatonError(f"{path}: not a UTF-8 text file") from error
    try:
        return from_json(text)
    except InvalidAutomatonError as error:
        raise InvalidAutomatonError(f"{path}: {error}") from error


def from_json(text: str, *, verify_hash: bool = True) -> FSA:
    """Rebuild an FSA from its file, refusing anything malformed.

    Args:
        text: the file's text.
        verify_hash: refuse a file whose ``content_hash`` does not match its content
            (hand-edited or damaged); pass False to accept hand-written files.

    Raises:
        InvalidAutomatonError: the message names the offending field, e.g.
            ``edges[3].guard: ...`` or ``version: 2 is newer than ...``.
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise InvalidAutomatonError(f"not JSON: {error.msg} at line {error.lineno} column {error.colno}") from error
    _check_header(doc)
    _check_fields(doc, _FIELDS, "")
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
            raise InvalidAutomatonError(f"{prefix}{key}: expected {names}, found {json.dumps(value)[:60]}")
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


def _read_states(items: list[Any]) -> tuple[State, ...]:
    if not items:
        raise InvalidAutomatonError("states: an automaton has at least one state")
    states = []
    for i, item in enumerate(items):
        where = f"states[{i}]"
        _check_fields(item, _STATE_FIELDS, where)
        if item["id"] != i:
            raise InvalidAutomatonError(f"{where}.id: expected {i} (states are listed by id), found {item['id']}")
        states.append(State(i, item["name"], item["initial"], item["accepting"], item["trap"]))
    names = [s.name for s in states]
    for i, name in enumerate(names):
        if not name or names.index(name) != i:
            raise InvalidAutomatonError(f"states[{i}].name: {name!r} is empty or used twice")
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
    """Parse the guards and tabulate them, checking determinism and completeness."""
    n, n_props = len(states), len(propositions)
    if n << n_props > MAX_FILE_ENTRIES:
        raise AutomatonTooLargeError(
            f"the file describes {n:,} states over {n_props} propositions, too large to tabulate "
            f"({n << n_props:,} entries; limit {MAX_FILE_ENTRIES:,})"
        )
    index = {name: i for i, name in enumerate(propositions)}
    table = np.full((n, 1 << n_props), -1, dtype=np.int64)
    edges, pairs = [], set()
    for i, item in enumerate(items):
        where = f"edges[{i}]"
        _check_fields(item, _EDGE_FIELDS, where)
        source, target = item["source"], item["target"]
        for key, value in (("source", source), ("target", target)):
            if not 0 <= value < n:
                raise InvalidAutomatonError(f"{where}.{key}: {value} is not a state id (0..{n - 1})")
        if (source, target) in pairs:
            raise InvalidAutomatonError(f"{where}: a second edge from {source} to {target}; merge their guards")
        pairs.add((source, target))
        fast = parse_sop(item["guard"], index)
        if fast is None:
            guard = _parse_guard(item["guard"], f"{where}.guard")
            valuations = _guard_valuations(guard, index, n_props, f"{where}.guard")
        else:
            guard, cubes = fast
            valuations = _cube_union(cubes, n_props)
        _fill(table, source, target, valuations, states, propositions, where)
        edges.append(Edge(source, target, guard))
    missing = np.argwhere(table < 0)
    if missing.size:
        q, v = (int(x) for x in missing[0])
        raise InvalidAutomatonError(
            f"edges: no edge from state {states[q].name!r} on {_valuation_text(v, propositions)} "
            "(the automaton must be complete)"
        )
    return tuple(sorted(edges, key=lambda e: (e.source, e.target))), table


def _parse_guard(text: str, where: str):
    try:
        return parse(text)
    except ParseError as error:
        raise InvalidAutomatonError(f"{where}: {error.reason} at column {error.column} in {text!r}") from error


def _guard_valuations(guard, index: dict[str, int], n_props: int, where: str) -> np.ndarray:
    cubes = formula_cubes(guard, index)
    if cubes is None:
        return np.flatnonzero(evaluate_guard(guard, index, n_props, where))
    return _cube_union(cubes, n_props)


def _cube_union(cubes: list, n_props: int) -> np.ndarray:
    if not cubes:
        return np.zeros(0, dtype=np.int64)
    if len(cubes) == 1:
        return cube_valuations(cubes[0], n_props)
    return np.unique(np.concatenate([cube_valuations(c, n_props) for c in cubes]))


def _fill(table, source: int, target: int, valuations: np.ndarray, states, propositions, where: str) -> None:
    existing = table[source, valuations]
    clash = valuations[existing >= 0]
    if clash.size:
        other = states[int(table[source, clash[0]])].name
        raise InvalidAutomatonError(
            f"{where}.guard: overlaps the edge from {states[source].name!r} to {other!r} on "
            f"{_valuation_text(int(clash[0]), propositions)} (the automaton must be deterministic)"
        )
    table[source, valuations] = target


def _valuation_text(v: int, propositions: dict[str, str]) -> str:
    true = [name for i, name in enumerate(propositions) if v >> i & 1]
    return "{" + ", ".join(true) + "}"


def _check_properties(stated: dict[str, Any], fsa: FSA) -> None:
    _check_fields(stated, _PROPERTY_FIELDS, "properties")
    actual = fsa.properties.as_dict()
    for key in _PROPERTY_FIELDS:
        if stated[key] != actual[key]:
            raise InvalidAutomatonError(
                f"properties.{key}: the file says {json.dumps(stated[key])}, the automaton has {json.dumps(actual[key])}"
            )
