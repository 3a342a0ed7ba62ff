"""Ctrl-C and SIGTERM: held back across a call that would lose them, and SIGTERM handled as Ctrl-C.

A SIGINT that lands while numba compiles a kernel is raised inside llvmlite's ctypes
callback, where ctypes prints "Exception ignored" and drops it: the program goes on as if
nothing had been pressed (a demo that should stop ran every remaining step). Inside
:func:`deferred_interrupt` the signal only sets a flag; the ``KeyboardInterrupt`` comes when
the block ends, at a point where the caller's handling sees it.

The command line also takes SIGTERM (``kill``, a job scheduler's stop, a container's shutdown)
as Ctrl-C (:func:`terminate_as_interrupt`): it raises :class:`Terminated`, a
``KeyboardInterrupt``, so the same handling runs (staged output removed, training stopped
between chunks) and the program then exits 143 (128 + SIGTERM) instead of 130.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["deferred_interrupt", "Terminated", "terminate_as_interrupt", "terminated", "caused_by_interrupt"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be (see :func:`terminate_as_interrupt`)."""


_terminated: list[int] = []
_owner: list[int] = []  # the process that asked; a forked worker dies of SIGTERM as usual


def _on_sigterm(number, frame) -> None:
    if _owner and os.getpid() != _owner[-1]:  # a forked child (a pool's worker): the default, death
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    _terminated.append(number)
    raise Terminated


def terminate_as_interrupt() -> None:
    """From now on SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``) in the main thread
    of this process; processes forked from it keep SIGTERM's default (they end)."""
    _owner.append(os.getpid())
    signal.signal(signal.SIGTERM, _on_sigterm)


def terminated() -> bool:
    """Whether SIGTERM came since :func:`terminate_as_interrupt`, even if what it raised was handled."""
    return bool(_terminated)


def caused_by_interrupt(error: BaseException) -> bool:
    """Whether ``error`` was raised while handling, or because of, a ``KeyboardInterrupt``.

    Ctrl-C while a C extension initializes (numba's first compilation, an import) can surface
    as another error, e.g. an ``ImportError`` "initialization failed"; such an error is the
    interrupt it comes from.
    """
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return False


@contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Run the block with SIGINT recorded instead of raised; raise ``KeyboardInterrupt`` after it if one came.

    Only in the main thread and only where SIGINT has Python's default handler (a worker
    that ignores SIGINT, or a program with its own handler, keeps its own); elsewhere the
    block runs unchanged.

    Example:
        >>> import os, signal
        >>> try:
        ...     with deferred_interrupt():
        ...         os.kill(os.getpid(), signal.SIGINT)  # held back: the block goes on
        ...         finished = True
        ... except KeyboardInterrupt:
        ...     print("interrupted after the block:", finished)
        interrupted after the block: True
    """
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    pressed: list[int] = []
    term = signal.getsignal(signal.SIGTERM) is _on_sigterm  # SIGTERM taken as Ctrl-C is held back too
    def hold(number, frame) -> None:
        pressed.append(number)
        if number == signal.SIGTERM:
            _terminated.append(number)

    signal.signal(signal.SIGINT, hold)
    if term:
        signal.signal(signal.SIGTERM, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        if term:
            signal.signal(signal.SIGTERM, _on_sigterm)
    if pressed:
        raise Terminated if signal.SIGTERM in pressed else KeyboardInterrupt
