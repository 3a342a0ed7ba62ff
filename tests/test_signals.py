"""Ctrl-C and SIGTERM from outside, in real processes: a training whose one episode would run for hours,
numba's cold compilation, the program's start-up and a sweep's workers all give way at once.

Each test sends a real signal to a fresh ``tlkit`` process and checks its exit status, its one line
and that nothing is left behind. None measures latency (benchmarks/interrupts.py does, beside the
code before); they rely on what never ends without the handling instead: an episode of a horizon of
10^12 steps, a compilation whose cache files would exist had it finished.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

import learners

ROOT = Path(__file__).resolve().parents[1]
#: ``F (a & b & c)`` asks two agents to be at three sites at once: no episode ever ends before its horizon.
NEVER = "F (a & b & c)"


def _scenario(folder: Path, horizon: int, name: str = "never.toml", formula: str = NEVER) -> Path:
    paper = (Path(learners.__file__).parent / "scenarios" / "paper.toml").read_text()
    assert "\nhorizon = 50\n" in paper and '\nformula = "F a & F b & F c"\n' in paper
    text = paper.replace("\nhorizon = 50\n", f"\nhorizon = {horizon}\n")
    path = folder / name
    path.write_text(text.replace('\nformula = "F a & F b & F c"\n', f'\nformula = "{formula}"\n'))
    return path


def _start(folder: Path, *argv: str, env: dict | None = None, program: list[str] | None = None) -> subprocess.Popen:
    environment = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.Popen([*(program or [sys.executable, "-m", "tlkit"]), *argv], cwd=folder, env=environment,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)


def _sigint_default() -> None:
    """In the child: Ctrl-C's default, even if this test runs as a shell's background job (SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(condition, process: subprocess.Popen, seconds: float = 120) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert process.poll() is None, process.communicate()[1]
        assert time.monotonic() < deadline, "the condition never came"
        time.sleep(0.01)


def _training(folder: Path) -> bool:
    """Whether the staged run directory exists (training is under way or about to be)."""
    return bool(list(folder.glob(".run.*.partial")))


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_an_episode_that_would_run_for_hours(tmp_path, signum, status):
    # one seed, one episode of 10^12 steps (the time budget's limit): before, the kernel ran it to the end
    _scenario(tmp_path, 10**12)
    process = _start(tmp_path, "train", "never.toml", "--seeds", "1", "--episodes", "1", "-o", "run")
    _wait_for(lambda: _training(tmp_path), process)
    time.sleep(1.5)  # into the episode (or still compiling: either must give way)
    process.send_signal(signum)
    out, err = process.communicate(timeout=90)  # the episode alone would take hours
    assert process.returncode == status, err
    assert "Traceback" not in err
    assert "0 episodes (interrupted; 1 planned)" in out  # the episode under way is not recorded
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["episodes"] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["never.toml", "run"]  # no staging folder left
    assert all(line.startswith("tlkit train: warning: ") for line in err.strip().splitlines()), err


def test_ctrl_c_during_numba_s_cold_compilation_does_not_wait_for_it(tmp_path):
    # an empty numba cache: the training kernel compiles for seconds (minutes on a busy machine). The
    # process must end before the compilation does, which writes the kernel's cache index when it ends.
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    process = _start(tmp_path, "train", "paper", "--seeds", "1", "--episodes", "5", "-o", "run",
                     env={"NUMBA_CACHE_DIR": str(cache)})
    _wait_for(lambda: _training(tmp_path), process)
    time.sleep(0.3)
    assert not list(cache.rglob("*semi_chunk*.nbi"))  # still compiling when the signal goes
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err
    assert not list(cache.rglob("*semi_chunk*.nbi"))  # it ended before the compilation did
    assert "1 seeds x 0 episodes (interrupted; 5 planned)" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-cache", "run"]


def _importing_numpy(pid: int) -> bool:
    """Whether the process has loaded numpy's core library (it is inside ``import tlkit``'s imports, or past)."""
    try:
        return "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.parametrize("how", ["console script", "python -m tlkit"])
def test_ctrl_c_while_the_program_starts_is_one_line_and_130(tmp_path, how):
    program = [str(Path(sys.executable).parent / "tlkit")] if how == "console script" else None
    if program is not None and not Path(program[0]).exists():
        pytest.skip("the console script is not installed in this environment")
    process = _start(tmp_path, "train", "paper", "-o", "run", program=program)
    _wait_for(lambda: _importing_numpy(process.pid), process, seconds=60)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip() in ("tlkit: interrupted", "tlkit train: interrupted",
                           f"tlkit train: interrupted before {'run'} was complete; nothing was written"), err
    assert list(tmp_path.iterdir()) == []


def test_importing_tlkit_in_another_program_leaves_its_signals_alone():
    done = subprocess.run([sys.executable, "-c", "import signal, tlkit; "
                           "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler, "
                           "signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)"],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert done.stdout.split() == ["True", "True"], done.stderr


def _sweep(folder: Path, horizon: int, episodes: int) -> Path:
    _scenario(folder, horizon)
    path = folder / "long.toml"
    path.write_text(f'[sweep]\nscenarios = ["never.toml"]\nalgos = ["semi", "centralized"]\nseeds = 1\n'
                    f'episodes = {episodes}\n')
    return path


def _workers(parent: int) -> list[psutil.Process]:
    return [p for p in psutil.Process(parent).children(recursive=True) if "spawn_main" in " ".join(p.cmdline())]


def test_sigterm_to_a_local_sweep_ends_its_workers_and_leaves_no_partial_cell(tmp_path):
    from tests.test_sweep_local import assert_only_complete_cells

    path = _sweep(tmp_path, 100_000, 100_000)  # 10^10 steps per cell: hours
    process = _start(tmp_path, "sweep", str(path), "-o", "study", "--workers", "2")
    _wait_for(lambda: len(_workers(process.pid)) == 2, process)
    workers = _workers(process.pid)
    time.sleep(2)  # the workers are training
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=90)
    assert process.returncode == 143, err
    assert "Traceback" not in err and "tlkit sweep: terminated; run the same command to continue" in err
    gone, alive = psutil.wait_procs(workers, timeout=30)
    assert alive == []
    assert assert_only_complete_cells(tmp_path / "study") == []


def _frozen_at(marker: str, argv: list[str], cwd: Path = ROOT) -> tuple[int, str]:
    """Run ``argv`` with Python's import trace (``PYTHONVERBOSE``) on a stderr pipe kept all but full, SIGINT it
    once the line containing ``marker`` is read, and return (exit status, stderr without the trace).

    The pipe holds one page and the test fills it first but for 200 bytes, so the child can never be more than
    200 bytes of trace (a line or two) ahead of the reader: when the marker is read it is blocked writing the
    next line, at that point of its start, whatever the machine's load."""
    import fcntl

    read_end, write_end = os.pipe()
    capacity = fcntl.fcntl(write_end, fcntl.F_SETPIPE_SZ, 4096)
    os.write(write_end, b"x" * (capacity - 201) + b"\n")
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONVERBOSE": "1"}
    process = subprocess.Popen(argv, cwd=cwd, env=environment, stdout=subprocess.DEVNULL, stderr=write_end,
                               preexec_fn=_sigint_default)
    os.close(write_end)
    reader = open(read_end, "rb", buffering=0)  # one byte a read: nothing taken from the pipe ahead of the line
    lines: list[str] = []
    try:
        assert reader.readline().startswith(b"x")
        while True:
            line = reader.readline()
            assert line, f"{marker!r} never came: {lines[-5:]}"
            lines.append(line.decode(errors="replace").rstrip("\n"))
            if marker in lines[-1]:
                break
        process.send_signal(signal.SIGINT)
        rest = b"".join(iter(lambda: reader.read(65536), b"")).decode(errors="replace").splitlines()
    finally:
        reader.close()
    status = process.wait(timeout=60)
    return status, "\n".join(_untraced(line) for line in rest if _untraced(line))


def _untraced(line: str) -> str:
    """A stderr line without the import trace: a trace line (``# ...``, ``import '...' # ...``) is dropped, but for
    a line of the program's own that landed after its text and before its newline (the trace writes the two
    apart, and the signal's handler can run between them)."""
    if not line.startswith(("#", "import ")):
        return line
    tail = re.search(r"tlkit(?: \w+)?: \w.*$", line)
    return tail.group(0) if tail else ""


#: Moments of the program's start, each the first import trace line that contains it: the package's first
#: import (the handler's module), typing (its next, which came before the handler), the errors, argparse, the
#: command line module. Before them the interpreter's own start (site, the environment's .pth files) runs, which
#: no package can reach.
_EARLY = ["import 'tlkit._start'", "import 'typing'", "import 'tlkit.errors'", "import 'argparse'",
          "import 'tlkit.cli'"]


@pytest.mark.parametrize("marker", _EARLY)
def test_ctrl_c_at_each_early_moment_of_the_console_script_is_one_line_and_130(marker):
    script = Path(sys.executable).parent / "tlkit"
    if not script.exists():
        pytest.skip("the console script is not installed in this environment")
    status, err = _frozen_at(marker, [str(script), "compile", "F a", "-o", "/nonexistent/never-written.json"])
    assert status == 130, err
    assert err.strip() in ("tlkit: interrupted", "tlkit compile: interrupted"), err  # the last: once entry() runs


def test_ctrl_c_during_a_cold_compile_of_verify_s_kernels_ends_within_a_second(tmp_path):
    # verify --exact compiles its kernels one after another (each a second or more on an empty cache); the
    # signal goes as soon as the first is in the cache, while the next compiles. Before, the compilation ran on
    # the main thread and the Ctrl-C waited for it to end (its cache index then written).
    from tlkit.cli import main

    assert main(["train", "paper", "--algo", "semi", "--seeds", "1", "--episodes", "50", "-o", str(tmp_path / "run")]) == 0
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    process = _start(tmp_path, "verify", "run", "--exact", "--episodes", "100", env={"NUMBA_CACHE_DIR": str(cache)})
    _wait_for(lambda: bool(list(cache.rglob("*.nbi"))), process)
    first = {p.name for p in cache.rglob("*.nbi")}
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    took = time.monotonic() - sent
    assert process.returncode == 130, err
    assert err.strip() == "tlkit verify: interrupted", err
    assert {p.name for p in cache.rglob("*.nbi")} == first  # no compilation finished after the signal
    assert took < 1.0, took
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-cache", "run"]


#: A line of 2,000 states, each moving on with probability 1e-6: the values never settle within a horizon of
#: 3,000,000 steps, so verify's compiled iteration runs them all in one call (seconds). benchmarks/interrupts.py
#: times the same call.
LONG_CHAIN = r"""
import os, sys, time
import numpy as np, scipy.sparse as sp
from verify.reach import bounded_reachability
n, move = 2000, 1e-6
rows = np.repeat(np.arange(n), 2)[:-1]
cols = np.concatenate([np.stack([np.arange(n - 1), np.arange(1, n)], axis=1).ravel(), [n - 1]])
data = np.concatenate([np.tile([1 - move, move], n - 1), [1.0]])
chain = sp.csr_matrix((data, (rows, cols)), shape=(n, n))
target = np.zeros(n, dtype=bool)
target[-1] = True
bounded_reachability(chain, target, 10, engine="numba")  # compiled (or loaded) first
print("ready", flush=True)
"""

_DROPPED = r"""
import os, signal, sys
from tlkit.interrupts import caused_by_interrupt, signalled, watch_signals
signal.signal(signal.SIGINT, lambda number, frame: None)  # an extension that swallows the interrupt
signal.signal(signal.SIGUSR1, lambda number, frame: None)
print(caused_by_interrupt(ImportError("initialization failed")), signalled())  # nothing watched yet
watch_signals()
os.kill(os.getpid(), signal.SIGUSR1)  # other signals do not count
print(caused_by_interrupt(ImportError("initialization failed")), signalled())
if os.fork() == 0:  # a forked child's signals are its own, not noted for the parent
    signal.signal(signal.SIGTERM, lambda number, frame: os._exit(3))
    os.kill(os.getpid(), signal.SIGTERM)
    os._exit(0)
print(os.waitstatus_to_exitcode(os.wait()[1]), signalled())
os.kill(os.getpid(), signal.SIGINT)
print(caused_by_interrupt(ImportError('PyCapsule_Import could not import module "datetime"')), signalled())
"""


def test_an_error_after_a_dropped_interrupt_counts_as_the_interrupt():
    # numpy's first import turns a Ctrl-C in its C initialisation into "ImportError: PyCapsule_Import could not
    # import module "datetime"" with no trace of the interrupt (the start-up test above then saw a traceback, in
    # about half its runs): the command line notes signals at the C level (watch_signals) and counts such an error
    # as the interrupt
    done = subprocess.run([sys.executable, "-c", _DROPPED], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.stdout.split() == ["False", "False", "False", "False", "3", "False", "True", "True"], done.stderr


_LONG_ITERATION = LONG_CHAIN + r"""
try:
    bounded_reachability(chain, target, 3_000_000, engine="numba")
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    os._exit(130)
"""


def test_ctrl_c_during_a_long_compiled_iteration_of_verify_returns_within_a_second(tmp_path):
    # Before, the kernel ran on the main thread without the GIL: the signal was seen when it returned.
    process = _start(tmp_path, "-c", _LONG_ITERATION, program=[sys.executable])
    assert process.stdout.readline().strip() == "ready", process.communicate()[1]
    time.sleep(0.5)  # into the iteration
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    took = time.monotonic() - sent
    assert (process.returncode, out.strip()) == (130, "interrupted"), err
    assert took < 1.0, took
