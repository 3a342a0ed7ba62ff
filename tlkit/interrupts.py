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

Compiled work that runs for seconds without returning to Python (a numba kernel over a long
episode, numba's first compilation) is run by :func:`call_interruptibly` on a work thread
while the main thread waits, so Ctrl-C and SIGTERM are seen at once: the work is given a short
grace to finish, then asked to stop (the kernels read a flag at every step), and a compilation,
which cannot be stopped, is left to end in the background.
"""

from __future__ import annotations

import os
import queue
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from tlkit import _start

__all__ = ["quiet_start", "end_quiet_start", "deferred_interrupt", "Terminated", "terminate_as_interrupt", "terminated", "stopped_by",
           "caused_by_interrupt", "watch_signals", "signalled",
           "call_interruptibly", "GRACE_SECONDS"]


def quiet_start() -> None:
    """When this process is the ``tlkit`` program (its console script or ``python -m tlkit``), make a Ctrl-C
    or SIGTERM before its entry point takes over end it at once: one line, exit 130 (143), no traceback.

    Done by ``tlkit/_start.py`` itself, the first import of ``tlkit/__init__.py`` (it imports nothing the
    interpreter has not loaded, so the handler comes before every other import of the program);
    :func:`tlkit.cli.entry` then puts the usual handling back (:func:`end_quiet_start`). An import of tlkit
    by any other program changes nothing.
    """
    _start.install()


def end_quiet_start() -> None:
    """Python's own Ctrl-C (``KeyboardInterrupt``) back, where :func:`quiet_start` had replaced it."""
    _start.end()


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


def stopped_by() -> str:
    """What stopped the command, as its one line says it: ``"terminated"`` after SIGTERM (:func:`terminated`),
    else ``"interrupted"`` (Ctrl-C)."""
    return "terminated" if _terminated else "interrupted"


def caused_by_interrupt(error: BaseException) -> bool:
    """Whether ``error`` was raised while handling, or because of, a ``KeyboardInterrupt``.

    Ctrl-C while a C extension initializes (numba's first compilation, an import) can surface
    as another error, e.g. an ``ImportError`` "initialization failed"; such an error is the
    interrupt it comes from. Where the extension drops the interrupt without a trace (numpy's
    first import: ``PyCapsule_Import could not import module "datetime"``), an error after a
    SIGINT or SIGTERM that :func:`watch_signals` saw counts as one too.
    """
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return signalled()


_wakeup: list[int] = []  # the read end of the pipe the interpreter writes each signal's number to
_signalled: list[int] = []


def watch_signals() -> None:
    """From now on the interpreter notes every signal's number in a pipe (``signal.set_wakeup_fd``), at the C
    level, whatever Python code then makes of the signal; :func:`signalled` reads it. For the command line's
    main thread only, and only where no wakeup descriptor is set (an event loop's own is left alone); a forked
    child stops noting (its signals are its own)."""
    if threading.current_thread() is not threading.main_thread() or _wakeup:
        return
    read, write = os.pipe()
    os.set_blocking(read, False)
    os.set_blocking(write, False)
    if signal.set_wakeup_fd(write, warn_on_full_buffer=False) != -1:  # someone else's: put it back
        signal.set_wakeup_fd(signal.set_wakeup_fd(-1))
        os.close(read)
        os.close(write)
        return
    _wakeup.append(read)
    os.register_at_fork(after_in_child=_unwatch)


def _unwatch() -> None:
    try:
        signal.set_wakeup_fd(-1)
    except ValueError:  # forked from another thread: the wakeup descriptor is not this thread's to change
        pass


def signalled() -> bool:
    """Whether SIGINT or SIGTERM has come since :func:`watch_signals`, even if what it raised was lost."""
    if _wakeup and not _signalled:
        try:
            while chunk := os.read(_wakeup[0], 4096):
                _signalled.extend(number for number in chunk if number in (signal.SIGINT, signal.SIGTERM))
        except BlockingIOError:
            pass
    return bool(_signalled)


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


#: How long work running when Ctrl-C or SIGTERM comes may take to finish on its own (its result kept)
#: before :func:`call_interruptibly` asks it to stop.
GRACE_SECONDS = 0.5
#: How long a stop is then awaited; work still running after it (a compilation) is left behind.
_STOP_SECONDS = 0.3


def call_interruptibly(function: Callable[..., Any], *args: Any, stop: Callable[[], None] | None) -> Any:
    """``function(*args)`` in the process's work thread, with Ctrl-C and SIGTERM seen in the main thread at once.

    For compiled code that holds no GIL (a numba kernel with ``nogil=True``, numba's compilation,
    which releases it): a signal then interrupts the wait, not the work. On ``KeyboardInterrupt``
    (or :class:`Terminated`) the work gets :data:`GRACE_SECONDS` to finish, then ``stop()`` is called
    (it must make the work return soon, e.g. set a flag a kernel reads); the interrupt is re-raised
    after at most a further 0.3 s, whether or not the work has returned. With ``stop=None`` (work that
    cannot be stopped and whose result is not needed once interrupted, such as a compilation) the
    interrupt is re-raised at once and the work goes on in the background (a later call waits for it);
    it must touch nothing the caller reads. Outside the main thread ``function`` is simply called.

    Example:
        >>> call_interruptibly(sum, [1, 2, 3], stop=lambda: None)
        6
    """
    if threading.current_thread() is not threading.main_thread():
        return function(*args)
    box: list[tuple[bool, Any]] = []
    finished = threading.Event()  # not Thread.join: an interrupted join marks a live thread stopped (3.11)
    try:
        _worker().put((function, args, box, finished))
        while not finished.wait(0.05):  # a signal's handler runs here, in the main thread
            pass
    except KeyboardInterrupt:
        if stop is None:
            raise
        try:
            finished.wait(GRACE_SECONDS)
        finally:
            stop()
            finished.wait(_STOP_SECONDS)
        raise
    done, value = box[0]
    if not done:
        raise value
    return value


_queue: list[tuple[int, queue.SimpleQueue]] = []  # (the process it serves, the calls it takes)


def _worker() -> queue.SimpleQueue:
    """The calls' queue of this process's one work thread, started on first use (again in a forked child).

    One thread for every call, so a parallel numba kernel keeps its OpenMP threads from call to call
    (each new calling thread would make a new team). A daemon: a compilation left running never
    holds up the interpreter's exit."""
    if not _queue or _queue[-1][0] != os.getpid():
        calls: queue.SimpleQueue = queue.SimpleQueue()
        threading.Thread(target=_serve, args=(calls,), name="tlkit-work", daemon=True).start()
        _queue.append((os.getpid(), calls))
    return _queue[-1][1]


def _serve(calls: queue.SimpleQueue) -> None:
    while True:
        function, args, box, finished = calls.get()
        try:
            box.append((True, function(*args)))
        except BaseException as error:  # re-raised in the caller's thread
            box.append((False, error))
        finally:
            finished.set()
