"""Per-trace checks: the automaton's verdict, the spec's robustness, and their agreement.

A trace of ``L`` positions is *accepted* when the automaton state after its last position
is accepting (for co-safe specs, whose accepting states are absorbing, that is "accepted
within the horizon"). Its robustness is ``tlkit.robustness(spec, trace)`` on the same ``L``
positions (paper eq. 2.5). The sign theorem says ``rho > 0`` implies accepted and
``rho < 0`` rejected; ``rho == 0`` claims nothing (DESIGN: semantics in one place). A trace
that breaks it is a *disagreement*: an automaton inconsistent with its formula (a file edited
by hand), or else an internal error in the valuation or the robustness
(:mod:`verify.consistency` tells which); the report shows it trace by trace and never
averages it away.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tlkit.formula import Formula
from tlkit.semantics import DEFAULT_RHO_MAX, robustness
from verify.model import sink_states

__all__ = ["TraceChecks", "check", "run_automaton", "spec_robustness"]


@dataclass(frozen=True, slots=True)
class TraceChecks:
    """Verdicts of ``N`` traces.

    Attributes:
        accepted: ``(N,)`` bool, the automaton's verdict.
        first_accept: ``(N,)`` int64, the first position whose automaton state is an
            accepting sink (from there the trace is accepted whatever follows), ``-1`` if none:
            always on rejected traces, and on every trace of a spec whose accepting states can be
            left (``G p``: its accepting state at position 0 settles nothing).
        robustness: ``(N,)`` float64, the spec's robustness on the whole trace.
        lengths: ``(N,)`` int64 positions per trace.
        final_state: ``(N,)`` int64 automaton state after the last position.
    """

    accepted: np.ndarray
    first_accept: np.ndarray
    robustness: np.ndarray
    lengths: np.ndarray
    final_state: np.ndarray

    @property
    def disagreements(self) -> np.ndarray:
        """``(N,)`` bool: ``rho > 0`` but rejected, or ``rho < 0`` but accepted."""
        return ((self.robustness > 0) & ~self.accepted) | ((self.robustness < 0) & self.accepted)


def run_automaton(table: np.ndarray, initial: int, valuations: np.ndarray) -> np.ndarray:
    """States ``(N, T)`` after each position for valuation indices ``(N, T)``."""
    states = np.empty(valuations.shape, dtype=np.int64)
    q = np.full(valuations.shape[0], int(initial), dtype=np.int64)
    for t in range(valuations.shape[1]):
        q = table[q, valuations[:, t]]
        states[:, t] = q
    return states


def spec_robustness(
    spec: Formula,
    signals: Mapping[str, np.ndarray],
    lengths: np.ndarray,
    *,
    rho_max: float = DEFAULT_RHO_MAX,
) -> np.ndarray:
    """Robustness ``(N,)`` of ``spec`` on each trace's first ``lengths[i]`` positions.

    Traces of equal length are evaluated in one batched call, so the loop runs once per
    distinct length.

    Args:
        spec: the formula.
        signals: name -> ``(N, T)`` arrays.
        lengths: ``(N,)`` with ``1 <= lengths <= T``.
    """
    lengths = np.asarray(lengths, dtype=np.int64)
    out = np.empty(lengths.size)
    for length in np.unique(lengths):
        rows = np.flatnonzero(lengths == length)
        part = {name: np.asarray(values)[rows, :length] for name, values in signals.items()}
        out[rows] = robustness(spec, part, rho_max=rho_max)
    return out


def check(
    table: np.ndarray,
    accepting: Sequence[int] | frozenset[int],
    states: np.ndarray,
    lengths: np.ndarray,
    rho: np.ndarray,
) -> TraceChecks:
    """Assemble :class:`TraceChecks` from automaton states ``(N, T)`` and robustness ``(N,)``."""
    lengths = np.asarray(lengths, dtype=np.int64)
    is_accepting = np.zeros(table.shape[0], dtype=bool)
    is_accepting[list(accepting)] = True
    positions = np.arange(states.shape[1])
    inside = positions[None, :] < lengths[:, None]
    settled = is_accepting & sink_states(table)  # accepting sinks
    hits = settled[states] & inside
    first = np.where(hits.any(axis=1), hits.argmax(axis=1), -1)
    final = states[np.arange(states.shape[0]), lengths - 1]
    return TraceChecks(is_accepting[final], first.astype(np.int64), np.asarray(rho, dtype=np.float64), lengths, final)
