"""A translation answers: under the process's own limits, within its time, never a bare MemoryError."""

from __future__ import annotations

import resource
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import automata.translation
from automata import translate, worker
from automata.worker import run_isolated
from tlkit import AutomatonTooLargeError
from tlkit.cli import main

FOUR_GB_KB = 4 << 20  # ulimit -v counts KiB


def _under_ulimit(kib: int, code: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh Python whose hard and soft address-space limits are ``kib`` (``ulimit -v``)."""
    script = f"ulimit -v {kib}; exec {sys.executable} -c \"$0\""
    return subprocess.run(["bash", "-c", script, textwrap.dedent(code)], capture_output=True, text=True, timeout=120)


def test_an_isolated_translation_works_under_a_hard_address_space_limit():
    # the child used to ask for its own limit (what it holds + 4 GiB) as a hard limit over ulimit's: ValueError
    done = _under_ulimit(FOUR_GB_KB, """
        from automata import translate
        print(translate("p1 U (p2 U (p3 U p4))", isolate="always").n_states)
    """)
    assert (done.returncode, done.stdout.strip(), done.stderr) == (0, "5", "")


def test_compile_under_ulimit_writes_the_automaton(tmp_path):
    script = (f"ulimit -v {FOUR_GB_KB}; exec {sys.executable} -m tlkit compile 'p1 U (p2 U (p3 U p4))' "
              f"-o out --format json")
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and (tmp_path / "out" / "fsa.json").is_file()


def test_out_of_memory_under_ulimit_names_the_process_limit_not_memory_limit():
    done = _under_ulimit(3 << 20, """
        import numpy as np
        from automata.worker import run_isolated
        from tlkit import AutomatonTooLargeError
        def allocate():
            return int(np.ones(1 << 31).sum())
        try:
            run_isolated(allocate, (), memory_limit=64 << 30, time_limit=60, what="testing")
        except AutomatonTooLargeError as error:
            print(error)
    """)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "address-space limit" in done.stdout and "ulimit -v" in done.stdout
    assert "(memory_limit)" not in done.stdout  # raising --spot-memory would not help: the advice is not given


def test_the_child_only_ever_lowers_limits(monkeypatch):
    infinity = resource.RLIM_INFINITY
    for (soft, hard), wanted, expected in [
        ((infinity, infinity), 5 << 30, (5 << 30, infinity)),
        ((4 << 30, 4 << 30), 5 << 30, (4 << 30, 4 << 30)),  # ulimit -v: the hard limit is never raised
        ((2 << 30, 8 << 30), 5 << 30, (2 << 30, 8 << 30)),  # a soft limit the user chose is kept
        ((infinity, 8 << 30), 5 << 30, (5 << 30, 8 << 30)),
    ]:
        monkeypatch.setattr(resource, "getrlimit", lambda _, pair=(soft, hard): pair)
        assert worker._lowered_limit(wanted) == expected


def test_a_bug_in_the_child_comes_back_as_an_error_not_a_child_traceback(capfd):
    with pytest.raises(RuntimeError, match="while testing in a child process: ZeroDivisionError"):
        run_isolated(lambda: 1 // 0, (), memory_limit=1 << 30, time_limit=60, what="testing")
    assert "Traceback" not in capfd.readouterr().err


GROUPS = " & ".join(f"F a{i}" for i in range(1, 9))  # 8 groups: the product has 256 states


def test_the_product_is_refused_by_the_memory_limit_before_it_allocates():
    with pytest.raises(AutomatonTooLargeError, match=r"the product needs about .* over the memory limit of 64.0 KiB "
                                                     r"\(memory_limit\)"):
        translate(GROUPS, method="compositional", isolate="never", memory_limit=64 << 10)
    assert translate(GROUPS, method="compositional", isolate="never").n_states == 256


def test_a_product_over_max_states_is_refused_without_asking_spot_for_the_whole(monkeypatch):
    # the groups' product, minimized, is the formula's minimal DFA: the whole cannot be smaller
    def whole(*args, **kwargs):
        raise AssertionError("Spot was asked for the whole formula")

    monkeypatch.setattr(automata.translation, "_monolithic", whole)
    with pytest.raises(AutomatonTooLargeError, match=r"^the automaton has 256 states, over the limit of 255 "
                                                     r"\(max_states\)$"):
        translate(GROUPS, isolate="never", max_states=255)
    assert translate(GROUPS, isolate="never", max_states=256).n_states == 256
    with pytest.raises(AutomatonTooLargeError, match=r"^the automaton has 256 states, over the limit of 255 "):
        translate(GROUPS, isolate="always", max_states=255)  # the same refusal from a child process


def test_running_out_of_memory_in_process_is_a_tlkit_error(monkeypatch):
    def exhausted(*args, **kwargs):
        np.unique(np.zeros(3))
        raise MemoryError("Unable to allocate 643. MiB for an array with shape (84279296,) and data type int64")

    monkeypatch.setattr(automata.translation, "minimal_product", exhausted)
    with pytest.raises(AutomatonTooLargeError, match="ran out of memory translating"):
        translate(GROUPS, method="compositional", isolate="never")


def test_compile_reports_memory_exhaustion_in_one_line(monkeypatch, tmp_path, capsys):
    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(automata.translation, "minimal_product", exhausted)
    assert main(["compile", "F a & F b & F c", "-o", str(tmp_path / "o"), "--format", "json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ran out of memory" in err[0]
    assert not (tmp_path / "o").exists()


def test_the_time_limit_holds_for_the_product_too(monkeypatch):
    def slow(*args, **kwargs):
        time.sleep(30)

    monkeypatch.setattr(automata.translation, "minimal_product", slow)  # the forked child inherits it
    began = time.perf_counter()
    with pytest.raises(AutomatonTooLargeError, match=r"within 0.5 s \(time_limit\)"):
        translate("F a & F b & F c", method="compositional", isolate="always", time_limit=0.5)
    assert time.perf_counter() - began < 10


def test_an_isolated_translation_forks_once_and_not_per_group(monkeypatch):
    calls = []
    real = worker.run_isolated

    def counted(*args, **kwargs):
        calls.append(kwargs["what"])
        return real(*args, **kwargs)

    monkeypatch.setattr(automata.translation, "run_isolated", counted)
    whole = translate(GROUPS, isolate="always")
    assert len(calls) == 1 and whole == translate(GROUPS, isolate="never")
