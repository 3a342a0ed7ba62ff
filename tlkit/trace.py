"""Traces: named signals over time, validated, and read from CSV, JSON or NPZ files.

A trace maps each signal (or proposition) name to a 1-D array ``(T,)`` — one trace — or a
2-D array ``(batch, T)`` — a batch of traces of equal length. Every signal must have the
same shape, at least one time step, and finite values.
"""

from __future__ import annotations

import csv
import io
import math
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from types import MappingProxyType

import numpy as np

from tlkit import jsonfile
from tlkit.errors import JSONError, LabellingError, TraceError

__all__ = ["Signals", "as_signals", "load_trace", "signal_number", "short_repr"]


@dataclass(frozen=True, slots=True)
class Signals:
    """Validated signals, each a read-only float64 array of shape ``(batch, T)``.

    Attributes:
        values: name -> array ``(batch, T)``.
        shape: ``(batch, T)``, also known when no signal is needed (a constant formula).
        batched: whether the input was 2-D (results then keep the batch axis).
    """

    values: Mapping[str, np.ndarray]
    shape: tuple[int, int]
    batched: bool


#: numpy dtype kinds that are numbers a signal may hold: bool, signed and unsigned int, float.
_NUMERIC_KINDS = "biuf"


def _as_array(name: str, raw: object) -> np.ndarray:
    try:
        array = np.asarray(raw)
    except (TypeError, ValueError, OverflowError) as error:
        raise TraceError(f"signal {name!r} is not numeric: {error}") from error
    if array.dtype.kind not in _NUMERIC_KINDS:  # checked before the cast, which would warn or parse text
        raise TraceError(f"signal {name!r} is not numeric: found {_kind_name(array.dtype)} values")
    array = array.astype(np.float64, copy=False)
    if array.ndim not in (1, 2):
        raise TraceError(f"signal {name!r} must be 1-D (T,) or 2-D (batch, T), found shape {array.shape}")
    if array.shape[-1] == 0 or array.size == 0:
        raise TraceError(f"signal {name!r} is empty: a trace needs at least one time step")
    # A finite sum proves every value finite in one allocation-free pass; only a NaN, an
    # infinity or an overflowing sum needs the element-wise look.
    with np.errstate(over="ignore", invalid="ignore"):
        total = array.sum()
    if not np.isfinite(total) and not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        where = f"step {bad[-1]}" + (f" of trace {bad[0]}" if array.ndim == 2 else "")
        raise TraceError(f"signal {name!r} has a non-finite value ({array[tuple(bad)]}) at {where}")
    return array


def _kind_name(dtype: np.dtype) -> str:
    names = {"c": "complex", "U": "string", "S": "bytes", "O": "object", "V": "structured", "M": "datetime",
             "m": "timedelta"}
    return f"{names.get(dtype.kind, 'non-numeric')} ({dtype})"


def as_signals(trace: Mapping[str, object], needed: Iterable[str]) -> Signals:
    """Validate ``trace`` for the signal names in ``needed``.

    Raises:
        TraceError: a needed signal is missing (the available ones are listed), signals
            differ in shape, a value is not finite, or the trace is empty.
    """
    if not isinstance(trace, Mapping):
        raise TraceError(f"a trace is a mapping from signal names to arrays, found {type(trace).__name__}")
    needed = list(dict.fromkeys(needed))
    missing = [name for name in needed if name not in trace]
    if missing:
        available = ", ".join(sorted(map(str, trace))) or "none"
        raise TraceError(f"the trace lacks signal {missing[0]!r} (available: {available})")
    arrays = {name: _as_array(name, trace[name]) for name in needed}
    if not arrays:  # a formula of constants only: any signal gives the length
        if not trace:
            raise TraceError("the trace has no signals, so its length is unknown")
        first = next(iter(trace))
        arrays = {first: _as_array(first, trace[first])}
    shapes = {name: a.shape for name, a in arrays.items()}
    if len(set(shapes.values())) > 1:
        listed = ", ".join(f"{name} {shape}" for name, shape in shapes.items())
        raise TraceError(f"signals must all have the same shape, found {listed}")
    batched = next(iter(arrays.values())).ndim == 2
    values = {}
    for name, array in arrays.items():
        # A read-only view: the caller's own array stays writable.
        view = np.ascontiguousarray(array if batched else array[None, :]).view()
        view.setflags(write=False)
        values[name] = view
    shape = next(iter(values.values())).shape
    return Signals(MappingProxyType({n: values[n] for n in needed}), (shape[0], shape[1]), batched)


def load_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trace file: CSV (header = signal names), JSON (``{"name": [values]}``,
    nested lists for a batch) or NPZ (one array per signal).

    Raises:
        TraceError: the file cannot be parsed or its suffix is unknown.
        OSError: the file cannot be read.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _load_npz(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (spreadsheet exports) is not data
    except UnicodeDecodeError as error:
        raise TraceError(f"{str(path)!r} is not a UTF-8 text file: byte {error.start} cannot be decoded") from error
    if suffix == ".json":
        return _load_json(path, text)
    if suffix == ".csv":
        return _load_csv(path, text)
    raise TraceError(f"trace file {str(path)!r} must end in .csv, .json or .npz, found {suffix or 'no suffix'!r}")


_ZIP_MAGIC = b"PK\x03\x04"
_NPY_MAGIC = b"\x93NUMPY"


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    # Opened here, not by np.load, so that the file is closed on every path (np.load leaks
    # its handle when the archive is damaged).
    with open(path, "rb") as handle:
        # np.load takes whatever is neither a zip archive nor an .npy file for pickled data and
        # says so, which would send the user to allow_pickle: look at the magic bytes first.
        magic = handle.read(len(_NPY_MAGIC))
        if not magic.startswith(_ZIP_MAGIC) and magic != _NPY_MAGIC:
            raise TraceError(f"{str(path)!r} is not a readable NPZ file: expected a zip archive written by np.savez, "
                             f"found {'an empty file' if not magic else f'a file starting with {magic!r}'}")
        handle.seek(0)
        try:
            loaded = np.load(handle, allow_pickle=False)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
            raise TraceError(f"{str(path)!r} is not a readable NPZ file: {error or type(error).__name__}") from error
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy saved under an .npz name
            raise TraceError(f"{str(path)!r} holds a single array, not an NPZ archive of named signals (np.savez)")
        with loaded as data:
            return {name: _npz_member(path, data, name) for name in data.files}


def _npz_member(path: Path, data: np.lib.npyio.NpzFile, name: str) -> np.ndarray:
    try:
        array = np.asarray(data[name])
    except ValueError as error:  # object arrays among them: allow_pickle=False refuses those
        raise TraceError(f"signal {name!r} in {str(path)!r} cannot be read as numbers: {error}") from error
    except (OSError, EOFError, zipfile.BadZipFile) as error:
        raise TraceError(f"{str(path)!r} is not a readable NPZ file: {error or type(error).__name__}") from error
    if array.dtype.kind not in _NUMERIC_KINDS:
        raise TraceError(f"signal {name!r} in {str(path)!r} holds {_kind_name(array.dtype)} values, not real numbers")
    return array


def _load_json(path: Path, text: str) -> dict[str, np.ndarray]:
    try:
        data = jsonfile.loads(text, finite=False)  # a NaN or inf is refused below, with its signal and step
    except JSONError as error:
        raise TraceError(f"{str(path)!r}: {error}") from None
    if not isinstance(data, dict):
        raise TraceError(f'{str(path)!r} must hold a JSON object {{"signal": [values], ...}}, found {type(data).__name__}')
    out = {}
    for name, values in data.items():
        _check_json_numbers(path, name, values)
        try:
            out[name] = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as error:
            raise TraceError(f"signal {name!r} in {str(path)!r} is not a list of numbers (or of equal-length lists)") from error
    return out


_JSON_NAMES = {str: "a string", bool: "a boolean", type(None): "null", dict: "an object"}


def _check_json_numbers(path: Path, name: str, values: object) -> None:
    """Refuse strings, booleans, null and objects where numbers belong (numpy would convert
    ``"3"`` and ``true`` silently), naming the first one's position."""
    if not isinstance(values, list):
        what = _JSON_NAMES.get(type(values), "a single number")
        raise TraceError(f"signal {name!r} in {str(path)!r} must be a list of numbers (or of equal-length lists), "
                         f"found {what}")
    rows = values if values and all(isinstance(v, list) for v in values) else None
    for row_index, row in enumerate(rows if rows is not None else [values]):
        for step, value in enumerate(row):
            if type(value) is not float and type(value) is not int and not isinstance(value, list):
                what = _JSON_NAMES.get(type(value), type(value).__name__)
                where = f"step {step}" + (f" of trace {row_index}" if rows is not None else "")
                raise TraceError(f"signal {name!r} in {str(path)!r} has {what} ({jsonfile.dumps(value)[:40]}) at {where}, "
                                 "expected a number")


def _load_csv(path: Path, text: str) -> dict[str, np.ndarray]:
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as error:
        raise TraceError(f"{str(path)!r} is not a readable CSV file: {error}") from error
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise TraceError(f"{str(path)!r} is empty: expected a header of signal names and rows of numbers")
    header = [cell.strip() for cell in rows[0]]
    if len(set(header)) != len(header) or not all(header):
        raise TraceError(f"{str(path)!r} header must name each column once, found {header}")
    columns: list[list[float]] = [[] for _ in header]
    for line_number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TraceError(f"{str(path)!r} line {line_number} has {len(row)} values, expected {len(header)}")
        for column, cell in zip(columns, row, strict=True):
            try:
                column.append(float(cell))
            except ValueError as error:
                raise TraceError(f"{str(path)!r} line {line_number}: {cell.strip()!r} is not a number") from error
    return {name: np.asarray(column) for name, column in zip(header, columns, strict=True)}


def signal_number(who: str, name: str, value: object) -> float:
    """One signal of a labelling output as a finite float.

    Raises:
        LabellingError: a bool, something that is not one real number, or a value that is not finite.
    """
    if isinstance(value, bool | np.bool_):
        raise LabellingError(f"{who} gave signal {name!r} as a bool ({value}); give a number, "
                             "e.g. 1.0 where it holds and -1.0 where not")
    if not isinstance(value, Real | np.floating | np.integer) or np.ndim(value) != 0:  # type: ignore[arg-type]  # np.ndim takes any number
        raise LabellingError(f"{who} gave signal {name!r} as {type(value).__name__} {short_repr(value)}; "
                             "expected a real number")
    number = float(value)
    if not math.isfinite(number):
        raise LabellingError(f"{who} gave signal {name!r} as {number}; expected a finite number")
    return number


def short_repr(value: object) -> str:
    """``repr(value)``, cut to 40 characters for a message."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
