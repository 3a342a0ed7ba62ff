"""The FSA value: an immutable, complete, deterministic automaton over finite words.

Definition 4 of the paper: states, an initial state, final states and transitions whose
guards are propositional formulas. Valuations are sets of true proposition names; inside,
a valuation is the integer whose bit ``i`` is set iff ``proposition_names[i]`` holds, and
the transition function is a table (or a product of small tables, see
:mod:`automata.delta`). Edges, guards and properties are derived from it on first use.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from automata.delta import DenseDelta, LetterDelta, ProductDelta, letter_view
from automata.dot_format import to_dot
from automata.guards import (
    Cube,
    EdgeCubes,
    LetterClasses,
    cubes_formula,
    edge_cubes,
    guard_columns,
    guard_cubes,
    guard_texts,
    row_guards,
    shown_names,
)
from automata.validation import check_fsa
from automata.valuation import valuation_index
from tlkit.errors import AutomatonTooLargeError, TraceError
from tlkit.formula import FALSE, Formula, Prop, disjoin
from tlkit.normal import is_cosafe
from tlkit.parser import parse
from tlkit.printer import to_text
from tlkit.semantics import satisfies

__all__ = ["State", "Edge", "Properties", "FSA", "DEFAULT_MAX_TABLE_ENTRIES"]

#: Default limit of :meth:`FSA.transition_table` (entries; 8 bytes each).
DEFAULT_MAX_TABLE_ENTRIES = 1 << 25
#: How tlkit prints a guard's cubes (:func:`automata.guards.guard_texts`).
_TLKIT_GUARDS = {"sep": " & ", "empty": "true", "either": " | ", "none": "false"}
#: A factored automaton with a table up to this size steps through the (cached) table.
_STEP_TABLE_ENTRIES = 1 << 22


@dataclass(frozen=True, slots=True)
class State:
    """One automaton state. ``trap`` marks the rejecting sink (at most one per FSA)."""

    id: int
    name: str
    initial: bool
    accepting: bool
    trap: bool


@dataclass(frozen=True, slots=True)
class Edge:
    """A transition ``source -> target`` taken on the valuations where ``guard`` holds."""

    source: int
    target: int
    guard: Formula
    #: ``to_text(guard)`` when the maker already has it (a file's reader), else None.
    known_text: str | None = field(default=None, compare=False, repr=False)

    @property
    def text(self) -> str:
        """The guard in tlkit's syntax, e.g. ``a & !b``."""
        return to_text(self.guard) if self.known_text is None else self.known_text


@dataclass(frozen=True, slots=True)
class Properties:
    """Facts about an FSA, as stored in its file.

    Attributes:
        deterministic: at most one edge holds on each valuation (always true here).
        complete: some edge holds on each valuation (always true here).
        cosafe: the formula is syntactically co-safe (None without a formula).
        terminal: every accepting state is absorbing, so a run may stop on acceptance.
        n_states: number of states.
        n_edges: number of edges (one per connected source/target pair).
    """

    deterministic: bool
    complete: bool
    cosafe: bool | None
    terminal: bool
    n_states: int
    n_edges: int

    def as_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.__slots__}


@dataclass(frozen=True, slots=True, eq=False)
class FSA:
    """A finite state automaton accepting the finite words of a formula.

    Build one with :func:`automata.translate`, :func:`automata.from_json` or
    :func:`automata.from_hoa`. Equality compares content (:attr:`content_hash`).

    Attributes:
        formula: the formula as given (None for an automaton read without one).
        spot_formula: the formula as sent to Spot.
        propositions: proposition name -> predicate text (a plain proposition maps to its
            own name), in bit order.
        states: the states, ``states[i].id == i``; state 0 is the initial state for
            automata made by tlkit.
        cosafe: whether the formula is syntactically co-safe (None without a formula).
        spot_version: the Spot version that made it (None if not made through Spot).
        sinks: the states all of whose edges loop back to themselves.
        delta: the transition function (:mod:`automata.delta`); use :meth:`step`,
            :meth:`run` or :meth:`transition_table` rather than this.
        given_edges: the edges as read from a file, kept verbatim (None when edges are
            derived from ``delta``).
    """

    formula: str | None
    spot_formula: str | None
    propositions: Mapping[str, str]
    states: tuple[State, ...]
    cosafe: bool | None
    spot_version: str | None
    sinks: frozenset[int]
    delta: DenseDelta | LetterDelta | ProductDelta = field(repr=False)
    given_edges: tuple[Edge, ...] | None = field(default=None, repr=False)
    # Derived tables and texts, private to this instance: never passed in, copied,
    # compared, hashed or shown (``dataclasses.replace`` and :meth:`evolve` start afresh).
    _cache: dict = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cache", {})
        object.__setattr__(self, "propositions", MappingProxyType(dict(self.propositions)))
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "sinks", frozenset(self.sinks))
        if self.given_edges is not None:
            object.__setattr__(self, "given_edges", tuple(self.given_edges))

        check_fsa(self)
        self._cache["initial"] = next(s.id for s in self.states if s.initial)
        self._cache["accepting"] = frozenset(s.id for s in self.states if s.accepting)
        self._cache["trap"] = next((s.id for s in self.states if s.trap), None)

    def evolve(self, **changes: Any) -> FSA:
        """A new FSA with some fields changed, validated like any other.

        A new ``delta`` drops the edges read from a file (they described the old one) and
        recomputes ``sinks`` unless given; a new ``formula`` recomputes ``cosafe``
        unless given. Nothing derived from ``self`` is carried over.

        Example:
            >>> from automata import translate
            >>> fsa = translate("F a")
            >>> named = fsa.evolve(formula="F(a)")
            >>> named.formula, named.cosafe, fsa.formula
            ('F(a)', True, 'F a')
        """
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self) if f.init})
        if unknown:
            raise TypeError(f"FSA has no field {unknown[0]!r}")
        if "delta" in changes:
            changes.setdefault("given_edges", None)
            changes.setdefault("sinks", _sink_states(changes["delta"]))
        if "formula" in changes and "cosafe" not in changes:
            changes["cosafe"] = _formula_cosafe(changes["formula"])
        return dataclasses.replace(self, **changes)

    def __copy__(self) -> FSA:
        return self  # an immutable value

    def __deepcopy__(self, memo: dict) -> FSA:
        return self

    def __getstate__(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init} | {
            "propositions": dict(self.propositions)
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)
        self.__post_init__()

    def _memo(self, key: Any, compute: Any) -> Any:
        """``compute()`` once per instance, kept in its private cache."""
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = compute()
            return value

    # -- structure ---------------------------------------------------------------------
    @property
    def proposition_names(self) -> tuple[str, ...]:
        """Bit order: valuation index ``v`` has bit ``i`` set iff name ``i`` holds."""
        return tuple(self.propositions)

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def initial(self) -> int:
        return self._cache["initial"]

    @property
    def accepting(self) -> frozenset[int]:
        return self._cache["accepting"]

    @property
    def trap(self) -> int | None:
        """The rejecting sink, or None if every state can still reach acceptance."""
        return self._cache["trap"]

    @property
    def accepting_sink(self) -> int | None:
        """The accepting sink (``qf``), or None."""
        return next((q for q in sorted(self.sinks) if self.states[q].accepting), None)

    def state_id(self, name: str) -> int:
        """The id of the state called ``name`` (e.g. ``"qf"``)."""
        for s in self.states:
            if s.name == name:
                return s.id
        raise KeyError(f"no state named {name!r}; states are {', '.join(s.name for s in self.states)}")

    # -- running -----------------------------------------------------------------------
    def valuation_index(self, valuation: Iterable[str] | Mapping[str, bool]) -> int:
        """The integer of a valuation given as a set of true names (or name -> bool)."""
        if isinstance(valuation, str):
            raise TraceError(f"a valuation is a set of proposition names, found the string {valuation!r}")
        if isinstance(valuation, Mapping):
            valuation = [name for name, value in valuation.items() if value]
        bits = self._cache.get("bits")
        if bits is None:
            bits = self._cache["bits"] = {name: 1 << i for i, name in enumerate(self.propositions)}
        index = 0
        for name in valuation:
            try:
                index |= bits[name]
            except (KeyError, TypeError):
                known = ", ".join(self.propositions) or "none"
                raise TraceError(f"unknown proposition {name!r} (the automaton's propositions: {known})") from None
        return index

    def step(self, state: int, valuation: Iterable[str] | Mapping[str, bool]) -> int:
        """The state after reading one valuation in ``state``."""
        self._check_state(state)
        return self._stepper()(state, self.valuation_index(valuation))

    def run(self, word: Sequence[Iterable[str]]) -> tuple[int, ...]:
        """The states visited on ``word``: ``len(word) + 1`` of them, the initial first."""
        step = self._stepper()
        state = self.initial
        visited = [state]
        for letter in word:
            state = step(state, self.valuation_index(letter))
            visited.append(state)
        return tuple(visited)

    def _stepper(self):
        """One-step function: a table lookup when the table is small, else the factored step."""
        found = self._cache.get("stepper")
        if found is None:
            if isinstance(self.delta, DenseDelta | LetterDelta):
                found = self.delta.step
            elif self.n_states << len(self.propositions) <= _STEP_TABLE_ENTRIES:
                table = self.transition_table()
                found = lambda state, valuation: int(table[state, valuation])  # noqa: E731
            else:
                found = self.delta.step
            self._cache["stepper"] = found
        return found

    def accepts(self, word: Sequence[Iterable[str]]) -> bool:
        """Whether the non-empty finite ``word`` satisfies the formula.

        Raises:
            TraceError: the word is empty (finite-trace semantics needs one step) or names
                an unknown proposition.
        """
        if len(word) == 0:
            raise TraceError("the word is empty: finite-trace semantics needs at least one step")
        return self.run(word)[-1] in self.accepting

    def trace_valuations(self, trace: Mapping[str, npt.ArrayLike]) -> np.ndarray:
        """The valuation integer at each step of a real-valued trace.

        A plain proposition holds where its signal is > 0; a predicate (``p0`` standing for
        ``x <= 3``) where its comparison does, as in :func:`tlkit.satisfies`.

        Args:
            trace: signal name -> array ``(T,)`` or ``(batch, T)``.

        Returns:
            Int array ``(T,)`` or ``(batch, T)``, ready for :meth:`run_indices`.
        """
        holds = [np.asarray(satisfies(Prop(name) if text == name else parse(text), trace, every_step=True), dtype=bool)
                 for name, text in self.propositions.items()]
        if not holds:  # no propositions: every step reads the empty valuation
            shapes = [np.shape(value) for value in trace.values()]
            if not shapes or not shapes[0] or shapes[0][-1] == 0:
                raise TraceError("the trace has no steps")
            return np.zeros(shapes[0], dtype=np.int64)
        return valuation_index(np.stack(np.broadcast_arrays(*holds), axis=-1))

    def run_indices(self, valuations: np.ndarray, *, max_entries: int = DEFAULT_MAX_TABLE_ENTRIES) -> np.ndarray:
        """Runs on many words at once, given as valuation integers.

        Args:
            valuations: int array ``(T,)`` or ``(batch, T)``.

        Returns:
            States, shape ``(T + 1,)`` or ``(batch, T + 1)``; column 0 is the initial state.
        """
        word = np.asarray(valuations, dtype=np.int64)
        if word.ndim not in (1, 2) or (word.size and (word.min() < 0 or word.max() >= 1 << len(self.propositions))):
            raise TraceError(f"valuations must be (T,) or (batch, T) ints in [0, 2**{len(self.propositions)})")
        table = self.transition_table(max_entries=max_entries)
        batch = word.reshape(-1, word.shape[-1]) if word.ndim == 2 else word[None, :]
        out = np.empty((batch.shape[0], batch.shape[1] + 1), dtype=np.int64)
        out[:, 0] = self.initial
        for t in range(batch.shape[1]):
            out[:, t + 1] = table[out[:, t], batch[:, t]]
        return out if word.ndim == 2 else out[0]

    def transition_table(self, *, max_entries: int = DEFAULT_MAX_TABLE_ENTRIES) -> np.ndarray:
        """The read-only int64 table ``(n_states, 2**n_props)`` of next states.

        Raises:
            AutomatonTooLargeError: the table would have more than ``max_entries`` entries.
        """
        entries = self.n_states << len(self.propositions)
        if entries > max_entries:
            raise AutomatonTooLargeError(
                f"the transition table would have {self.n_states:,} x 2^{len(self.propositions)} = "
                f"{entries:,} entries, over the limit of {max_entries:,} (max_entries)"
            )
        table = self._cache.get("table")
        if table is None:
            table = np.ascontiguousarray(self.delta.full(), dtype=np.int64)
            table.setflags(write=False)
            self._cache["table"] = table
        return table

    # -- edges and guards --------------------------------------------------------------
    def _check_state(self, state: int) -> None:
        if not (isinstance(state, int | np.integer) and 0 <= state < self.n_states):
            raise IndexError(f"state {state!r} is not in 0..{self.n_states - 1}")

    def _guard(self, cubes: Sequence[Cube]) -> Formula:
        return cubes_formula(cubes, self.proposition_names)

    def out_edges(self, state: int) -> tuple[Edge, ...]:
        """The edges leaving ``state``, by target id."""
        self._check_state(state)
        key = ("out_edges", int(state))
        found = self._cache.get(key)
        if found is None:
            if self.given_edges is not None or "edges" in self._cache:
                found = tuple(e for e in self.edges if e.source == state)
            else:
                row = self.delta.rows(np.array([state]))
                found = tuple(Edge(int(state), t, self._guard(c)) for t, c in row_guards(row)[0])
            self._cache[key] = found
        return found

    @property
    def edges(self) -> tuple[Edge, ...]:
        """Every edge, by source then target id (derived on first use for large automata)."""
        if self.given_edges is not None:
            return self.given_edges
        cached = self._cache.get("edges")
        if cached is None:
            cached = tuple(self._derive_edges())
            self._cache["edges"] = cached
        return cached

    def _derive_edges(self) -> Iterable[Edge]:
        arrays = self.edge_arrays()
        for e, (q, t) in enumerate(zip(arrays.source.tolist(), arrays.target.tolist(), strict=True)):
            yield Edge(q, t, self._guard(arrays.cubes(e)))

    def state_masks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(accepting, trap, terminal)`` boolean ``(n_states,)`` masks.

        ``terminal`` is where an episode ends: the trap, and the accepting states when they are
        absorbing (``properties.terminal``, as for co-safe specs).
        """
        accepting = np.zeros(self.n_states, dtype=bool)
        accepting[list(self.accepting)] = True
        trap = np.zeros(self.n_states, dtype=bool)
        if self.trap is not None:
            trap[self.trap] = True
        return accepting, trap, trap | (accepting if self.properties.terminal else False)

    def progress_guard(self, state: int, *, simplify: bool = True) -> Formula:
        """The paper's D_phi^q (eq. 3.10): what moves ``state`` to another non-trap state.

        Args:
            state: the automaton state q.
            simplify: give an irredundant sum of products of the disjunction (its
                robustness is the reward, and ``a | b`` rewards better than the
                disjunction of cubes ``a & !b | !a & b | a & b``); False gives the plain
                disjunction of the edge guards.

        Returns:
            A propositional formula; ``false`` when no such edge exists (qf, trap).
        """
        self._check_state(state)
        key = ("progress_guard", int(state), simplify)
        found = self._cache.get(key)
        if found is None:
            found = self._cache[key] = self._progress_guard(int(state), simplify)
        return found

    def _progress_guard(self, state: int, simplify: bool) -> Formula:
        row = self.delta.rows(np.array([state]))[0]
        member = (row != state) & (row != (-1 if self.trap is None else self.trap))
        if not member.any():
            return FALSE
        if simplify:
            return self._guard(guard_cubes(member))
        targets = set(row[member].tolist())
        return disjoin([e.guard for e in self.out_edges(state) if e.target in targets])

    def edge_records(self) -> Iterable[tuple[int, int, str]]:
        """``(source, target, guard text)`` of every edge, in order, without building
        formulas (the exports use this; it is fast for automata with many edges)."""
        if self.given_edges is not None or "edges" in self._cache:
            yield from ((e.source, e.target, e.text) for e in self.edges)
            return
        arrays = self.edge_arrays()
        yield from zip(arrays.source.tolist(), arrays.target.tolist(), self.guard_texts(), strict=True)

    def guard_texts(self, *, quote=None) -> list[str]:
        """Every edge's guard in tlkit's syntax, in :meth:`edge_arrays` order (derived from the
        table, not the edges read from a file). ``quote`` (default: none) is applied to each
        printed name, e.g. to write the texts inside JSON strings."""
        return guard_texts(self.edge_arrays(), *self._literals(quote), **_TLKIT_GUARDS)

    def guard_columns(self, *, quote=None) -> list[np.ndarray]:
        """:meth:`guard_texts` as columns of pieces (:func:`automata.guards.join_columns`)."""
        return guard_columns(self.edge_arrays(), *self._literals(quote), **_TLKIT_GUARDS)

    def _literals(self, quote) -> tuple[list[str], list[str]]:
        shown = shown_names(self.proposition_names)
        if quote is not None:
            shown = [quote(name) for name in shown]
        return shown, ["!" + name for name in shown]

    def edge_cubes(self) -> Iterable[tuple[int, int, list[Cube]]]:
        """``(source, target, cubes)`` of every edge, guards as irredundant sums of products."""
        arrays = self.edge_arrays()
        for e, (q, t) in enumerate(zip(arrays.source.tolist(), arrays.target.tolist(), strict=True)):
            yield q, t, arrays.cubes(e)

    def edge_arrays(self) -> EdgeCubes:
        """Every edge and its guard's cubes as arrays (:class:`automata.guards.EdgeCubes`),
        derived from the transition function once, in bounded chunks of rows."""
        found = self._cache.get("edge_arrays")
        if found is None:
            letters, rows = letter_view(self.delta)
            classes = None if letters is None else LetterClasses.of(letters, len(self.propositions))
            width = 1 << len(self.propositions) if classes is None else int(classes.size.size)
            chunk = max(1, (1 << 22) // width)
            parts = []
            for start in range(0, self.n_states, chunk):
                states = np.arange(start, min(start + chunk, self.n_states))
                parts.append(edge_cubes(rows(states), start, classes))
            found = self._cache["edge_arrays"] = EdgeCubes.concatenate(parts)
            self._cache.setdefault("n_edges", found.n_edges)
        return found

    # -- facts -------------------------------------------------------------------------
    @property
    def n_edges(self) -> int:
        if self.given_edges is not None:
            return len(self.given_edges)
        count = self._cache.get("n_edges")
        if count is None:
            count = self._cache["n_edges"] = _count_edges(self.delta)
        return count

    @property
    def properties(self) -> Properties:
        terminal = all(q in self.sinks for q in self.accepting)
        return Properties(True, True, self.cosafe, terminal, self.n_states, self.n_edges)

    @property
    def content_hash(self) -> str:
        """Hex SHA-256 of the canonical JSON content (what :meth:`to_json` writes, minus provenance)."""
        from automata.json_format import compute_content_hash

        return self._memo("content_hash", lambda: compute_content_hash(self))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FSA):
            return NotImplemented
        if self is other:
            return True
        cheap = ("formula", "spot_formula", "states", "cosafe", "sinks")
        if any(getattr(self, name) != getattr(other, name) for name in cheap):
            return False
        if dict(self.propositions) != dict(other.propositions) or list(self.propositions) != list(other.propositions):
            return False
        return self.content_hash == other.content_hash

    def __hash__(self) -> int:
        return hash((self.formula, self.n_states, tuple(self.propositions)))

    def __repr__(self) -> str:
        return f"FSA({self.formula!r}, {self.n_states} states, propositions {list(self.propositions)})"

    # -- exports -----------------------------------------------------------------------
    def to_json(self) -> str:
        """The FSA file (deterministic JSON; see :mod:`automata.json_format`)."""
        from automata.json_format import to_json

        return to_json(self)

    def to_dot(self, *, labels: bool = True) -> str:
        """Graphviz DOT in the paper's style (:mod:`automata.dot_format`)."""
        return to_dot(self, labels=labels)

    def to_hoa(self) -> str:
        """HOA text written through Spot; final states are those marked ``{0}``."""
        from automata.hoa_format import to_hoa

        return to_hoa(self)

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, str]:
        """Jupyter's display: the figure as SVG (through the ``graphviz`` package) and the repr."""
        from automata.figures import mimebundle  # here: drawing (and its subprocess module) only when displayed

        return mimebundle(self)

    def _repr_svg_(self) -> str | None:
        from automata.figures import svg_text

        return svg_text(self)

    def to_networkx(self) -> Any:
        """A ``networkx.DiGraph``: nodes are state ids with the State's fields, edges carry
        ``guard`` (Formula) and ``label`` (text)."""
        import networkx as nx

        graph = nx.DiGraph(formula=self.formula, propositions=dict(self.propositions))
        for s in self.states:
            graph.add_node(s.id, name=s.name, initial=s.initial, accepting=s.accepting, trap=s.trap)
        for e in self.edges:
            graph.add_edge(e.source, e.target, guard=e.guard, label=e.text)
        return graph


def _sink_states(delta: DenseDelta | LetterDelta | ProductDelta) -> frozenset[int]:
    """The states whose every valuation loops back (computed in bounded chunks of rows)."""
    if isinstance(delta, LetterDelta):  # a row over letters has the targets of the full row
        delta = DenseDelta(delta.table)
    width = delta.table.shape[1] if isinstance(delta, DenseDelta) else 1 << delta.n_props
    chunk = max(1, (1 << 22) // width)
    found: list[int] = []
    for start in range(0, delta.n_states, chunk):
        states = np.arange(start, min(start + chunk, delta.n_states))
        rows = delta.rows(states)
        found += states[(rows == states[:, None]).all(axis=1)].tolist()
    return frozenset(found)


def _formula_cosafe(formula: str | None) -> bool | None:
    if formula is None:
        return None

    return is_cosafe(parse(formula))


def _count_edges(delta: DenseDelta | LetterDelta | ProductDelta) -> int:
    if isinstance(delta, LetterDelta):  # a row over letters has the targets of the full row
        delta = DenseDelta(delta.table)
    if isinstance(delta, ProductDelta) and delta.codes.size == delta.n_states:
        degrees = np.ones(delta.n_states, dtype=np.int64)
        for j, factor in enumerate(delta.factors):
            distinct = np.array([np.unique(row).size for row in factor.table], dtype=np.int64)
            degrees *= distinct[(delta.representative // delta.radices[j]) % factor.table.shape[0]]
        return int(degrees.sum())
    width = delta.table.shape[1] if isinstance(delta, DenseDelta) else 1 << delta.n_props
    chunk = max(1, (1 << 22) // width)
    total = 0
    for start in range(0, delta.n_states, chunk):
        rows = np.sort(delta.rows(np.arange(start, min(start + chunk, delta.n_states))), axis=1)
        total += int((rows[:, 1:] != rows[:, :-1]).sum()) + rows.shape[0]
    return total
