"""Translation under limits: Spot in a child process, out of memory or time reported by name."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings

from automata import translate
from automata.worker import RISKY_SIZE, risky, run_isolated
from tests.strategies import formulas
from tlkit import AutomatonTooLargeError
from tlkit.cli import main

#: One sub-formula that no composition splits (an until whose left side is temporal) and that Spot
#: cannot translate in seconds (nested untils: SYNTCOMP's Uright pattern).
SLOW_FOR_SPOT = "(X b) U (" + " U (".join(f"p{i}" for i in range(1, 14)) + ")" * 13


def test_small_formulas_stay_in_process_and_large_ones_are_isolated():
    assert not risky('(F "a") & (F "b") & (F "c")', 3)
    assert not risky('(F "p2") & (!"p2" U "p1")', 2)
    assert risky('(F "a1") & (F "a2") & (F "a3") & (F "a4") & (F "a5") & (F "a6") & (F "a7")', 7)
    assert not risky('"F" & "G" & "U"', 3)  # quoted names are not operators
    assert RISKY_SIZE == 12


def _allocate() -> int:
    return int(np.ones(1 << 31).sum())  # 16 GiB: over any limit below


def test_running_out_of_memory_in_the_child_is_an_error_naming_the_limit():
    with pytest.raises(AutomatonTooLargeError, match=r"Spot ran out of memory testing \(limit 100 MB\) \(memory_limit\)"):
        run_isolated(_allocate, (), memory_limit=100 << 20, time_limit=60, what="testing")


def test_an_aborted_child_is_an_error_naming_the_limit_not_a_dead_caller():
    # what std::bad_alloc thrown through Spot's bindings does: abort() (exit -6)
    with pytest.raises(AutomatonTooLargeError, match=r"out of memory testing .*\[exit -6\]"):
        run_isolated(os.abort, (), memory_limit=100 << 20, time_limit=60, what="testing")


def test_out_of_time_in_spot_is_an_error_naming_the_limit():
    with pytest.raises(AutomatonTooLargeError, match=r"did not finish translating .* within 0.2 s \(time_limit\)"):
        translate(SLOW_FOR_SPOT, time_limit=0.2)


def test_errors_inside_the_child_come_back_as_themselves():
    with pytest.raises(AutomatonTooLargeError, match=r"over the limit of 3 \(max_states\)"):
        translate("F a & F b", isolate="always", max_states=3, method="monolithic")


def test_limits_are_checked():
    for bad in ({"isolate": "sometimes"}, {"memory_limit": 0}, {"time_limit": float("nan")}, {"time_limit": -1}):
        with pytest.raises(ValueError):
            translate("F a", **bad)


@settings(max_examples=8)
@given(formulas(max_leaves=5, with_predicates=True))
def test_an_isolated_translation_is_the_same_automaton(f):
    assert translate(f, isolate="always") == translate(f, isolate="never")


def test_compile_reports_spot_running_out_of_time_in_one_line(tmp_path, capsys):
    assert main(["compile", SLOW_FOR_SPOT, "-o", str(tmp_path / "o"), "--spot-time", "1", "--format", "json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "within 1 s" in err[0] and "raise the limit with --spot-time" in err[0]
