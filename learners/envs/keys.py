"""The names the environment faces give the automaton state: one place for all of them.

:class:`~learners.GridEnv`, :class:`~learners.SpecEnv` and :class:`~learners.SpecParallelEnv` put
the automaton state after a reset or step in ``info[AUTOMATON]``, and the spec wrappers' dict
observations carry it under the same key. :class:`~learners.GridEnv` called it ``q`` before;
that key is still there, with the same value, for this release only (deprecated: read
``info["automaton"]``).
"""

from __future__ import annotations

__all__ = ["AUTOMATON", "OBSERVATION", "DEPRECATED_AUTOMATON"]

#: ``info`` key and dict-observation key of the automaton state.
AUTOMATON = "automaton"
#: Dict-observation key of the wrapped environment's own observation.
OBSERVATION = "observation"
#: Deprecated alias of :data:`AUTOMATON` in :class:`~learners.GridEnv`'s ``info``; removed in the next release.
DEPRECATED_AUTOMATON = "q"
