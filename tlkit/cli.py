"""The ``tlkit`` command line: the front door to every package.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; those modules import their heavy dependencies inside ``run`` (or an optional
``load()``, called first, see :func:`_load`), so ``tlkit --help`` stays fast. Every :class:`~tlkit.errors.TlkitError`, every file-system
error and running out of memory becomes one message on stderr and exit code 2, here and
nowhere else. Exit codes: 0 done, 1 a verification that does not hold, 2 bad input or an
error, 130 Ctrl-C, 143 SIGTERM (taken as Ctrl-C).
"""

from __future__ import annotations

import argparse
import errno
import gc
import importlib
import os
import signal
import sys
from collections.abc import Sequence

from tlkit import __version__
from tlkit.errors import TlkitError
from tlkit.interrupts import (
    Terminated,
    caused_by_interrupt,
    end_quiet_start,
    stopped_by,
    terminate_as_interrupt,
    terminated,
    watch_signals,
)

__all__ = ["main", "COMMANDS"]

#: Subcommand name -> (module, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "compile": ("automata.commands.compile", "translate formulas to FSA files and figures"),
    "render": ("automata.commands.render", "draw an FSA file as SVG, PNG or PDF"),
    "robustness": ("tlkit.commands.robustness", "robustness degree of a formula on a trace"),
    "train": ("learners.commands.train", "train centralized or semi-decentralized Q-learning"),
    "sweep": ("learners.commands.sweep", "a study over scenarios, learners, settings and seeds"),
    "verify": ("verify.commands.verify", "check a policy or traces against a specification"),
    "replay": ("verify.commands.replay", "re-run a recorded episode of a report and draw its frames"),
    "demo": ("tlkit.commands.demo", "the paper's experiment end to end, with a report"),
}


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one line on a usage error (its default, kept)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _print_message(self, message: str, file=None) -> None:
        """argparse's, without its silence when the text cannot be written (``--help > /dev/full``)."""
        if message:
            try:
                (file or sys.stderr).write(message)
            except OSError as error:
                raise OSError(error.errno, f"cannot write the output: {error.strerror or error}") from None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported (the others just list their help)."""
    parser = _Parser(
        prog="tlkit",
        description="Temporal-logic-guided multi-agent reinforcement learning toolkit.",
    )
    parser.add_argument("--version", action="version", version=f"tlkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (module_name, help_text) in COMMANDS.items():
        if name != command:
            sub.add_parser(name, help=help_text)
            continue
        module = importlib.import_module(module_name)
        child = sub.add_parser(
            name,
            help=help_text,
            description=(module.__doc__ or help_text).strip(),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(child)
        child.set_defaults(_module=module, _parser=child)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    Ctrl-C at any point, while the command's modules are imported included, is exit code 130
    and one line (an error that a Ctrl-C caused inside an extension's import counts as one).
    """
    return _main(list(sys.argv[1:] if argv is None else argv), program=False)


def _main(arguments: list[str], *, program: bool) -> int:
    """:func:`main`; ``program``: this process is the ``tlkit`` program (:func:`entry`), which ends with the
    command (so what the command's imports built may be frozen out of the collector's view, :func:`_load`)."""
    command = next((word for word in arguments if not word.startswith("-")), None)
    prog = f"tlkit {command}" if command in COMMANDS else "tlkit"
    try:
        return _run(arguments, command, program=program)
    except TlkitError as error:
        _report(prog, str(error))
    except KeyboardInterrupt as error:
        print(f"{prog}: {'terminated' if isinstance(error, Terminated) else 'interrupted'}", file=sys.stderr)
        return 130
    except MemoryError:  # what no budget foresaw: still one line, and the staged output is gone
        _report(prog, "ran out of memory; nothing more was written (a smaller problem, or a lower limit "
                      "such as --max-states or --memory-budget, is refused before the work starts)")
    except OSError as error:
        if caused_by_interrupt(error):
            return _interrupted(prog)
        if error.errno == errno.EPIPE:  # the reader closed the pipe (| head): nothing to say to anyone
            return 128 + signal.SIGPIPE
        where = f": {error.filename}" if error.filename else ""
        _report(prog, f"{error.strerror or error}{where}")
    except Exception as error:
        if not caused_by_interrupt(error):
            raise
        return _interrupted(prog)
    return 2


def _run(arguments: list[str], command: str | None, *, program: bool = False) -> int:
    parser = build_parser(command if command in COMMANDS else None)
    args, unknown = parser.parse_known_args(arguments)
    if unknown:  # reported by the subcommand, whose usage line is the one that helps
        (getattr(args, "_parser", None) or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    if program:
        _load(args._module)
    return int(args._module.run(args))


def _load(module) -> None:
    """Import the command's modules (its ``load()``, if it has one) with Python's cyclic garbage collector
    off, then freeze what they built out of its view (:func:`gc.freeze`) and turn it back on.

    Only for the program, which ends with the command: numba's import alone builds some 400,000 objects
    that live as long as the process, and the collector, left on, traverses them again and again while
    they are built (about 140 small collections and one full one, 50-60 ms of ``tlkit train paper``'s
    0.7 s). Frozen, later collections skip them; anything the command makes afterwards is collected as usual.
    """
    load = getattr(module, "load", None)
    gc.disable()
    try:
        if load is not None:
            load()
    finally:
        gc.freeze()
        gc.enable()


def _interrupted(prog: str) -> int:
    print(f"{prog}: {stopped_by()}", file=sys.stderr)
    return 130


#: Exit status of a command stopped by SIGTERM (128 + 15, what a shell reports for a killed job).
EXIT_TERMINATED = 128 + signal.SIGTERM


def entry() -> None:
    """The ``tlkit`` program: :func:`main` on ``sys.argv``, exiting with its code.

    SIGTERM is taken as Ctrl-C (:func:`tlkit.interrupts.terminate_as_interrupt`): the command
    stops the same way, its files whole or absent, and the program exits 143 instead of 130.
    An interrupted command exits 130 after its one line, and leaves at once: if the Ctrl-C
    landed while an extension module ran Python code of its own (during an import, say), the
    interpreter keeps a flag that would turn any later exit into death by SIGINT (status -2),
    whatever code the command returned. Its files are already whole or absent by then.

    Output that cannot be written (``tlkit --help > /dev/full``, a closed pipe) is an error:
    one line on stderr and exit code 2 (or the signal's status for a closed pipe, as other
    tools do), never a silent 0.
    """
    try:  # set up inside: a Ctrl-C or SIGTERM from the moment the start's handler is gone is caught below
        terminate_as_interrupt()
        watch_signals()  # an interrupt that an extension's import drops still counts as one (caused_by_interrupt)
        end_quiet_start()
        code = _main(sys.argv[1:], program=True)
    except SystemExit as leaving:  # argparse's --help, --version and usage errors end this way
        code = leaving.code if isinstance(leaving.code, int) else (0 if leaving.code is None else 2)
        if leaving.code is not None and not isinstance(leaving.code, int):
            print(leaving.code, file=sys.stderr)
    except KeyboardInterrupt:  # before main() took over (it says which command itself)
        code = _interrupted("tlkit")
    code = _flushed(code)
    if terminated():
        _leave(EXIT_TERMINATED)
    if code == 130:
        _leave(130)
    _end(code)


def _end(code: int) -> None:
    """Exit with ``code`` as the interpreter's own exit would, without its teardown of the modules.

    Python's exit waits for the program's threads, runs its ``atexit`` functions and flushes the
    standard streams; then it clears each module and collects, again and again, the cyclic garbage
    that leaves: after numba's import and one compiled function that is 0.2-0.8 s unless the objects
    alive are frozen (:func:`gc.freeze`), and 30-40 ms even then, a twentieth of ``tlkit train
    paper``. A command leaves nothing for that teardown to do (each of its files is written whole and
    closed by then), so once no thread but daemon ones is alive the ``atexit`` functions run here and
    the process ends at once (:func:`os._exit`). A thread still alive (a pool a library left running)
    gets the interpreter's whole exit, which waits for it, with the objects alive now frozen.
    """
    import atexit
    import threading

    gc.freeze()
    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
        sys.exit(code)
    atexit._run_exitfuncs()
    _leave(code)


def _flushed(code: int) -> int:
    """``code`` once what the command printed is written; if it cannot be, leave with 2 after one
    line on stderr (141, silently, for a reader that closed the pipe, as other tools do)."""
    try:
        sys.stdout.flush()
    except OSError as error:
        if error.errno == errno.EPIPE:
            _leave(128 + signal.SIGPIPE)
        print(f"tlkit: error: cannot write the output: {error.strerror or error}", file=sys.stderr)
        _leave(code or 2)
    return code


def _leave(code: int) -> None:
    """Exit with ``code`` at once, after writing what can be written."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except OSError:
            pass
    os._exit(code)


def _report(prog: str, message: str) -> None:
    first, *rest = message.splitlines() or [""]
    print(f"{prog}: error: {first}", file=sys.stderr)
    for line in rest:  # a parse error's excerpt and caret
        print(line, file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    entry()
