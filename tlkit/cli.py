"""The ``tlkit`` command line: the front door to every package.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; those modules import their heavy dependencies inside ``run``, so
``tlkit --help`` stays fast. Every :class:`~tlkit.errors.TlkitError` and every file-system
error becomes one message on stderr and exit code 2, here and nowhere else.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from tlkit import __version__
from tlkit.errors import TlkitError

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
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    command = next((word for word in arguments if not word.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args, unknown = parser.parse_known_args(arguments)
    if unknown:  # reported by the subcommand, whose usage line is the one that helps
        (getattr(args, "_parser", None) or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    prog = f"tlkit {args.command}"
    try:
        return int(args._module.run(args))
    except TlkitError as error:
        _report(prog, str(error))
    except OSError as error:
        where = f": {error.filename}" if error.filename else ""
        _report(prog, f"{error.strerror or error}{where}")
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return 2


def entry() -> None:
    """The ``tlkit`` program: :func:`main` on ``sys.argv``, exiting with its code.

    An interrupted command exits 130 after its one line, and leaves at once: if the Ctrl-C
    landed while an extension module ran Python code of its own (during an import, say), the
    interpreter keeps a flag that would turn any later exit into death by SIGINT (status -2),
    whatever code the command returned. Its files are already whole or absent by then.
    """
    code = main()
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(code)


def _report(prog: str, message: str) -> None:
    first, *rest = message.splitlines() or [""]
    print(f"{prog}: error: {first}", file=sys.stderr)
    for line in rest:  # a parse error's excerpt and caret
        print(line, file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    entry()
