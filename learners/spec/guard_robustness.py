"""Progress guards as small postfix programs, evaluated on proposition robustness.

A guard ``D_phi^q`` (paper eq. 3.10) is a Boolean formula over propositions. Its robustness
(eq. 2.5) uses only ``-``, ``min`` and ``max``, so it compiles to a postfix program that the
numpy evaluator here and the compiled training kernels (:mod:`learners.qlearning.kernels`) both run,
one program per automaton state, concatenated with offsets. :func:`evaluate` is the reference: the
kernels' ``_guard`` and the black-box monitor's one-step evaluator (:class:`learners.spec.monitor.SpecMonitor`)
are replayed against it (``tests/test_kernel_replay.py``).

Example:
    >>> import numpy as np
    >>> from tlkit import parse
    >>> program = compile_guards([parse("a | !b")], ("a", "b"))
    >>> evaluate(program, np.array([0]), np.array([[-2.0, -0.5]]), rho_max=1.0).tolist()
    [0.5]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tlkit.errors import InvalidAutomatonError
from tlkit.formula import And, Const, Formula, Iff, Implies, Not, Or, Prop

__all__ = ["GuardProgram", "compile_guards", "evaluate", "OP_PROP", "OP_CONST", "OP_NEG", "OP_MIN", "OP_MAX"]

OP_PROP, OP_CONST, OP_NEG, OP_MIN, OP_MAX = 0, 1, 2, 3, 4


@dataclass(frozen=True, slots=True)
class GuardProgram:
    """Postfix programs of several guards.

    Attributes:
        ops: ``(L,)`` int64 opcodes.
        args: ``(L,)`` int64: the proposition index of ``OP_PROP``; ``+1``/``-1`` (true/false) of ``OP_CONST``.
        offsets: ``(n_guards + 1,)``: guard ``k`` is ``ops[offsets[k]:offsets[k + 1]]``.
        depth: the largest stack any guard needs.
    """

    ops: np.ndarray
    args: np.ndarray
    offsets: np.ndarray
    depth: int


def compile_guards(guards: Sequence[Formula], names: Sequence[str]) -> GuardProgram:
    """Compile guard formulas over the propositions ``names`` (their index = robustness column).

    Raises:
        InvalidAutomatonError: a guard with a temporal operator, a predicate or an unknown proposition.
    """
    index = {name: i for i, name in enumerate(names)}
    ops: list[int] = []
    args: list[int] = []
    offsets = [0]
    depth = 1
    for guard in guards:
        code: list[tuple[int, int]] = []
        _emit(guard, index, code)
        ops.extend(op for op, _ in code)
        args.extend(arg for _, arg in code)
        offsets.append(len(ops))
        depth = max(depth, _depth(code))
    return GuardProgram(np.array(ops, dtype=np.int64), np.array(args, dtype=np.int64),
                        np.array(offsets, dtype=np.int64), depth)


def _emit(f: Formula, index: dict[str, int], out: list[tuple[int, int]]) -> None:
    if isinstance(f, Const):
        out.append((OP_CONST, 1 if f.value else -1))
    elif isinstance(f, Prop):
        if f.name not in index:
            raise InvalidAutomatonError(f"guard proposition {f.name!r} is not one of the automaton's "
                                        f"({', '.join(index)})")
        out.append((OP_PROP, index[f.name]))
    elif isinstance(f, Not):
        _emit(f.arg, index, out)
        out.append((OP_NEG, 0))
    elif isinstance(f, And | Or):
        _emit(f.left, index, out)
        _emit(f.right, index, out)
        out.append((OP_MIN if isinstance(f, And) else OP_MAX, 0))
    elif isinstance(f, Implies):
        _emit(Or(Not(f.left), f.right), index, out)
    elif isinstance(f, Iff):
        _emit(Or(And(f.left, f.right), And(Not(f.left), Not(f.right))), index, out)
    else:
        raise InvalidAutomatonError(f"a progress guard must be Boolean over propositions, found {type(f).__name__}")


def _depth(code: list[tuple[int, int]]) -> int:
    size = deepest = 0
    for op, _ in code:
        size += 1 if op in (OP_PROP, OP_CONST) else (-1 if op in (OP_MIN, OP_MAX) else 0)
        deepest = max(deepest, size)
    return deepest


def evaluate(program: GuardProgram, which: np.ndarray, rho: np.ndarray, *, rho_max: float) -> np.ndarray:
    """Robustness of guard ``which[b]`` on proposition robustness ``rho[b]`` for every ``b``.

    Args:
        program: compiled guards.
        which: ``(B,)`` guard index (the automaton state).
        rho: ``(B, n_props)`` proposition robustness.
        rho_max: robustness of ``true``.

    Returns:
        ``(B,)`` float64.
    """
    which = np.asarray(which, dtype=np.int64)
    out = np.empty(which.shape[0])
    for k in np.unique(which):  # one vectorized pass per distinct automaton state in the batch
        rows = np.flatnonzero(which == k)
        out[rows] = _run(program, int(k), rho[rows], rho_max)
    return out


def _run(program: GuardProgram, k: int, rho: np.ndarray, rho_max: float) -> np.ndarray:
    stack: list[np.ndarray] = []
    for i in range(program.offsets[k], program.offsets[k + 1]):
        op, arg = program.ops[i], program.args[i]
        if op == OP_PROP:
            stack.append(rho[:, arg])
        elif op == OP_CONST:
            stack.append(np.full(rho.shape[0], arg * rho_max))
        elif op == OP_NEG:
            stack.append(-stack.pop())
        else:
            right, left = stack.pop(), stack.pop()
            stack.append(np.minimum(left, right) if op == OP_MIN else np.maximum(left, right))
    return stack[0]
