"""The names the environment faces give the automaton state: one place for all of them.

:class:`~learners.GridEnv`, :class:`~learners.SpecEnv` and :class:`~learners.SpecParallelEnv` put
the automaton state after a reset or step in ``info[AUTOMATON]``, and the spec wrappers' dict
observations carry it under the same key. :class:`~learners.GridEnv` called it ``q`` before;
that key is still there, with the same value, for this release only (deprecated: read
``info["automaton"]``).
"""

from __future__ import annotations

from learners.model.keys import AUTOMATON, OBSERVATION  # defined with the model, which verify reads too

__all__ = ["AUTOMATON", "OBSERVATION", "DEPRECATED_AUTOMATON"]
#: Deprecated alias of :data:`AUTOMATON` in :class:`~learners.GridEnv`'s ``info``; removed in the next release.
DEPRECATED_AUTOMATON = "q"
