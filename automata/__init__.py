"""automata: formulas to minimal complete DFAs through Spot, FSA files, figures.

Names load on first use, so ``tlkit --help`` does not pay for numpy or Spot.

Example:
    >>> import automata
    >>> fsa = automata.translate("F a & F b & F c")
    >>> fsa.n_states, [fsa.states[q].name for q in fsa.run([{"c"}, {"b"}, {"a"}])]
    (8, ['q0', 'q3', 'q6', 'qf'])
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "FSA", "State", "Edge", "Properties",
    "translate", "DEFAULT_MAX_STATES", "MAX_PROPOSITIONS", "DEFAULT_MAX_TABLE_ENTRIES",
    "to_json", "from_json", "load", "save", "FORMAT", "VERSION", "load_spec", "spec_of",
    "to_hoa", "from_hoa", "to_dot", "from_dot",
    "render", "Rendering", "RenderError",
]

_HOME = {
    "FSA": "automata.fsa", "State": "automata.fsa", "Edge": "automata.fsa", "Properties": "automata.fsa",
    "DEFAULT_MAX_TABLE_ENTRIES": "automata.fsa",
    "translate": "automata.translation", "DEFAULT_MAX_STATES": "automata.translation",
    "MAX_PROPOSITIONS": "automata.translation",
    "to_json": "automata.json_format", "from_json": "automata.json_format", "load": "automata.json_format",
    "save": "automata.json_format", "FORMAT": "automata.json_format", "VERSION": "automata.json_format",
    "load_spec": "automata.spec", "spec_of": "automata.spec",
    "to_hoa": "automata.hoa_format", "from_hoa": "automata.hoa_format",
    "to_dot": "automata.dot_format", "from_dot": "automata.dot_reader",
    "render": "automata.figures", "Rendering": "automata.figures", "RenderError": "automata.figures",
}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'automata' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
