"""Spot's translation where its failure cannot take the caller down: a child process with limits.

Spot allocates without bound on some formulas and, out of memory, throws ``std::bad_alloc``
where nothing catches it: the process aborts (exit -6) with no message. Run in a forked
child whose address space is capped (``resource.setrlimit(RLIMIT_AS)``) and whose time is
capped, the same failure becomes an :class:`AutomatonTooLargeError` naming the limit.
Only plain data (numpy tables) comes back; Spot objects do not pickle.

A fork costs 5-40 ms (measured on this machine, idle to loaded), ten times the 1-3 ms of
translating ``F a & F b & F c``; so ``isolate="auto"`` forks only formulas whose size
(temporal operators plus propositions, :func:`risky`) is past :data:`RISKY_SIZE`, where
Spot's own time is at least tens of milliseconds and the fork is lost in it.
"""

from __future__ import annotations

import faulthandler
import os
import re
import resource
import signal
from collections.abc import Callable
from typing import Any

import tlkit.errors
from tlkit.errors import AutomatonTooLargeError, TlkitError, TranslationError

__all__ = ["DEFAULT_MEMORY_LIMIT", "DEFAULT_TIME_LIMIT", "RISKY_SIZE", "ISOLATE", "risky", "run_isolated",
           "available_memory", "check_states"]

#: Bytes Spot may allocate in the child, beyond what the process already holds.
DEFAULT_MEMORY_LIMIT = 4 << 30
#: Seconds one isolated Spot translation may take.
DEFAULT_TIME_LIMIT = 600.0
#: ``isolate="auto"`` forks formulas with more temporal operators plus propositions.
RISKY_SIZE = 12
ISOLATE = ("auto", "always", "never")
_QUOTED = re.compile(r'"(?:[^"\\]|\\.)*"')
_TEMPORAL = re.compile(r"\b(?:X\[!\]|[FGXURWM])")


def check_states(n_states: int, max_states: int) -> None:
    """Refuse a minimal automaton of more than ``max_states`` states, Spot's or a product's (one message)."""
    if n_states > max_states:
        raise AutomatonTooLargeError(
            f"the automaton has {n_states:,} states, over the limit of {max_states:,} (max_states)"
        )


def risky(text: str, n_props: int) -> bool:
    """Whether Spot text is big enough to translate in a child (see the module's note)."""
    operators = len(_TEMPORAL.findall(_QUOTED.sub(" ", text)))
    return operators + n_props > RISKY_SIZE


def _virtual_size() -> int:
    try:
        with open("/proc/self/statm") as stat:
            return int(stat.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def available_memory(memory_limit: int) -> int:
    """Bytes work may still allocate under ``memory_limit``: less where the process's own
    address-space limit (``ulimit -v``) leaves less room beside what it already holds."""
    inherited = _inherited_limit(memory_limit)
    return memory_limit if inherited is None else max(0, inherited - _virtual_size())


def _lowered_limit(wanted: int) -> tuple[int, int]:
    """``(soft, hard)`` address-space limits for the child: ``wanted``, or the process's own
    soft limit where that is lower; the hard limit is left as it is. Limits only go down: an
    unprivileged process may not raise its hard limit (``ulimit -v`` sets both), and a soft
    limit the user chose is kept."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    return (wanted if soft == resource.RLIM_INFINITY else min(wanted, soft)), hard


def _inherited_limit(memory_limit: int) -> int | None:
    """The address-space limit the process already has, if it is lower than the one the child would get."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY or soft >= _virtual_size() + memory_limit else soft


def _child(connection, function: Callable[..., Any], args: tuple, memory_limit: int) -> None:
    faulthandler.disable()  # an abort here is expected and reported by the parent
    try:
        resource.setrlimit(resource.RLIMIT_AS, _lowered_limit(_virtual_size() + memory_limit))
        result = ("ok", function(*args))
    except MemoryError:
        result = ("memory", "")
    except TlkitError as error:
        result = (type(error).__name__, str(error))
    except BaseException as error:  # noqa: BLE001 - a bug in the child is reported as itself, never printed here
        result = ("bug", f"{type(error).__name__}: {error}")
    try:
        connection.send(result)
    except MemoryError:  # the answer itself did not fit under the limit
        connection.send(("memory", ""))
    connection.close()


def run_isolated(
    function: Callable[..., Any], args: tuple, *, memory_limit: int, time_limit: float, what: str
) -> Any:
    """``function(*args)`` in a forked child under the limits; its result, or an error naming them.

    Raises:
        AutomatonTooLargeError: the child ran out of memory or time (``what`` says doing what).
        TranslationError: the child crashed otherwise.
        TlkitError: whatever tlkit error ``function`` raised, by class and message.
    """
    import multiprocessing  # here: a translation run in-process (the usual one) need not import it

    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(sender, function, args, memory_limit), daemon=True)
    child.start()
    sender.close()
    try:
        if not receiver.poll(time_limit):
            raise AutomatonTooLargeError(f"Spot did not finish {what} within {time_limit:g} s (time_limit)")
        try:
            kind, value = receiver.recv()
        except EOFError:
            child.join()
            raise _death(child.exitcode, memory_limit, what) from None
        except MemoryError:  # the answer fitted in the child but not beside what this process holds
            raise AutomatonTooLargeError(
                f"the answer of {what} does not fit in this process's memory (memory_limit bounds the child)"
            ) from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receiver.close()
    return _outcome(kind, value, memory_limit, what)


def _outcome(kind: str, value: Any, memory_limit: int, what: str) -> Any:
    if kind == "ok":
        return value
    if kind == "memory":
        raise AutomatonTooLargeError(_memory_message(memory_limit, what))
    if kind == "bug":
        raise RuntimeError(f"while {what} in a child process: {value}")

    raise getattr(tlkit.errors, kind, TranslationError)(value)


def _memory_message(memory_limit: int, what: str) -> str:
    inherited = _inherited_limit(memory_limit)
    if inherited is not None:
        return (f"Spot ran out of memory {what} (the process's address-space limit of "
                f"{inherited / (1 << 20):,.0f} MB, ulimit -v, is below memory_limit)")
    return f"Spot ran out of memory {what} (limit {memory_limit / (1 << 20):,.0f} MB) (memory_limit)"


def _death(exitcode: int | None, memory_limit: int, what: str) -> TlkitError:
    if exitcode is not None and exitcode in (-signal.SIGABRT, -signal.SIGKILL, -signal.SIGSEGV, -signal.SIGBUS):
        # std::bad_alloc thrown where nothing catches it aborts; so does a failed allocation
        # inside Spot's BDD library, which may then also fault
        return AutomatonTooLargeError(_memory_message(memory_limit, what) + f" [exit {exitcode}]")
    return TranslationError(f"Spot's process ended without an answer {what} (exit code {exitcode})")
