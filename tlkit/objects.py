"""Objects named on the command line as ``module:attribute``.

``mypolicies:policy`` imports the module ``mypolicies`` from the current directory or the
installed packages and returns its attribute ``policy``; the attribute may be dotted
(``mymod:agents.first``) and the module a file (``controllers/spread.py:policy``). Whatever goes
wrong — a malformed name, no such module, a module that raises while it is imported, no such
attribute — is one :class:`~tlkit.errors.ImportTargetError` line naming the name and the cause.

Example:
    >>> load_object("math:pi")
    3.141592653589793
    >>> load_object("math:tau.real")
    6.283185307179586
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

from tlkit.errors import ImportTargetError

__all__ = ["load_object", "split_target", "describe_error"]


def split_target(text: str) -> tuple[str, str]:
    """``"pkg.mod:attr.sub"`` -> ``("pkg.mod", "attr.sub")``; the module may be a ``.py`` path.

    Raises:
        ImportTargetError: not of the form ``module:attribute``.
    """
    module, sep, attribute = str(text).rpartition(":")
    if not sep or not module or not attribute or not all(part.isidentifier() for part in attribute.split(".")):
        raise ImportTargetError(f"expected module:attribute (e.g. mypolicies:policy), found {text!r}")
    return module, attribute


def load_object(text: str) -> Any:
    """The object ``module:attribute`` names.

    The current directory is searched first (as ``python -m`` would), then the installed
    packages; a module given as a ``.py`` path is loaded from that file.

    Raises:
        ImportTargetError: see the module docstring.
    """
    module_name, attribute = split_target(text)
    module = _from_file(module_name, text) if module_name.endswith(".py") else _import(module_name, text)
    value: Any = module
    done: list[str] = []
    for part in attribute.split("."):
        if not hasattr(value, part):
            names = [n for n in dir(value) if not n.startswith("_")]
            shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
            owner = f"{module_name}:{'.'.join(done)}" if done else f"module {module_name!r}"
            raise ImportTargetError(f"{text}: {owner} has no attribute {part!r} (it has: {shown or 'nothing public'})")
        value = getattr(value, part)
        done.append(part)
    return value


def _import(name: str, text: str) -> ModuleType:
    here = os.getcwd()
    added = here not in sys.path
    if added:
        sys.path.insert(0, here)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        missing = error.name or ""
        if missing == name or name.startswith(missing + "."):
            raise ImportTargetError(f"{text}: no module named {missing!r} in the current directory ({here}) "
                                    "or the installed packages") from None
        raise ImportTargetError(f"{text}: importing {name!r} failed: {describe_error(error)}") from None
    except (Exception, SystemExit) as error:  # the user's module raised (or exited) while it ran: say where, in one line
        raise ImportTargetError(f"{text}: importing {name!r} failed: {describe_error(error)}") from None
    finally:
        if added and here in sys.path:
            sys.path.remove(here)


def _from_file(path_text: str, text: str) -> ModuleType:
    path = Path(path_text)
    if not path.is_file():
        raise ImportTargetError(f"{text}: no file {path_text!r}")
    spec = importlib.util.spec_from_file_location(f"_tlkit_user_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise ImportTargetError(f"{text}: {path_text!r} cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as error:
        raise ImportTargetError(f"{text}: importing {path_text!r} failed: {describe_error(error)}") from None
    return module


def describe_error(error: BaseException) -> str:
    """``ZeroDivisionError: division by zero (mymod.py, line 3)``: the innermost frame of the user's code."""
    frames = traceback.extract_tb(error.__traceback__)
    where = ""
    if isinstance(error, SyntaxError) and error.filename:
        where = f" ({Path(error.filename).name}, line {error.lineno})"
        message = error.msg
    else:
        message = str(error).splitlines()[0] if str(error) else ""
        if frames:
            last = frames[-1]
            where = f" ({Path(last.filename).name}, line {last.lineno})"
    return f"{type(error).__name__}: {message}{where}" if message else f"{type(error).__name__}{where}"
