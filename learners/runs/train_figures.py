"""The run directory's figures, drawn in a second Python process while this one trains.

matplotlib takes longer to import than ``tlkit train paper`` takes to train (about 0.5 s of a
2 s command on a quiet machine, as long again to draw), and the training needs none of it. So
:func:`learners.runs.rundir.train_run` starts this module as a child process before it trains
(:meth:`FigureProcess.start`): the child imports matplotlib on the other core, then waits for the
figures' data on its standard input, draws them and writes them (:func:`tlkit.files.atomic_write`)
into the staged run directory while the parent writes the other files. The figures are the ones
:mod:`learners.analysis.figures` draws in-process, byte for byte.

The child is started only where it can help: when this process has not imported matplotlib yet
(a study training many runs in one process pays for it once) and a second CPU is free (at least two
usable, and fewer tasks runnable now than CPUs, :func:`_a_cpu_is_free`). The environment variable
``TLKIT_FIGURES`` overrides that choice: ``here`` draws in this process, ``child`` always starts one.
If the child fails in any way (it could not start, died, or refused the data), the parent draws
the figures itself, so an error is the in-process one (e.g. matplotlib missing). The child ignores
Ctrl-C (a run stopped by Ctrl-C still gets its figures); it exits when its input closes, and the
parent kills it when the run is abandoned.
"""

from __future__ import annotations

import io
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from tlkit.errors import OptionError

__all__ = ["FigureProcess", "Figure", "draw_here", "grid_view", "ENV"]

#: One figure: the :mod:`learners.analysis.figures` function that draws it, its arguments, the file.
Figure = tuple[str, tuple, dict, Path]

#: The environment variable that chooses where the figures are drawn: auto (default), here or child.
ENV = "TLKIT_FIGURES"

#: The folder holding the learners package: first on the child's path, which has no working directory on it
#: (``-P``), so the child imports the parent's packages, not a folder of the same name where it runs.
_ROOT = Path(__file__).resolve().parents[2]


def draw_here(jobs: Sequence[Figure]) -> None:
    """Draw and write ``jobs`` in this process."""
    from learners.analysis import figures

    for name, args, kwargs, path in jobs:
        figures.save_figure(getattr(figures, name)(*args, **kwargs), path)


def grid_view(layout: Any) -> Any:
    """What :func:`learners.analysis.figures.draw_rollout` reads of a grid layout, in a form that pickles
    (a :class:`learners.model.grid.GridLayout` holds read-only mappings); another layout as it is."""
    if not all(hasattr(layout, key) for key in ("width", "height", "sites", "obstacles")):
        return layout
    return SimpleNamespace(width=layout.width, height=layout.height, sites=dict(layout.sites),
                           obstacles=dict(layout.obstacles))


def _a_cpu_is_free() -> bool:
    """Whether a second CPU is usable and idle now (on a busy machine the child's own start-up, about 0.4 CPU
    seconds, would cost more than it saves).

    Idle now: the runnable tasks of Linux's ``/proc/loadavg``, this process among them, number fewer
    than the CPUs in one of :data:`_SAMPLES` readings a millisecond apart. Elsewhere, the one-minute
    load average at most the CPUs less one. That average lags by a minute: a run started just after
    other work (one command after another) would read the work that has ended.
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    if cpus < 2:
        return False
    runnable = _runnable_now()
    if runnable is not None:
        for _ in range(_SAMPLES - 1):  # the fewest over a few milliseconds: a task that only passes by is not load
            if runnable < cpus:
                break
            time.sleep(0.001)
            runnable = min(runnable, _runnable_now() or runnable)
        return runnable < cpus
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # not on Unix: no load figure
        load = 0.0
    return load <= cpus - 1


#: Readings of the runnable tasks before a CPU counts as busy.
_SAMPLES = 5


def _runnable_now(path: str = "/proc/loadavg") -> int | None:
    """The tasks runnable at this moment, this process among them (the fourth field of Linux's
    ``/proc/loadavg``, ``running/total``), or None where there is no such file."""
    try:
        with open(path, encoding="ascii") as file:
            return int(file.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return None


class FigureProcess:
    """Where a run's figures are drawn: a child process (:meth:`start`), or this process (no child)."""

    def __init__(self, child: subprocess.Popen | None = None) -> None:
        self._child = child
        self._jobs: list[Figure] = []

    @classmethod
    def start(cls, argv: Sequence[str] | None = None) -> FigureProcess:
        """A child that imports matplotlib now, where that can save time (see the module); else no child.

        ``argv`` replaces the child's command line (tests start one that fails).

        Raises:
            OptionError: ``TLKIT_FIGURES`` is set to another value than auto, here or child.
        """
        where = os.environ.get(ENV, "auto")
        if where not in ("auto", "here", "child"):
            raise OptionError(f"{ENV}: expected auto, here or child, found {where!r}")
        if argv is None and where != "child":
            if where == "here" or "matplotlib" in sys.modules or not _a_cpu_is_free():
                return cls()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (str(_ROOT), os.environ.get("PYTHONPATH"))))}
        try:
            child = subprocess.Popen(list(argv or [sys.executable, "-P", "-m", __name__]), stdin=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        except OSError:
            return cls()
        return cls(child)

    @property
    def in_child(self) -> bool:
        """Whether the figures go to a child process."""
        return self._child is not None

    def draw(self, jobs: Sequence[Figure]) -> None:
        """Hand ``jobs`` to the child (drawn while the caller goes on; :meth:`wait` for them), or draw them now."""
        self._jobs = list(jobs)
        if self._child is None:
            draw_here(self._jobs)
            return
        try:
            assert self._child.stdin is not None
            self._child.stdin.write(pickle.dumps(self._jobs, protocol=pickle.HIGHEST_PROTOCOL))
            self._child.stdin.close()
        except (OSError, pickle.PicklingError, TypeError, AttributeError):  # the child died, or data it cannot take
            self._give_up()

    def wait(self) -> None:
        """Return once every figure handed to :meth:`draw` is written, by the child or else here."""
        if self._child is None:
            return
        assert self._child.stderr is not None
        self._child.stderr.read()  # drained, so a child that writes much cannot block on a full pipe
        if self._child.wait() != 0 or not all(path.is_file() for *_, path in self._jobs):
            self._give_up()
        self._child = None

    def close(self) -> None:
        """Stop the child if it still runs (the run was abandoned); nothing is drawn."""
        if self._child is not None:
            if self._child.poll() is None:
                self._child.kill()
            self._child.wait()
            for stream in (self._child.stdin, self._child.stderr):
                if stream is not None and not stream.closed:
                    stream.close()
            self._child = None

    def _give_up(self) -> None:
        self.close()
        draw_here(self._jobs)

    def __enter__(self) -> FigureProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _warm_up(done: Callable[[], bool] = lambda: False) -> None:
    """Import matplotlib and draw one small figure of each kind (fonts, text layout), thrown away: no file is
    written, so a child killed meanwhile leaves nothing behind. Once ``done()`` (the real figures' data has
    come), what is left of it is skipped: the real figures pay those first-figure costs themselves."""
    import numpy as np

    from learners.analysis import figures

    warm_ups = (lambda: figures.draw_learning_curves(np.zeros((3, 2, 1)), ["warm-up"], title="warm-up"),
                lambda: figures.draw_trajectory(2, 2, np.zeros((2, 1), dtype=np.int64), sites={"a": [1]},
                                                obstacles={"o": [3]}, agent_names=["A1"], title="warm-up"))
    for draw in warm_ups:
        if done():
            return
        draw().figure.savefig(io.BytesIO(), format="png")


def _child() -> int:
    """The child's side: import the drawing now, then draw what arrives on standard input."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is the parent's to act on
    # The data is read while the warm-up runs (the read waits without the GIL): it is larger than a pipe
    # holds, and the parent, blocked writing it until it is read, could not write the other files meanwhile.
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(sys.stdin.buffer.read()), daemon=True)
    reader.start()
    _warm_up(done=lambda: not reader.is_alive())  # the costs this process exists to take off the parent's path
    reader.join()
    data = received[0] if received else b""
    if not data:  # the parent went away, or drew the figures itself
        return 0
    draw_here(pickle.loads(data))
    return 0


if __name__ == "__main__":
    code = _child()
    import gc

    gc.freeze()  # the interpreter's exit then skips collecting matplotlib's objects: 0.4 s the parent would wait
    sys.exit(code)
