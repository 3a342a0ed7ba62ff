"""The one module that imports Spot: LTLf formulas to minimal DFAs, and HOA bodies in
shapes :mod:`automata.hoa_text` leaves to Spot.

The pipeline (verified in ``spot-notes.md``): ``from_ltlf`` with a marker proposition that
clashes with no user proposition, ``translate(..., 'Buchi', 'SBAcc', 'Deterministic')``,
``to_finite`` with the same marker, and ``complete`` only if the result is incomplete
(completing earlier silently changes the language). For these languages Spot's result is
the minimal DFA. Everything leaves this module as plain numpy tables; no Spot object
escapes (they neither pickle nor outlive their BDD dictionary safely).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from automata.guards import Cube
from automata.tables import distinct_columns, fill_table
from automata.worker import DEFAULT_MEMORY_LIMIT, DEFAULT_TIME_LIMIT, ISOLATE, check_states, risky, run_isolated
from tlkit.errors import DependencyNotInstalled, InvalidAutomatonError, TranslationError

__all__ = ["Block", "spot_version", "translate_block", "read_hoa"]


def _spot() -> tuple[ModuleType, ModuleType]:
    try:
        spot = importlib.import_module("spot")
        buddy = importlib.import_module("buddy")  # only importable after spot (its BDD library)
    except ImportError as error:
        raise DependencyNotInstalled(
            "Spot is needed to translate formulas and read or write HOA: pip install spottl"
        ) from error
    return spot, buddy


def spot_version() -> str:
    """Spot's version string, e.g. ``2.13``."""
    spot, _ = _spot()
    return str(spot.version())


#: Letters (classes of valuations that no guard tells apart) are found from the guards' BDDs
#: while that costs less than writing the table over all valuations. Measured: a BDD operation
#: (guard x letter) ~2 us from Python, a table entry ~0.25 us written and sorted into letters;
#: a BDD operation is charged as 10 entries, since the symbolic way also saves the table's memory.
ENTRIES_PER_BDD_OP = 10


@dataclass(frozen=True, slots=True)
class Block:
    """A DFA over ``n_props`` propositions, its transitions given over letters.

    A letter is a class of valuations that every guard treats alike, so a table over
    letters has as many columns as the automaton needs, not ``2**n_props``.

    Attributes:
        letter_table: ``(n_states, n_letters)`` next states, -1 where no edge holds.
        letters: ``(2**n_props,)`` the letter of each valuation (bit ``i`` set iff
            proposition ``i`` of the names given holds); every letter occurs.
        accepting: ``(n_states,)`` booleans: final states.
        initial: the initial state.
    """

    letter_table: np.ndarray
    letters: np.ndarray
    accepting: np.ndarray
    initial: int

    @property
    def table(self) -> np.ndarray:
        """The dense ``(n_states, 2**n_props)`` table of next states."""
        return self.letter_table[:, self.letters]


def _alive_name(names: Sequence[str]) -> str:
    alive = "alive"
    while alive in names:
        alive += "_"
    return alive


def translate_block(
    text: str,
    names: Sequence[str],
    *,
    max_states: int,
    memory_limit: int = DEFAULT_MEMORY_LIMIT,
    time_limit: float = DEFAULT_TIME_LIMIT,
    isolate: str = "auto",
) -> Block:
    """Translate Spot LTLf text (every proposition double-quoted) into a minimal complete DFA.

    Args:
        text: Spot syntax, as made by :func:`tlkit.to_spot`.
        names: the proposition names, in the bit order of the table.
        max_states: refuse (after Spot returns) an automaton with more states.
        memory_limit: bytes Spot may allocate when it runs in a child process.
        time_limit: seconds Spot may take when it runs in a child process.
        isolate: ``"auto"`` (a child process for large formulas, see
            :mod:`automata.worker`), ``"always"`` or ``"never"``.

    Raises:
        TranslationError: Spot rejected the text or failed.
        AutomatonTooLargeError: the DFA has more than ``max_states`` states, or Spot ran
            out of memory or time in its child process.
    """
    if isolate not in ISOLATE:
        raise ValueError(f"isolate must be one of {', '.join(ISOLATE)}, found {isolate!r}")
    if isolate == "always" or (isolate == "auto" and risky(text, len(names))):
        _spot()  # imported here, so the child's memory limit is not spent on loading Spot
        return run_isolated(
            _translate_here, (text, tuple(names), max_states),
            memory_limit=memory_limit, time_limit=time_limit, what=f"translating {text!r}"[:200],
        )
    return _translate_here(text, names, max_states)


def _translate_here(text: str, names: Sequence[str], max_states: int) -> Block:
    spot, _ = _spot()
    alive = _alive_name(names)
    try:
        embedded = spot.from_ltlf(spot.formula(text), alive)
        aut = spot.translate(embedded, "Buchi", "SBAcc", "Deterministic")
        aut = spot.to_finite(aut, alive)
        if not spot.is_complete(aut):
            aut = spot.complete(aut)
    except (SyntaxError, RuntimeError, ValueError) as error:
        raise TranslationError(f"Spot could not translate {text!r}: {error}") from error
    check_states(aut.num_states(), max_states)
    return _tabulate(aut, names)


def _tabulate(aut, names: Sequence[str]) -> Block:
    """Spot automaton -> a complete table over letters, from each edge's BDD."""
    position = {name: i for i, name in enumerate(names)}
    for ap in aut.ap():
        if ap.ap_name() not in position:
            raise TranslationError(f"Spot returned an unexpected proposition {ap.ap_name()!r}")
    var_bit = {aut.get_dict().varnum(ap): position[ap.ap_name()] for ap in aut.ap()}
    table, letters, clash = _fill(aut, var_bit, len(names))
    if clash is not None:
        raise TranslationError("Spot returned a nondeterministic automaton")
    if (table < 0).any():
        raise TranslationError("Spot returned an incomplete automaton")
    accepting = np.array([bool(aut.state_is_accepting(s)) for s in range(aut.num_states())])
    return Block(table, letters, accepting, int(aut.get_init_state_number()))


def _fill(aut, var_bit: dict[int, int], n_props: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None]:
    """The table of ``aut`` over letters (-1 where no edge holds), the letter of each
    valuation, and the first clash ``(state, valuation)`` if two edges share a valuation.

    The letters are the atoms of the Boolean algebra the distinct guards generate, found
    with BDD operations (one per guard and letter); each state's row is written letter by
    letter, so no step costs ``2**n_props`` per state. When that would take more BDD
    operations than the table over all valuations has entries (:data:`ENTRIES_PER_BDD_OP`),
    the table is written over all valuations, cube by cube, and its letters read off it.
    """
    _, buddy = _spot()
    guards: dict[int, object] = {}
    for edge in aut.edges():
        guards.setdefault(edge.cond.id(), edge.cond)
    budget = max(1 << 12, aut.num_states() << n_props) // ENTRIES_PER_BDD_OP
    found = _atoms(list(guards.values()), buddy, budget)
    if found is None:
        return _fill_valuations(aut, var_bit, n_props)
    atoms, held = found
    memo: dict[int, list[Cube]] = {}
    letter_of: list[int] = []
    masks: list[int] = []
    values: list[int] = []
    for k, atom in enumerate(atoms):
        for mask, value in _bdd_cubes(atom, var_bit, buddy, memo):
            letter_of.append(k)
            masks.append(mask)
            values.append(value)
    cubes = [np.array(x, dtype=np.int64) for x in (letter_of, masks, values)]
    letters = fill_table(1, n_props, np.zeros_like(cubes[0]), *cubes)[0][0]
    inside = dict(zip(guards, held, strict=True))
    table = np.full((aut.num_states(), len(atoms)), -1, dtype=np.int64)
    for state in range(aut.num_states()):
        row = table[state]
        for edge in aut.out(state):
            cells = inside[edge.cond.id()]
            taken = cells[(row[cells] >= 0) & (row[cells] != edge.dst)]
            if taken.size:
                return table, letters, (state, int(np.flatnonzero(letters == taken[0])[0]))
            row[cells] = edge.dst
    return table, letters, None


def _atoms(guards: list, buddy, budget: int) -> tuple[list, list[np.ndarray]] | None:
    """The non-empty atoms of the algebra ``guards`` generate, and for each guard the
    atoms inside it (None once it takes more than ``budget`` BDD operations).

    Refinement guard by guard: an atom the guard cuts becomes its part inside and its
    part outside; each atom keeps the set of guards it lies in (as bits of an integer).
    """
    atoms, within = [buddy.bddtrue], [0]
    for g, guard in enumerate(guards):
        budget -= len(atoms)
        if budget < 0:
            return None
        split, split_within = [], []
        for atom, bits in zip(atoms, within, strict=True):
            inside = buddy.bdd_and(atom, guard)
            if inside.id() == 0:
                split.append(atom)
                split_within.append(bits)
            elif inside.id() == atom.id():
                split.append(atom)
                split_within.append(bits | 1 << g)
            else:
                split += [inside, buddy.bdd_and(atom, buddy.bdd_not(guard))]
                split_within += [bits | 1 << g, bits]
        atoms, within = split, split_within
    members: list[list[int]] = [[] for _ in guards]
    for k, bits in enumerate(within):
        while bits:
            low = bits & -bits
            members[low.bit_length() - 1].append(k)
            bits ^= low
    return atoms, [np.array(m, dtype=np.int64) for m in members]


def _fill_valuations(aut, var_bit: dict[int, int], n_props: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None]:
    """:func:`_fill` over all valuations, via :func:`automata.tables.fill_table` on every edge's cubes."""
    _, buddy = _spot()
    memo: dict[int, list[Cube]] = {}
    sources, targets, masks, values = [], [], [], []
    for state in range(aut.num_states()):
        for edge in aut.out(state):
            for mask, value in _bdd_cubes(edge.cond, var_bit, buddy, memo):
                sources.append(state)
                targets.append(edge.dst)
                masks.append(mask)
                values.append(value)
    arrays = (np.array(x, dtype=np.int64) for x in (sources, targets, masks, values))
    table, clash = fill_table(aut.num_states(), n_props, *arrays)
    found = None if clash is None else (sources[clash.cube], clash.valuation)
    if found is not None or not table.shape[0]:
        return table, np.arange(1 << n_props, dtype=np.int64), found
    return (*distinct_columns(table), None)


def _bdd_cubes(cond, var_bit: dict[int, int], buddy, memo: dict[int, list[Cube]]) -> list[Cube]:
    """The BDD's paths to true as disjoint cubes, one Spot call per distinct node.

    The paths' cubes cover exactly the satisfying valuations once each, so their count
    is at most that many; writing them costs no more than the valuations themselves,
    and typical guards (a few literals) have one or two paths.
    """
    ident = cond.id()
    found = memo.get(ident)
    if found is None:
        if ident in (0, 1):
            found = [] if ident == 0 else [(0, 0)]
        else:
            bit = 1 << var_bit[buddy.bdd_var(cond)]
            high = _bdd_cubes(buddy.bdd_high(cond), var_bit, buddy, memo)
            low = _bdd_cubes(buddy.bdd_low(cond), var_bit, buddy, memo)
            found = [(m | bit, v | bit) for m, v in high] + [(m | bit, v) for m, v in low]
        memo[ident] = found
    return found


@dataclass(frozen=True, slots=True)
class HoaAutomaton:
    """What :func:`read_hoa` found: names, a dense table and final states."""

    names: tuple[str, ...]
    title: str | None
    block: Block


def read_hoa(text: str, *, max_entries: int) -> HoaAutomaton:
    """Read a deterministic automaton from HOA text; final states are those marked ``{0}``.

    A missing transition goes to an added rejecting state (the usual DFA convention).

    Raises:
        InvalidAutomatonError: not parseable, not deterministic, several initial states,
            universal edges, or edges of one state with different acceptance marks.
    """
    spot, _ = _spot()
    try:
        aut = spot.automaton(text if text.endswith("\n") else text + "\n")
    except (SyntaxError, RuntimeError, ValueError, OSError) as error:
        message = str(error).strip().splitlines()
        raise InvalidAutomatonError(f"HOA: {message[-1] if message else error}") from error
    if not aut.is_existential():
        raise InvalidAutomatonError("HOA: universal (alternating) edges are not a finite automaton")
    if aut.num_states() == 0:
        raise InvalidAutomatonError("HOA: the automaton has no states")
    names = tuple(ap.ap_name() for ap in aut.ap())
    if aut.num_states() * (1 << len(names)) > max_entries:
        raise InvalidAutomatonError(
            f"HOA: {aut.num_states()} states over {len(names)} propositions is too large to tabulate"
        )
    finals = _state_marks(aut)
    block = _tabulate_partial(aut, names, finals)
    return HoaAutomaton(names, aut.get_name(), block)


def _state_marks(aut) -> list[bool]:
    finals = []
    for state in range(aut.num_states()):
        marks = {tuple(edge.acc.sets()) for edge in aut.out(state)}
        if len(marks) > 1:
            raise InvalidAutomatonError(
                f"HOA: state {state} has edges with different acceptance marks; "
                "tlkit reads state-based acceptance (final = states marked {0})"
            )
        finals.append(bool(marks) and 0 in next(iter(marks)))
    return finals


def _tabulate_partial(aut, names: Sequence[str], finals: list[bool]) -> Block:
    var_bit = {aut.get_dict().varnum(ap): i for i, ap in enumerate(aut.ap())}
    table, letters, clash = _fill(aut, var_bit, len(names))
    if clash is not None:
        raise InvalidAutomatonError(
            f"HOA: state {clash[0]} is not deterministic (two edges on valuation {clash[1]})"
        )
    return Block(table, letters, np.array(finals, dtype=bool), int(aut.get_init_state_number()))
