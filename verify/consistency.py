"""Why robustness and automaton can disagree: an automaton that is not its formula's, or an internal error.

The sign theorem (paper eq. 2.5) makes a disagreement impossible between a formula and its own
automaton. An automaton read from a file (a run's ``fsa.json``, ``--spec FSA.json``) may have been
edited by hand with a recomputed hash, or made by another tool: its transitions then need not
accept the language of the formula it records. :func:`language_difference` re-translates the
recorded formula (:func:`automata.translate`) and searches the product of the two complete DFAs
breadth-first for a shortest word one accepts and the other rejects; :func:`disagreement_cause`
turns the answer into the sentence a report shows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import automata
from tlkit.errors import TlkitError
from verify.model import check_automaton

__all__ = ["language_difference", "disagreement_cause", "MAX_PRODUCT_ENTRIES"]

#: Largest product (state pairs x valuations) searched; beyond it the check is skipped.
MAX_PRODUCT_ENTRIES = 1 << 24


def _valuation_map(fsa: Any, other: Any) -> np.ndarray | None:
    """For each valuation index of ``fsa``, the index of the same valuation for ``other`` (None: alphabets differ)."""
    mine = {str(text): i for i, text in enumerate(fsa.propositions[n] for n in fsa.proposition_names)}
    mine.update({n: i for i, n in enumerate(fsa.proposition_names)})
    bits = []
    for name in other.proposition_names:
        text = str(other.propositions.get(name, name))
        if text not in mine:
            return None
        bits.append(mine[text])
    index = np.arange(1 << len(fsa.proposition_names), dtype=np.int64)
    out = np.zeros_like(index)
    for j, i in enumerate(bits):
        out |= ((index >> i) & 1) << j
    return out


def _word(parents: dict[int, tuple[int, int]], pair: int, names: tuple[str, ...]) -> list[list[str]]:
    letters = []
    while pair in parents:
        pair, letter = parents[pair]
        letters.append([n for i, n in enumerate(names) if letter >> i & 1])
    return letters[::-1]


def language_difference(fsa: Any) -> tuple[str, list[list[str]] | None] | None:
    """How ``fsa`` differs from the automaton of its own formula, or None when they accept the same non-empty words.

    Returns:
        None (same language); ``("accepts", w)`` or ``("rejects", w)``: ``fsa`` accepts (rejects)
        the shortest word ``w`` (per position, the true propositions) that its formula's automaton
        rejects (accepts); ``("alphabet", None)`` when the formula
        speaks of a proposition the automaton lacks; ``("unchecked", None)`` when the product
        exceeds :data:`MAX_PRODUCT_ENTRIES` or the formula cannot be translated.
    """
    formula = getattr(fsa, "formula", None)
    if formula is None:
        return ("unchecked", None)
    try:
        other = automata.translate(formula)
    except TlkitError:
        return ("unchecked", None)
    mapping = _valuation_map(fsa, other)
    if mapping is None:
        return ("alphabet", None)
    mine, theirs = check_automaton(fsa), check_automaton(other)
    n_a, n_b, n_v = mine.shape[0], theirs.shape[0], mine.shape[1]
    if n_a * n_b * n_v > MAX_PRODUCT_ENTRIES:
        return ("unchecked", None)
    accept_a, accept_b = np.zeros(n_a, dtype=bool), np.zeros(n_b, dtype=bool)
    accept_a[list(fsa.accepting)], accept_b[list(other.accepting)] = True, True
    start = int(fsa.initial) * n_b + int(other.initial)
    seen, parents, frontier = {start}, {}, np.array([start], dtype=np.int64)
    letters = np.arange(n_v, dtype=np.int64)
    while frontier.size:  # breadth-first: the first differing pair is reached by a shortest word
        a, b = frontier // n_b, frontier % n_b
        nxt = mine[a][:, letters] * n_b + theirs[b][:, mapping]  # (pairs, valuations)
        fresh: list[int] = []
        for row, source in enumerate(frontier.tolist()):
            for letter, pair in enumerate(nxt[row].tolist()):
                if pair in seen:
                    continue
                seen.add(pair)
                parents[pair] = (source, letter)
                if accept_a[pair // n_b] != accept_b[pair % n_b]:
                    return ("accepts" if accept_a[pair // n_b] else "rejects",
                            _word(parents, pair, tuple(fsa.proposition_names)))
                fresh.append(pair)
        frontier = np.array(fresh, dtype=np.int64)
    return None


def disagreement_cause(fsa: Any, origin: str | None = None) -> str:
    """The sentence that explains a disagreement: the automaton is inconsistent with its formula, or tlkit erred."""
    where = f"the automaton from {origin}" if origin else "the automaton"
    formula = getattr(fsa, "formula", None)
    difference = language_difference(fsa)
    if difference is None:
        return (f"{where} accepts exactly the words of its formula {formula!r}, so this is an internal error in "
                "tlkit's robustness or valuation; please report it with this report")
    kind, word = difference
    if kind in ("accepts", "rejects"):
        shown = "[" + ", ".join("{" + ", ".join(letter) + "}" for letter in word or []) + "]"
        other = "rejects" if kind == "accepts" else "accepts"
        return (f"{where} is inconsistent with its formula {formula!r} (edited by hand, or made by another tool?): "
                f"it {kind} the word {shown}, which the formula {other}; recompile it from the formula")
    if kind == "alphabet":
        return (f"{where} is inconsistent with its formula {formula!r}: the formula speaks of propositions the "
                "automaton lacks; recompile it from the formula")
    return (f"{where} could not be checked against its formula {formula!r}; if it was compiled by tlkit from that "
            "formula, this is an internal error")
