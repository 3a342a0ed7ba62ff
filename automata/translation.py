"""Formula -> minimal complete DFA, through Spot, compositionally where there is something to build.

Spot's monolithic pipeline is exponential in the number of conjuncts in a way the
result is not: ``F a1 & ... & F a12`` has 4,096 states but takes Spot ~8 s. So the
top-level conjuncts are grouped by shared propositions, and the groups' DFAs are combined
by :mod:`automata.product`, which minimizes without ever tabulating all valuations. Each
group is built bottom-up (:func:`_boolean_dfa`): Spot translates the leaves, and the
Boolean connectives and the temporal operators over composite operands are products and
subset constructions in tlkit's tables, minimized at every step. Either way the result is
the minimal DFA, numbered canonically (:mod:`automata.canonical`), so all ways give the
same FSA."""

from __future__ import annotations

import functools
import heapq
from collections.abc import Mapping, Sequence

import numpy as np

from automata import spot_backend
from automata.canonical import build_fsa
from automata.delta import Factor, LetterDelta
from automata.fsa import FSA
from automata.product import (
    CodeOverflow,
    LetterDFA,
    boolean_product,
    letter_dfa,
    minimal_product,
    next_dfa,
    rejecting_empty_word,
    until_dfa,
)
from automata.worker import DEFAULT_MEMORY_LIMIT, DEFAULT_TIME_LIMIT, ISOLATE, check_states, risky, run_isolated
from tlkit import formula as node
from tlkit.errors import AutomatonTooLargeError
from tlkit.formula import Const, Formula, Predicate, Prop, atoms, children, conjoin, conjuncts, rebuild
from tlkit.normal import is_cosafe
from tlkit.parser import parse
from tlkit.printer import SpotFormula, predicate_text, to_spot, to_text

__all__ = ["translate", "DEFAULT_MAX_STATES", "MAX_PROPOSITIONS", "METHODS", "DEFAULT_MEMORY_LIMIT", "DEFAULT_TIME_LIMIT"]

#: Default limit on the number of states of a translated automaton.
DEFAULT_MAX_STATES = 100_000
#: Transitions are tabulated per valuation, so a formula may have at most this many atoms.
MAX_PROPOSITIONS = 20
#: ``auto`` goes compositional from this many propositions (below, one Spot call is faster).
_AUTO_MIN_PROPS = 3
METHODS = ("auto", "monolithic", "compositional")


def translate(
    formula: str | Formula,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    method: str = "auto",
    memory_limit: int = DEFAULT_MEMORY_LIMIT,
    time_limit: float = DEFAULT_TIME_LIMIT,
    isolate: str = "auto",
) -> FSA:
    """Translate a TLTL formula into its minimal complete deterministic automaton.

    Finite-trace semantics with strong next (Spot's LTLf). Predicates become
    propositions ``p0, p1, ...`` whose text is kept in ``fsa.propositions``.

    Args:
        formula: formula text or a parsed :class:`tlkit.Formula`.
        max_states: refuse automata with more states (AutomatonTooLargeError).
        method: ``"auto"``, ``"monolithic"`` (one Spot call) or ``"compositional"``
            (one Spot call per leaf of each group's structure, then products; see the module).
        memory_limit: bytes the translation may allocate: in its child process when it runs
            in one, and for the product's tables in any case (checked before they are made).
        time_limit: seconds the translation may take when it runs in a child process (Spot's
            calls and the product together).
        isolate: run Spot in a child process, where running out of memory cannot abort
            the caller: ``"auto"`` for large formulas only (:mod:`automata.worker`),
            ``"always"`` or ``"never"``.

    Returns:
        The FSA, states numbered breadth-first (``q0`` initial, ``qf``, ``trap``).

    Raises:
        ParseError: the text is not a formula.
        TranslationError: Spot failed.
        AutomatonTooLargeError: too many states or propositions, or Spot ran out of
            memory or time (the message names the limit).

    Example:
        >>> fsa = translate("F p2 & (!p2 U p1)")
        >>> [s.name for s in fsa.states]
        ['q0', 'trap', 'q1', 'qf']
        >>> fsa.accepts([{"p1"}, {"p2"}]), fsa.accepts([{"p2"}])
        (True, False)
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, found {method!r}")
    text, parsed = _coerce(formula)
    spot_formula = to_spot(parsed)
    names = tuple(spot_formula.atoms)
    if len(names) > MAX_PROPOSITIONS:
        raise AutomatonTooLargeError(
            f"the formula has {len(names)} propositions; tlkit tabulates transitions over all "
            f"valuations and supports at most {MAX_PROPOSITIONS}"
        )
    _check_limits(max_states, memory_limit, time_limit, isolate)
    limits = {"memory_limit": memory_limit, "time_limit": time_limit, "isolate": isolate}
    return _answer((text, parsed, spot_formula, method, max_states), limits)


def _coerce(formula: str | Formula) -> tuple[str, Formula]:
    """The formula's text as given and its syntax tree."""
    if isinstance(formula, str):
        return formula, parse(formula)
    if isinstance(formula, Formula.__args__):
        return to_text(formula), formula
    raise TypeError(f"translate takes formula text or a Formula, found {type(formula).__name__}")


def _check_limits(max_states: int, memory_limit: int, time_limit: float, isolate: str) -> None:
    for name, value in (("max_states", max_states), ("memory_limit", memory_limit)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, found {value!r}")
    if isinstance(time_limit, bool) or not isinstance(time_limit, int | float) or not time_limit > 0 \
            or time_limit == float("inf"):
        raise ValueError(f"time_limit must be a positive finite number of seconds, found {time_limit!r}")
    if isolate not in ISOLATE:
        raise ValueError(f"isolate must be one of {', '.join(ISOLATE)}, found {isolate!r}")


def _answer(work: tuple, limits: dict) -> FSA:
    """:func:`_translate_here` on ``work``, in a child process under the limits when isolated.

    An isolated translation runs whole in one child, Spot's calls, the product after them and
    the canonical numbering, so the time and memory limits hold for all of it; inside, nothing
    forks again. In process, the product is bounded by the memory limit before it allocates,
    and running out of memory anyway is an :class:`AutomatonTooLargeError`, never a bare
    ``MemoryError``.
    """
    spot_formula: SpotFormula = work[2]
    isolate = limits["isolate"]
    if isolate == "always" or (isolate == "auto" and risky(spot_formula.text, len(spot_formula.atoms))):
        spot_backend.spot_version()  # Spot is loaded here, so the child's memory limit is not spent on it
        return run_isolated(
            _translate_here, (work, {**limits, "isolate": "never"}),
            memory_limit=limits["memory_limit"], time_limit=limits["time_limit"],
            what=f"translating {spot_formula.text!r}"[:200],
        )
    try:
        return _translate_here(work, limits)
    except MemoryError:
        raise AutomatonTooLargeError(
            f"ran out of memory translating {spot_formula.text!r}"[:200] + " in this process; "
            "isolate it (a child process under memory_limit) or free memory"
        ) from None


def _translate_here(work: tuple, limits: dict) -> FSA:
    text, parsed, spot_formula, method, max_states = work
    delta, initial, accepting, sink = _minimal_dfa_here(parsed, spot_formula, method, max_states, limits)
    return build_fsa(
        delta, initial=initial, accepting=accepting, sink=sink,
        propositions=_proposition_table(spot_formula.atoms), formula=text,
        spot_formula=spot_formula.text, cosafe=is_cosafe(parsed),
        spot_version=spot_backend.spot_version(),
    )


def _minimal_dfa_here(parsed: Formula, spot_formula: SpotFormula, method: str, max_states: int, limits: dict):
    """``(delta, initial, accepting, sink)`` in this process: one Spot call, or built from the parts'.

    Compositionally, the top-level conjuncts are first grouped by shared propositions; each
    group is built bottom-up over its Boolean structure (:func:`_boolean_dfa`), and groups
    over disjoint propositions are combined by :func:`automata.product.minimal_product`.
    """
    names = tuple(spot_formula.atoms)
    groups = _groups(parsed, {atom: name for name, atom in spot_formula.atoms.items()})
    if method == "monolithic" or (method == "auto" and not _worth_composing(groups, len(names))):
        return _monolithic(spot_formula.text, names, max_states, limits)
    try:
        composed = _compose(groups, names, max_states, limits)
    except CodeOverflow:  # too many groups to code a tuple in 63 bits
        return _monolithic(spot_formula.text, names, max_states, limits)
    except AutomatonTooLargeError as error:
        if method != "auto" or "max_states" not in str(error):
            raise
    else:  # the whole formula's minimal DFA: Spot's would be as large, so it is refused at once
        check_states(composed[0].n_states, max_states)
        return composed
    # a part's product outgrew max_states where the whole may not: Spot on the whole, in what time is left
    return _monolithic(spot_formula.text, names, max_states, limits)


def _worth_composing(groups: list[tuple[Formula, tuple[str, ...]]], n_props: int) -> bool:
    """``method="auto"``: compositional when there is something to build, more than one group
    of conjuncts over disjoint propositions, or a group that is not one leaf for Spot
    (:func:`_leaves`). Below :data:`_AUTO_MIN_PROPS` propositions one Spot call is faster
    than any composition.
    """
    if n_props < _AUTO_MIN_PROPS:
        return False
    return len(groups) > 1 or _leaves(groups[0][0]) != [groups[0][0]]


def _proposition_table(table: Mapping[str, Prop | Predicate]) -> dict[str, str]:
    return {name: predicate_text(a) if isinstance(a, Predicate) else a.name for name, a in table.items()}


def _monolithic(text: str, names: Sequence[str], max_states: int, limits: dict):
    block = spot_backend.translate_block(text, names, max_states=max_states, **limits)
    table = block.letter_table
    table.setflags(write=False)
    sink = (table == np.arange(table.shape[0])[:, None]).all(axis=1)
    return LetterDelta(table, block.letters), block.initial, block.accepting, sink


def _compose(groups: list[tuple[Formula, tuple[str, ...]]], names: Sequence[str], max_states: int, limits: dict):
    position = {name: i for i, name in enumerate(names)}
    memo: dict[str, LetterDFA] = {}
    parts = [rejecting_empty_word(_boolean_dfa(group, position, max_states, limits, memo)) for group, _ in groups]
    if len(parts) == 1:
        dfa = parts[0]
        sink = (dfa.table == np.arange(dfa.n_states)[:, None]).all(axis=1)
        return LetterDelta(dfa.table, dfa.global_letters(len(names))), dfa.initial, dfa.accepting, sink
    factors = [Factor(d.bits, d.table[:, d.letters], d.table, d.letters) for d in parts]
    result = minimal_product(factors, [d.accepting for d in parts], [d.initial for d in parts], len(names),
                             max_states=max_states, memory_limit=limits["memory_limit"])
    return result.delta, result.initial, result.accepting, result.sink


#: How :func:`_boolean_dfa` combines the operands of each Boolean connective.
_CONNECTIVES = {node.And: "and", node.Or: "or", node.Implies: "implies", node.Iff: "iff"}


def _leaves(f: Formula) -> list[Formula]:
    """The sub-formulas :func:`_boolean_dfa` asks Spot for: the maximal ones under the Boolean
    structure (``& | ! -> <->``) and the temporal operators it builds itself (:func:`_temporal`)."""
    if isinstance(f, node.Not):
        return _leaves(f.arg)
    if isinstance(f, tuple(_CONNECTIVES)):
        return [leaf for child in children(f) for leaf in _leaves(child)]
    if _temporal(f):
        return _leaves(children(f)[-1])
    return [f]


def _propositional(f: Formula) -> bool:
    if isinstance(f, (Const, Prop, Predicate)):
        return True
    return isinstance(f, (node.Not, *_CONNECTIVES)) and all(_propositional(c) for c in children(f))


def _temporal(f: Formula) -> bool:
    """Whether :func:`_boolean_dfa` builds ``f`` from its operand's DFA: ``X``, ``WX``, ``F``, ``G``,
    and ``U``/``R`` with a propositional left side, over an operand that is not propositional
    (over a propositional one, Spot's translation is as fast and needs no subsets)."""
    if isinstance(f, (node.Next, node.WeakNext, node.Eventually, node.Always)):
        return not _propositional(f.arg)
    if isinstance(f, (node.Until, node.Release)):
        return _propositional(f.left) and not _propositional(f.right)
    return False


def _boolean_dfa(f: Formula, position: Mapping[str, int], max_states: int, limits: dict,
                 memo: dict[str, LetterDFA]) -> LetterDFA:
    """The minimal DFA of ``f`` (atoms already named as Spot's), bottom-up: each leaf
    (:func:`_leaves`) translated by Spot, connectives as products minimized at once, negation
    by complement, the operands of ``&`` and ``|`` combined smallest first, and the temporal
    operators of :func:`_temporal` by :func:`automata.product.next_dfa` and
    :func:`automata.product.until_dfa`."""
    if isinstance(f, node.Not):
        return _boolean_dfa(f.arg, position, max_states, limits, memo).complement()
    if _temporal(f):
        found = _temporal_dfa(f, position, max_states, limits, memo)
        if found is not None:
            return found
    operator = _CONNECTIVES.get(type(f))
    if operator is None:
        return _leaf_dfa(f, position, max_states, limits, memo)
    operands = [_boolean_dfa(child, position, max_states, limits, memo) for child in children(f)]
    if not isinstance(f, node.CHAINS):
        left, right = operands
        return boolean_product(left, right, operator, max_states=max_states, memory_limit=limits["memory_limit"])
    heap = [(d.n_states, k, d) for k, d in enumerate(operands)]
    heapq.heapify(heap)
    counter = len(heap)
    while len(heap) > 1:
        _, _, a = heapq.heappop(heap)
        _, _, b = heapq.heappop(heap)
        both = boolean_product(a, b, operator, max_states=max_states, memory_limit=limits["memory_limit"])
        heapq.heappush(heap, (both.n_states, counter, both))
        counter += 1
    return heap[0][2]


def _temporal_dfa(f: Formula, position: Mapping[str, int], max_states: int, limits: dict,
                  memo: dict[str, LetterDFA]) -> LetterDFA | None:
    """``f`` (see :func:`_temporal`) from its operand's DFA; None where the operand's DFA is
    too big for the subset construction (then Spot translates ``f`` whole)."""
    inner = _boolean_dfa(children(f)[-1], position, max_states, limits, memo)
    if isinstance(f, (node.Next, node.WeakNext)):
        return next_dfa(inner, strong=isinstance(f, node.Next))
    hold = f.left if isinstance(f, (node.Until, node.Release)) else Const(True)
    negated = isinstance(f, (node.Always, node.Release))  # G phi = !F !phi, psi R phi = !(!psi U !phi)
    bits = sorted({position[a.name] for a in atoms(hold) if isinstance(a, Prop)})
    truth = _truth(hold, {bit: k for k, bit in enumerate(bits)}, position, len(bits))
    try:
        built = until_dfa(~truth if isinstance(f, node.Release) else truth, bits, inner.complement() if negated else inner,
                          max_states=max_states, memory_limit=limits["memory_limit"])
    except ValueError:
        return None
    return built.complement() if negated else built


def _truth(f: Formula, local: Mapping[int, int], position: Mapping[str, int], n: int) -> np.ndarray:
    """The truth value of a propositional ``f`` on each valuation of ``n`` propositions (``local``: bit of each)."""
    if isinstance(f, Const):
        return np.full(1 << n, f.value)
    if isinstance(f, Prop):
        return ((np.arange(1 << n) >> local[position[f.name]]) & 1).astype(bool)
    values = [_truth(c, local, position, n) for c in children(f)]
    if isinstance(f, node.Not):
        return ~values[0]
    if isinstance(f, node.Implies):
        return ~values[0] | values[1]
    if isinstance(f, node.Iff):
        return values[0] == values[1]
    combine = np.logical_and if isinstance(f, node.And) else np.logical_or
    return functools.reduce(combine, values)


def _leaf_dfa(f: Formula, position: Mapping[str, int], max_states: int, limits: dict,
              memo: dict[str, LetterDFA]) -> LetterDFA:
    if isinstance(f, Const):
        return LetterDFA((), np.zeros((1, 1), dtype=np.int64), np.zeros(1, dtype=np.int64),
                         np.array([f.value]), 0)
    text = to_spot(f).text
    found = memo.get(text)
    if found is None:
        leaf_names = sorted({a.name for a in atoms(f) if isinstance(a, Prop)}, key=position.__getitem__)
        block = spot_backend.translate_block(text, leaf_names, max_states=max_states, **limits)
        found = memo[text] = letter_dfa(tuple(position[n] for n in leaf_names), block.letter_table,
                                        block.letters, block.accepting, block.initial)
    return found


def _groups(f: Formula, name_of: Mapping[Prop | Predicate, str]) -> list[tuple[Formula, tuple[str, ...]]]:
    """Top-level conjuncts grouped by shared propositions, atoms renamed to Spot names.

    Returns:
        ``(conjunction of the group, its proposition names in global order)`` per group;
        conjuncts without propositions form one group of their own.
    """
    parts = [(_rename(c, name_of), [name_of[a] for a in atoms(c)]) for c in conjuncts(f)]
    parent = {name: name for name in name_of.values()}

    def root(name: str) -> str:
        while parent[name] != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    for _, used in parts:
        for other in used[1:]:
            parent[root(other)] = root(used[0])
    order = {name: i for i, name in enumerate(name_of.values())}
    buckets: dict[str | None, list[Formula]] = {}
    for part, used in parts:
        buckets.setdefault(root(used[0]) if used else None, []).append(part)
    groups = []
    for key, members in buckets.items():
        used = sorted({n for n in order if key is not None and root(n) == key}, key=order.__getitem__)
        groups.append((conjoin(members), tuple(used)))
    return groups


def _rename(f: Formula, name_of: Mapping[Prop | Predicate, str]) -> Formula:
    if isinstance(f, (Prop, Predicate)):
        return Prop(name_of[f])
    if isinstance(f, Const):
        return f
    return rebuild(f, (_rename(child, name_of) for child in children(f)))
