"""The one exception tree of tlkit.

Every error a user can cause derives from :class:`TlkitError`; the command line maps it
to one message on stderr and exit code 2 in one place (``tlkit.cli``).
"""

from __future__ import annotations

__all__ = [
    "TlkitError",
    "ReplayMismatchError",
    "ParseError",
    "JSONError",
    "TraceError",
    "PredicateOverflowError",
    "ShapeError",
    "TranslationError",
    "InvalidAutomatonError",
    "AutomatonTooLargeError",
    "DependencyNotInstalled",
    "ScenarioError",
    "PolicyError",
    "BudgetExceededError",
    "RenderError",
    "CommandError",
    "OptionError",
    "LabellingError",
    "SpaceError",
    "SweepError",
    "ClusterError",
    "ImportTargetError",
    "EnvError",
    "OutputExistsError",
    "WorkBudgetError",
    "SettingsError",
]


class TlkitError(Exception):
    """Base class of every error tlkit raises on bad input."""


class ParseError(TlkitError, ValueError):
    """A formula text that does not follow the grammar.

    Attributes:
        text: the whole formula text.
        position: 0-based offset of the offending character.
        column: 1-based column, as printed.
        reason: the message without the position and excerpt.
    """

    def __init__(self, reason: str, text: str, position: int, *, excerpt: bool = True) -> None:
        self.reason = reason
        self.text = text
        self.position = max(0, min(position, len(text)))
        self.column = self.position + 1
        self.excerpt = excerpt
        super().__init__(self._render())

    #: Longest excerpt shown; a longer formula is cut around the offending column.
    EXCERPT = 72

    def _render(self) -> str:
        if not self.excerpt:
            return f"{self.reason} at column {self.column}"
        line = self.text.replace("\n", " ").replace("\t", " ")
        start = 0
        if len(line) > self.EXCERPT:
            half = self.EXCERPT // 2
            start = max(0, min(self.position - half, len(line) - self.EXCERPT))
            shown = line[start:start + self.EXCERPT]
            line = ("..." if start else "") + shown + ("..." if start + self.EXCERPT < len(line) else "")
            start -= 3 if start else 0
        caret = " " * (self.position - start) + "^"
        return f"{self.reason} at column {self.column}\n  {line}\n  {caret}"


class JSONError(TlkitError, ValueError):
    """Text that is not strict JSON (:func:`tlkit.jsonfile.loads`); the message is one line,
    without the file's name (the caller, which knows the file, puts it in front)."""


class TraceError(TlkitError, ValueError):
    """A trace that cannot be evaluated: missing signal, ragged lengths, NaN, empty."""


class PredicateOverflowError(TraceError):
    """A predicate whose left side ``sum(coef * signal)`` is not finite in float64 on a trace.

    Robustness is then undefined (``inf`` would print as non-JSON ``Infinity``, and
    ``inf - inf`` is NaN), so tlkit refuses rather than saturating; the message names the
    predicate as written and the first step where it overflows.
    """


class ShapeError(TlkitError, ValueError):
    """An array whose shape is not the one expected (the message names both)."""


class TranslationError(TlkitError):
    """Spot could not translate a formula into an automaton."""


class InvalidAutomatonError(TlkitError, ValueError):
    """An automaton (or FSA file) that violates the FSA invariants; the message names the field."""


class AutomatonTooLargeError(TlkitError):
    """An automaton or table whose size exceeds the configured limit."""


class DependencyNotInstalled(TlkitError, ImportError):
    """An optional tool is missing; the message names the install command."""


class ScenarioError(TlkitError, ValueError):
    """A scenario file with a missing or wrong key; the message names the key."""


class PolicyError(TlkitError, ValueError):
    """A policy file that is unreadable or does not match its scenario."""


class BudgetExceededError(TlkitError, MemoryError):
    """A table that would exceed the configured memory budget (the message gives bytes)."""


class LabellingError(TlkitError, ValueError):
    """A labelling function whose output is not a mapping of the spec's signals to finite numbers."""


class SpaceError(TlkitError, ValueError):
    """A Gymnasium space an operation cannot handle (e.g. a Box where a table needs a finite index)."""


class OutputExistsError(TlkitError, FileExistsError):
    """An output path that already holds something and would be replaced without ``--force``."""


class RenderError(TlkitError):
    """Graphviz failed or ran out of time (``automata.render``; also ``automata.figures.RenderError``)."""


class CommandError(TlkitError, ValueError):
    """Bad command-line input that is not a formula or file error (a name, a line, a limit);
    also ``automata.commands.CommandError``."""


class OptionError(TlkitError, ValueError):
    """Command-line options whose values do not fit together (``--alpha`` with ``--beta``); the
    message names the options and the values. A single option's range is its argparse type's."""


class SweepError(TlkitError, ValueError):
    """A sweep file with a missing or wrong key, or a sweep that cannot run; the message names the key."""


class ClusterError(TlkitError):
    """A Dask cluster that cannot be reached or whose workers do not run this tlkit version."""


class ImportTargetError(TlkitError, ImportError):
    """A ``module:attribute`` name that does not import (no module, an import that fails, no attribute)."""


class EnvError(TlkitError, ValueError):
    """An environment that cannot be made or used as asked (unknown id, refused argument, no explicit model)."""


class WorkBudgetError(TlkitError):
    """Work that would exceed its configured limit (simulated agent-steps of a verification, say); the message
    gives the size, its factors and the option that raises the limit. Checked before the work starts."""


class SettingsError(TlkitError, ValueError):
    """A settings value out of its range (``verify.Settings(episodes=0)``, say), refused on construction; the
    message names the field, what was expected and what was found."""


class ReplayMismatchError(TlkitError):
    """A re-run episode (``tlkit replay``) that does not come out as its report recorded it: the verdict,
    robustness, length or automaton states differ; the message says which, and both values."""
