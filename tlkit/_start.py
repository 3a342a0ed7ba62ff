"""Imported first by ``tlkit/__init__.py``: when the process is the ``tlkit`` program (its console script or
``python -m tlkit``), a Ctrl-C or SIGTERM before its entry point takes over ends it at once: one line, exit 130
(143), no traceback. Any other program importing tlkit is left as it is.

This module imports nothing that the interpreter has not already loaded when it runs (``sys``, ``os`` and
the built-in ``_signal``), so the handler is in place before any other import of the program: everything of
tlkit's, numpy's, even ``typing`` and ``threading``. What comes before it is the interpreter's own start (its
``site`` module and the ``.pth`` files of the environment), which no package can reach. :func:`tlkit.cli.entry`
then puts the usual handling back (:func:`end`). Nothing is written before then, so leaving at once loses nothing.
"""

import _signal  # type: ignore[import-not-found]  # signal.py itself, without its enum import
import os
import sys


def _is_tlkit_program() -> bool:
    argv, orig = sys.argv, getattr(sys, "orig_argv", [])
    if argv and os.path.basename(argv[0]) == "tlkit":
        return True
    return argv[:1] == ["-m"] and "-m" in orig and orig[orig.index("-m") + 1:orig.index("-m") + 2] == ["tlkit"]


def leave(number, frame) -> None:
    """The handler while the program starts: one line, then exit ``128 + number`` at once."""
    os.write(2, b"tlkit: terminated\n" if number == _signal.SIGTERM else b"tlkit: interrupted\n")
    os._exit(128 + number)


def install() -> None:
    """:func:`leave` for SIGINT and SIGTERM when this process is the ``tlkit`` program, its main thread
    imports tlkit and Ctrl-C still has Python's default handler; else nothing."""
    if not _is_tlkit_program() or _signal.getsignal(_signal.SIGINT) is not _signal.default_int_handler:
        return
    try:
        _signal.signal(_signal.SIGINT, leave)
    except ValueError:  # not the main thread: its signals are not this import's to take
        return
    _signal.signal(_signal.SIGTERM, leave)


def end() -> None:
    """Python's own Ctrl-C (``KeyboardInterrupt``) and SIGTERM's default back, where :func:`install` had
    replaced them."""
    if _signal.getsignal(_signal.SIGINT) is leave:
        _signal.signal(_signal.SIGINT, _signal.default_int_handler)
    if _signal.getsignal(_signal.SIGTERM) is leave:
        _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)


install()
