"""Valuations as an automaton reads them: the integer whose bit ``i`` is set iff proposition ``i`` holds.

Bit ``i`` is ``fsa.proposition_names[i]`` (:attr:`automata.FSA.proposition_names`), and these
integers index the columns of :meth:`automata.FSA.transition_table`. Whatever turns the truth of
the propositions into the automaton's input (the team model, the monitor of a black-box
environment, verify's traces) encodes it here; the compiled training kernels keep a twin
(``learners.qlearning.kernels._valuation``), replayed against :func:`valuation_index` by the tests.

Example:
    >>> valuation_index([[True, False, True], [False, True, False]]).tolist()
    [5, 2]
    >>> valuation_of([True, False, True])
    5
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

__all__ = ["bit_values", "valuation_index", "valuation_of"]


def bit_values(n_props: int) -> np.ndarray:
    """``(n_props,)`` int64 ``1 << i``: the value of proposition ``i``'s bit."""
    return np.int64(1) << np.arange(int(n_props), dtype=np.int64)


def valuation_index(holds: npt.ArrayLike) -> np.ndarray:
    """``(...)`` int64 valuation indices of truth rows ``holds (..., n_props)``."""
    holds = np.asarray(holds, dtype=np.bool_)
    return holds.astype(np.int64) @ bit_values(holds.shape[-1])


def valuation_of(holds: Iterable[bool]) -> int:
    """The valuation index of one truth row, in plain Python (for one step of one environment)."""
    index = 0
    for bit, holding in enumerate(holds):
        if holding:
            index |= 1 << bit
    return index
