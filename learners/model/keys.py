"""The names under which the automaton state joins an environment's observation and ``info``.

They live with the model so that every layer reads them from one place: the environment faces
(:mod:`learners.envs.keys` re-exports them) put them in, and :mod:`verify.env` supplies a
policy trained on a spec wrapper with the observation that wrapper gave it.
"""

from __future__ import annotations

__all__ = ["AUTOMATON", "OBSERVATION"]

#: ``info`` key and dict-observation key of the automaton state.
AUTOMATON = "automaton"
#: Dict-observation key of the wrapped environment's own observation.
OBSERVATION = "observation"
