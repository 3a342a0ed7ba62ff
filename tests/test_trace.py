"""Traces: validation of in-memory signals and the CSV / JSON / NPZ readers."""

from __future__ import annotations

import numpy as np
import pytest

from tlkit import TraceError, parse, robustness
from tlkit.trace import as_signals, load_trace

# ---------------------------------------------------------------------------------------
# as_signals


def test_one_trace_becomes_a_batch_of_one_and_remembers_it():
    data = as_signals({"a": [1, 2, 3], "b": np.array([0.5, 0.0, -1.0])}, ["a", "b"])
    assert data.shape == (1, 3) and not data.batched
    assert data.values["a"].dtype == np.float64
    np.testing.assert_array_equal(data.values["a"], [[1.0, 2.0, 3.0]])


def test_a_batch_keeps_its_axis():
    data = as_signals({"a": np.zeros((4, 7))}, ["a"])
    assert data.shape == (4, 7) and data.batched


def test_only_needed_signals_are_validated_and_kept():
    data = as_signals({"a": [1.0], "junk": "not numbers"}, ["a"])
    assert list(data.values) == ["a"]


def test_validated_signals_are_read_only_but_the_callers_arrays_are_not_frozen():
    one, batch = np.array([1.0, 2.0]), np.zeros((2, 3))
    data = as_signals({"a": one, "b": batch[:, :2]}, ["a"])
    with pytest.raises(ValueError):
        data.values["a"][0, 0] = 5.0
    data = as_signals({"b": batch}, ["b"])
    with pytest.raises(ValueError):
        data.values["b"][0, 0] = 5.0
    robustness(parse("a & F b"), {"a": one, "b": one})
    robustness(parse("b"), {"b": batch}, every_step=True)
    assert one.flags.writeable and batch.flags.writeable
    batch[0, 0] = 1.0  # still the caller's to change


def test_results_never_alias_the_input():
    x = np.array([[1.0, -2.0], [3.0, 4.0]])
    rho = robustness(parse("x"), {"x": x}, every_step=True)
    rho[0, 0] = 99.0
    assert x[0, 0] == 1.0


def test_missing_signal_is_named_and_the_available_ones_listed():
    with pytest.raises(TraceError, match=r"lacks signal 'goal' \(available: a, b\)"):
        as_signals({"b": [1.0], "a": [1.0]}, ["a", "goal"])
    with pytest.raises(TraceError, match=r"available: none"):
        as_signals({}, ["a"])


def test_signals_of_different_shapes_are_refused_naming_both():
    with pytest.raises(TraceError, match=r"same shape, found a \(3,\), b \(2,\)"):
        as_signals({"a": [1.0, 2.0, 3.0], "b": [1.0, 2.0]}, ["a", "b"])
    with pytest.raises(TraceError, match=r"a \(2, 3\), b \(3,\)"):
        as_signals({"a": np.zeros((2, 3)), "b": np.zeros(3)}, ["a", "b"])


@pytest.mark.parametrize(
    ("values", "where"),
    [
        ([1.0, float("nan"), 2.0], r"\(nan\) at step 1"),
        ([float("inf")], r"\(inf\) at step 0"),
        ([[0.0, 0.0], [0.0, -float("inf")]], r"\(-inf\) at step 1 of trace 1"),
    ],
)
def test_non_finite_values_are_refused_with_their_position(values, where):
    with pytest.raises(TraceError, match=r"signal 'a' has a non-finite value " + where):
        as_signals({"a": values}, ["a"])


def test_finite_values_whose_sum_overflows_are_accepted():
    data = as_signals({"a": [1.7e308, 1.7e308]}, ["a"])
    assert data.values["a"][0, 1] == 1.7e308


@pytest.mark.parametrize("values", [[], np.zeros((3, 0)), np.zeros((0, 4))])
def test_empty_signals_are_refused(values):
    with pytest.raises(TraceError, match="is empty: a trace needs at least one time step"):
        as_signals({"a": values}, ["a"])


@pytest.mark.parametrize("values", [5.0, np.zeros((2, 2, 2))])
def test_wrong_dimensions_are_refused(values):
    with pytest.raises(TraceError, match=r"must be 1-D \(T,\) or 2-D \(batch, T\), found shape"):
        as_signals({"a": values}, ["a"])


@pytest.mark.parametrize("values", [["x", "y"], [[1.0, 2.0], [3.0]], {"k": 1}, [10**400]])
def test_non_numeric_signals_are_refused(values):
    with pytest.raises(TraceError, match="signal 'a' is not numeric"):
        as_signals({"a": values}, ["a"])


def test_a_trace_must_be_a_mapping():
    with pytest.raises(TraceError, match="mapping from signal names to arrays, found list"):
        as_signals([1.0, 2.0], ["a"])  # type: ignore[arg-type]


def test_constant_formulas_take_their_length_from_any_signal():
    assert robustness(parse("X true"), {"z": [1.0, 2.0, 3.0]}, every_step=True).tolist() == [1e9, 1e9, -1e9]
    with pytest.raises(TraceError, match="no signals, so its length is unknown"):
        robustness(parse("true"), {})


# ---------------------------------------------------------------------------------------
# Files


def write(tmp_path, name: str, content: str | bytes):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def test_csv_header_names_the_columns(tmp_path):
    path = write(tmp_path, "run.csv", "x, y\n0, 0.5\n3,-1e-3\n\n")
    trace = load_trace(path)
    assert list(trace) == ["x", "y"]
    np.testing.assert_array_equal(trace["x"], [0.0, 3.0])
    np.testing.assert_array_equal(trace["y"], [0.5, -0.001])


def test_csv_with_a_byte_order_mark_reads_the_first_name_cleanly(tmp_path):
    path = write(tmp_path, "run.csv", "\ufeffa,b\n1,2\n".encode())
    assert list(load_trace(path)) == ["a", "b"]


def test_csv_quoted_header_with_spaces(tmp_path):
    path = write(tmp_path, "run.csv", '"robot 1",b\n1,2\n')
    trace = load_trace(path)
    assert robustness(parse('"robot 1" & b'), trace) == 1.0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", r"is empty: expected a header of signal names"),
        ("\n  \n", r"is empty"),
        ("a,b\n1,2\n3\n", r"line 3 has 1 values, expected 2"),
        ("a,b\n1,two\n", r"line 2: 'two' is not a number"),
        ("a,a\n1,2\n", r"header must name each column once"),
        ("a,\n1,2\n", r"header must name each column once"),
    ],
)
def test_csv_errors(tmp_path, content, message):
    with pytest.raises(TraceError, match=message):
        load_trace(write(tmp_path, "run.csv", content))


def test_csv_field_over_the_csv_module_limit_is_a_trace_error(tmp_path):
    path = write(tmp_path, "run.csv", 'a\n"' + "1" * 200_000 + '"\n')
    with pytest.raises(TraceError, match="not a readable CSV file"):
        load_trace(path)


def test_csv_header_only_loads_but_is_an_empty_trace(tmp_path):
    trace = load_trace(write(tmp_path, "run.csv", "a,b\n"))
    with pytest.raises(TraceError, match="signal 'a' is empty"):
        robustness(parse("a"), trace)


def test_json_one_trace_and_a_batch(tmp_path):
    one = load_trace(write(tmp_path, "one.json", '{"x": [0, 3], "y": [0.5, 0]}'))
    np.testing.assert_array_equal(one["x"], [0.0, 3.0])
    batch = load_trace(write(tmp_path, "batch.json", '{"x": [[0, 3], [1, 1]]}'))
    assert batch["x"].shape == (2, 2)
    assert robustness(parse("F(x >= 2)"), batch).tolist() == [1.0, -1.0]


def test_json_with_a_byte_order_mark(tmp_path):
    path = write(tmp_path, "run.json", '\ufeff{"a": [1]}'.encode())
    assert load_trace(path)["a"].tolist() == [1.0]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"a": [1, 2]', r"'.*run\.json': not JSON: Expecting ',' delimiter at line 1 column 13"),
        ("[1, 2]", r'must hold a JSON object \{"signal": \[values\], \.\.\.\}, found list'),
        ('{"a": [1, "x"]}', r"signal 'a' in .* has a string \(.x.\) at step 1, expected a number"),
        ('{"a": [1, "2"]}', r"has a string \(.2.\) at step 1"),  # numpy would read "2" as 2.0
        ('{"a": [0, true]}', r"has a boolean \(true\) at step 1"),
        ('{"a": [null]}', r"has null \(null\) at step 0"),
        ('{"a": [[1, 2], [3, false]]}', r"has a boolean \(false\) at step 1 of trace 1"),
        ('{"a": [1, {"k": 2}]}', r"has an object \(\{.k.: 2\}\) at step 1"),
        ('{"a": "123"}', r"signal 'a' in .* must be a list of numbers \(or of equal-length lists\), found a string"),
        ('{"a": 3}', r"must be a list of numbers .*, found a single number"),
        ('{"a": {"b": [1]}}', r"must be a list of numbers .*, found an object"),
        ('{"a": [1], "b": [2], "a": [3]}', r'not strict JSON: the key "a" is given twice in one object'),
        ('{"a": [1], "b": {"c": [1], "c": [2]}}', r'not strict JSON: the key "c" is given twice in one object'),
        ('{"a": [[1, 2], [3]]}', r"signal 'a' in .* is not a list of numbers \(or of equal-length lists\)"),
        ('{"a": [1' + "0" * 400 + "]}", r"signal 'a' in .* is not a list of numbers"),
        ("[" * 100_000 + "]" * 100_000, r"not JSON that can be read: lists or objects nested 100,000 levels deep"),
        ('{"a": [1, {"k": NaN}]}', r"has an object \(\{.k.: null\}\) at step 1"),  # the NaN once failed the message
    ],
)
def test_json_errors(tmp_path, content, message):
    with pytest.raises(TraceError, match=message):
        load_trace(write(tmp_path, "run.json", content))


def test_npz_one_array_per_signal(tmp_path):
    path = tmp_path / "run.npz"
    np.savez(path, a=np.array([1.0, -1.0]), b=np.arange(6).reshape(2, 3))
    trace = load_trace(path)
    assert sorted(trace) == ["a", "b"] and trace["b"].shape == (2, 3)
    assert robustness(parse("a"), trace) == 1.0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", r"not a readable NPZ file"),
        (b"PK\x03\x04 not really a zip", r"not a readable NPZ file"),
        (b"plain text", r"not a readable NPZ file"),
    ],
)
def test_npz_errors(tmp_path, content, message):
    with pytest.raises(TraceError, match=message):
        load_trace(write(tmp_path, "run.npz", content))


@pytest.mark.parametrize(
    ("content", "found"),
    [(b"", "found an empty file"), (b"a,b\n1,2\n", "found a file starting with b'a,b\\n1,'")],
)
def test_a_file_that_is_no_npz_is_named_plainly_without_pickle_advice(tmp_path, content, found):
    # np.load takes such a file for pickled data and suggests allow_pickle, which is wrong and unsafe.
    with pytest.raises(TraceError) as caught:
        load_trace(write(tmp_path, "run.npz", content))
    assert "expected a zip archive written by np.savez" in str(caught.value)
    assert found in str(caught.value)
    assert "pickle" not in str(caught.value)


@pytest.mark.parametrize(
    ("array", "message"),
    [
        (np.array([1.0 + 2.0j]), r"signal 'a' in .* holds complex \(complex128\) values, not real numbers"),
        (np.array(["1", "2"]), r"holds string \(<U1\) values"),
        (np.array([b"1"]), r"holds bytes \(\|S1\) values"),
        (np.zeros(2, dtype=[("x", float)]), r"holds structured"),
        (np.array(["2020-01-01"], dtype="datetime64[D]"), r"holds datetime"),
    ],
)
def test_npz_arrays_that_are_not_real_numbers_are_refused(tmp_path, array, message):
    path = tmp_path / "run.npz"
    np.savez(path, a=array)
    with pytest.raises(TraceError, match=message):
        load_trace(path)


def test_npz_booleans_and_integers_are_numbers(tmp_path):
    path = tmp_path / "run.npz"
    np.savez(path, a=np.array([False, True]), b=np.array([1, -2], dtype=np.int8))
    trace = load_trace(path)
    assert robustness(parse("F a & b"), trace) == 1.0


@pytest.mark.parametrize(
    ("values", "kind"),
    [(np.array([1j]), "complex"), (["1", "2"], "string"), ([1, None], "object"), (np.array([b"x"]), "bytes")],
)
def test_in_memory_signals_that_are_not_real_numbers_are_refused_before_any_cast(values, kind):
    with pytest.raises(TraceError, match=f"signal 'a' is not numeric: found {kind}"):
        as_signals({"a": values}, ["a"])


def test_npz_holding_a_bare_array_or_objects(tmp_path):
    bare = tmp_path / "bare.npz"
    with open(bare, "wb") as handle:
        np.save(handle, np.arange(3.0))
    with pytest.raises(TraceError, match="holds a single array, not an NPZ archive"):
        load_trace(bare)
    objects = tmp_path / "objects.npz"
    np.savez(objects, a=np.array([{"x": 1}], dtype=object))
    with pytest.raises(TraceError, match="signal 'a' in .* cannot be read as numbers: Object arrays cannot be loaded"):
        load_trace(objects)


def test_unknown_suffix_and_unreadable_files(tmp_path):
    with pytest.raises(TraceError, match=r"must end in \.csv, \.json or \.npz, found '\.txt'"):
        load_trace(write(tmp_path, "run.txt", "a\n1\n"))
    with pytest.raises(TraceError, match="found 'no suffix'"):
        load_trace(write(tmp_path, "run", "a\n1\n"))
    with pytest.raises(TraceError, match="is not a UTF-8 text file: byte 0"):
        load_trace(write(tmp_path, "latin.csv", b"\xff\xfea\n1\n"))
    with pytest.raises(FileNotFoundError):
        load_trace(tmp_path / "missing.csv")
    for name in ("folder.csv", "folder.npz"):  # folders named like traces
        folder = tmp_path / name
        folder.mkdir()
        with pytest.raises(IsADirectoryError):
            load_trace(folder)
