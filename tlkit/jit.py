"""numba kernels made ready at the cost of what they use: one place every compiled kernel of the
project is loaded (or compiled) before its first call.

numba refreshes its CPU target before it even looks in its disk cache: that imports its whole
lowering library (every numpy and CPython implementation it can compile, and SciPy's linear algebra
for its BLAS check), 0.3-0.5 s, which only compiling uses; loading cached machine code needs only
numba's runtime (NRT). :func:`load_or_compile` makes a dispatcher ready for one signature at that
cost on a cache hit; :class:`Kernel` does it on the first call with each kind of arguments.

A cached kernel's load still imports every module whose compiled functions it calls: a kernel that
calls numba's ``np.searchsorted`` (or anything else of ``numba.np.arraymath``) brings back the same
0.3 s through that module's import, so kernels on a command's path write such loops out
(``tests/test_kernel_cache.py`` checks ``tlkit train``'s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Kernel", "compiled", "kinds_of", "load_or_compile", "load_or_compile_for"]


def load_or_compile(dispatcher: Any, signature: tuple) -> None:
    """Make ``dispatcher`` (a numba dispatcher) ready for ``signature``: load its machine code from numba's
    cache, else compile it (and cache it), as ``dispatcher.compile(signature)`` does, at less cost on a hit.

    The first refresh of numba's target during this call initializes just the runtime; a cache miss then
    compiles, and compiling refreshes again: that second refresh is numba's whole one. The override is set
    and removed under numba's compiler lock, which every refresh runs under, so no other thread's
    compilation sees it.
    """
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.runtime import rtsys

    context = dispatcher.targetctx
    calls = [0]

    def refresh() -> None:
        calls[0] += 1
        if calls[0] == 1:
            rtsys.initialize(context)
        else:
            type(context).refresh(context)

    with global_compiler_lock:
        context.refresh = refresh  # an instance attribute: shadows the method for this call only
        try:
            dispatcher.compile(signature)
        finally:
            del context.refresh


def load_or_compile_for(dispatcher: Any, args: tuple) -> None:
    """:func:`load_or_compile` for the signature numba gives a call with ``args``."""
    load_or_compile(dispatcher, tuple(dispatcher.typeof_pyval(a) for a in args))


def _kind(value: object) -> object:
    """What numba's signature of a call depends on, for ``value`` (an array's type, dimensions, layout,
    writability; another value's Python type), without numba's slower typing."""
    if isinstance(value, np.ndarray):
        flags = value.flags
        return value.dtype.num, value.ndim, flags.c_contiguous, flags.f_contiguous, flags.writeable
    return type(value)


def kinds_of(args: tuple) -> tuple:
    """The kinds of a call's arguments (:func:`_kind`): equal kinds, equal compiled signature."""
    return tuple(_kind(a) for a in args)


class Kernel:
    """A numba dispatcher made ready (:func:`load_or_compile`) on the first call with each kind of arguments."""

    __slots__ = ("dispatcher", "seen")

    def __init__(self, dispatcher: Any) -> None:
        self.dispatcher = dispatcher
        self.seen: set[tuple] = set()  # kinds of arguments already loaded (or compiled) in this process

    def ready(self, args: tuple) -> None:
        """Load or compile the machine code for ``args`` unless this process has it already."""
        kinds = kinds_of(args)
        if kinds not in self.seen:
            load_or_compile_for(self.dispatcher, args)
            self.seen.add(kinds)

    def __call__(self, *args: Any) -> Any:
        self.ready(args)
        return self.dispatcher(*args)


_KERNELS: dict[tuple, Kernel] = {}


def compiled(function: Callable) -> Kernel:
    """``function`` compiled by numba (``njit(cache=True, nogil=True)``), once per process, as a
    :class:`Kernel`; numba is imported on the first call (small inputs never need it)."""
    key = (function.__module__, function.__qualname__)
    if key not in _KERNELS:
        import numba

        _KERNELS[key] = Kernel(numba.njit(cache=True, nogil=True)(function))
    return _KERNELS[key]
