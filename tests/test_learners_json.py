"""The JSON that learners and automata write is JSON: no NaN or Infinity, read by a strict parser."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

import automata
import learners
import learners.runs.rundir
from learners import load_scenario
from tlkit.jsonfile import dumps, jsonable


def _strict(text: str):
    def refuse(constant: str):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("json") / "run"
    learners.train_run(load_scenario("paper"), "semi", out, seeds=[0, 1], episodes=30)
    return out


@pytest.mark.parametrize("name", ["summary.json", "scenario.json", "policy.json", "fsa.json"])
def test_every_json_file_of_a_run_is_strict_json(run, name):
    document = _strict((run / name).read_text(encoding="utf-8"))
    assert isinstance(document, dict) and document


def test_an_fsa_file_is_strict_json(tmp_path):
    path = automata.save(automata.translate("F a & (!a U b) & G (c -> X !c)"), tmp_path / "spec.json")
    document = _strict(path.read_text(encoding="utf-8"))
    assert document["format"] == "tlkit-fsa" and automata.load(path) == automata.load(path)


def test_a_non_finite_summary_value_is_written_as_null(tmp_path, monkeypatch):
    real = learners.runs.rundir.summarize

    def with_overflow(*args, **kwargs):  # values as a saturated robustness or an empty median would give
        return {**real(*args, **kwargs), "robustness": math.inf, "median": math.nan, "low": -math.inf}

    monkeypatch.setattr(learners.runs.rundir, "summarize", with_overflow)
    out = tmp_path / "run"
    summary = learners.train_run(load_scenario("paper"), "semi", out, seeds=[0], episodes=5)
    written = _strict((out / "summary.json").read_text(encoding="utf-8"))
    assert written["robustness"] is None and written["median"] is None and written["low"] is None
    assert math.isinf(summary["robustness"])  # the returned summary keeps the number


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=4),
    max_leaves=20,
)


def _same(value, written) -> bool:
    if isinstance(value, float):
        return written is None if not math.isfinite(value) else written == value
    if isinstance(value, list):
        return len(value) == len(written) and all(_same(a, b) for a, b in zip(value, written, strict=True))
    if isinstance(value, dict):
        return value.keys() == written.keys() and all(_same(value[k], written[k]) for k in value)
    return value == written and type(value) is type(written)


@given(JSONISH)
def test_dumps_is_strict_and_keeps_every_finite_value(value):
    written = _strict(dumps(value))
    assert _same(value, written)
    assert jsonable(value) == written


def test_numpy_values_tuples_and_keys_become_json():
    import numpy as np

    value = {1: np.float64("inf"), "a": (np.int64(3), np.bool_(True)), "b": np.array([0.5, np.nan])}
    assert dumps(value, sort_keys=True) == '{"1": null, "a": [3, true], "b": [0.5, null]}'



def test_loads_with_finite_false_reads_non_finite_numbers_and_keeps_the_other_rules():
    from tlkit.errors import JSONError
    from tlkit.jsonfile import loads

    nan, inf, big = loads("[NaN, Infinity, 1e400]", finite=False)
    assert math.isnan(nan) and inf == big == math.inf
    for text, message in [("[NaN]", "NaN is not a number in JSON"), ("[1e400]", "the number 1e400 is out of a float's range")]:
        with pytest.raises(JSONError, match=message):
            loads(text)  # the default refuses them
    with pytest.raises(JSONError, match='the key "a" is given twice in one object'):
        loads('{"a": NaN, "a": 1}', finite=False)
    with pytest.raises(JSONError, match="nested 100,000 levels deep"):
        loads("[" * 100_000 + "]" * 100_000, finite=False)
