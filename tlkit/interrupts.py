"""Ctrl-C held back across a call that would lose it, then raised when the call returns.

A SIGINT that lands while numba compiles a kernel is raised inside llvmlite's ctypes
callback, where ctypes prints "Exception ignored" and drops it: the program goes on as if
nothing had been pressed (a demo that should stop ran every remaining step). Inside
:func:`deferred_interrupt` the signal only sets a flag; the ``KeyboardInterrupt`` comes when
the block ends, at a point where the caller's handling sees it.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["deferred_interrupt"]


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
    signal.signal(signal.SIGINT, lambda number, frame: pressed.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if pressed:
        raise KeyboardInterrupt
