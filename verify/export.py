"""The product chain in the files model checkers read: PRISM explicit and Storm's DRN.

``export_prism(chain, folder)`` writes ``product.tra`` (transitions), ``product.lab``
(labels ``init`` and ``accept``), ``product.sta`` (each state's joint cell and automaton
state) and ``product.props`` (the bounded-reachability query); ``export_drn`` writes one
DRN file. Probabilities are printed with ``%.17g``, which round-trips every float64
exactly (numpy 2's ``repr`` of a scalar, ``np.float64(0.1)``, is not a number to Storm).
Both are read back by :func:`read_prism` and :func:`read_drn`; the model checkers read
them as::

    prism -importtrans product.tra -importlabels product.lab -importstates product.sta -dtmc \
          -pf 'P=? [ F<=H "accept" ]'
    storm --explicit-drn product.drn --prop 'P=? [ F<=H "accept" ]'

(Storm's own ``--explicit`` input is the MRMC dialect, with a ``dtmc`` line and a
``#DECLARATION`` block; it does not read PRISM's ``.tra``/``.lab``, hence the DRN file.)
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from tlkit.errors import TlkitError
from tlkit.files import atomic_write, ensure_directory
from verify.chain import ProductChain

__all__ = ["ExplicitChain", "export_drn", "export_prism", "read_drn", "read_prism"]

_LABELS = ("init", "accept")


@dataclass(frozen=True, slots=True)
class ExplicitChain:
    """A chain read back from a file.

    Attributes:
        matrix: ``(S, S)`` CSR.
        labels: label name -> sorted state indices.
    """

    matrix: sp.csr_matrix
    labels: dict[str, np.ndarray]


def _rows(chain: ProductChain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    coo = chain.matrix.tocoo()
    order = np.lexsort((coo.col, coo.row))
    return coo.row[order].astype(np.int64), coo.col[order].astype(np.int64), coo.data[order]


def _lines(fmt: str, *columns: np.ndarray) -> str:
    buffer = io.StringIO()
    if columns[0].size:
        np.savetxt(buffer, np.column_stack(columns).astype(object), fmt=fmt)
    return buffer.getvalue()


def _label_sets(chain: ProductChain) -> dict[str, np.ndarray]:
    return {"init": np.array([chain.initial]), "accept": np.flatnonzero(chain.accepting)}


def export_prism(chain: ProductChain, folder: str | Path, horizon: int, *, variables: tuple[str, ...] = ()) -> list[Path]:
    """Write ``product.tra``, ``.lab``, ``.sta`` and ``.props`` into ``folder``.

    Args:
        chain: the induced chain.
        folder: created if missing.
        horizon: the step bound written into ``product.props``.
        variables: names of the ``.sta`` columns (default ``a0, a1, ..., q``).

    Returns:
        The paths written.
    """
    folder = ensure_directory(folder)
    rows, cols, vals = _rows(chain)
    tra = f"{chain.n_states} {vals.size}\n" + _lines("%d %d %.17g", rows, cols, vals)
    sets = _label_sets(chain)
    states = np.unique(np.concatenate(list(sets.values())))
    lab_lines = [" ".join(f'{i}="{name}"' for i, name in enumerate(_LABELS))]
    for s in states:
        ids = [str(i) for i, name in enumerate(_LABELS) if s in sets[name]]
        lab_lines.append(f"{s}: {' '.join(ids)}")
    names = variables or tuple(f"a{i}" for i in range(chain.cells.shape[1])) + ("q",)
    values = np.column_stack([np.arange(chain.n_states), chain.cells, chain.automaton])
    sta = "(" + ",".join(names) + ")\n" + _lines("%d:(" + ",".join(["%d"] * (values.shape[1] - 1)) + ")", *values.T)
    props = f'P=? [ F<={int(horizon)} "accept" ]\n'
    out = []
    for suffix, text in ((".tra", tra), (".lab", "\n".join(lab_lines) + "\n"), (".sta", sta), (".props", props)):
        out.append(atomic_write(folder / f"product{suffix}", text))
    return out


def export_drn(chain: ProductChain, path: str | Path, *, comment: str = "") -> Path:
    """Write the chain as a Storm DRN file (``@type: DTMC``) with labels ``init``/``accept``."""
    rows, cols, vals = _rows(chain)
    sets = _label_sets(chain)
    starts = np.searchsorted(rows, np.arange(chain.n_states + 1))
    entries = _lines("\t\t%d : %.17g", cols, vals).splitlines(keepends=True)
    header = [f"// {line}" for line in comment.splitlines()] + [
        "@type: DTMC", "@parameters", "", "@reward_models", "",
        "@nr_states", str(chain.n_states), "@nr_choices", str(chain.n_states), "@model",
    ]
    parts = ["\n".join(header) + "\n"]
    for s in range(chain.n_states):  # one block per state, as the format wants
        labels = "".join(f" {name}" for name in _LABELS if s in sets[name])
        parts.append(f"state {s}{labels}\n\taction 0\n")
        parts.append("".join(entries[starts[s]:starts[s + 1]]))
    return atomic_write(path, "".join(parts))


def _fail(path: Path, what: str) -> TlkitError:
    return TlkitError(f"{str(path)!r} is not a valid {what}")


def read_prism(folder: str | Path) -> ExplicitChain:
    """Read ``product.tra`` and ``product.lab`` from ``folder``."""
    folder = Path(folder)
    tra = (folder / "product.tra").read_text().split("\n", 1)
    try:
        size, count = (int(v) for v in tra[0].split())
        data = np.loadtxt(io.StringIO(tra[1]), ndmin=2) if count else np.zeros((0, 3))
    except ValueError as error:
        raise _fail(folder / "product.tra", "PRISM transition file") from error
    if data.shape[0] != count:
        raise _fail(folder / "product.tra", "PRISM transition file (count mismatch)")
    matrix = sp.csr_matrix((data[:, 2], (data[:, 0].astype(int), data[:, 1].astype(int))), shape=(size, size))
    lab = (folder / "product.lab").read_text().splitlines()
    names = dict(re.findall(r'(\d+)="([^"]+)"', lab[0]))
    members: dict[str, list[int]] = {name: [] for name in names.values()}
    for line in lab[1:]:
        state, ids = line.split(":")
        for i in ids.split():
            members[names[i]].append(int(state))
    return ExplicitChain(matrix, {k: np.array(sorted(v), dtype=np.int64) for k, v in members.items()})


def read_drn(path: str | Path) -> ExplicitChain:
    """Read a DTMC DRN file as written by :func:`export_drn`."""
    path = Path(path)
    lines = [line for line in path.read_text().splitlines() if not line.startswith("//")]
    try:
        size = int(lines[lines.index("@nr_states") + 1])
        body = lines[lines.index("@model") + 1:]
    except (ValueError, IndexError) as error:
        raise _fail(path, "DRN file") from error
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    labels: dict[str, list[int]] = {name: [] for name in _LABELS}
    state = -1
    for line in body:
        words = line.split()
        if words and words[0] == "state":
            state = int(words[1])
            for name in words[2:]:
                labels.setdefault(name, []).append(state)
        elif ":" in line:
            target, prob = line.split(":")
            rows.append(state)
            cols.append(int(target))
            vals.append(float(prob))
    matrix = sp.csr_matrix((vals, (rows, cols)), shape=(size, size))
    return ExplicitChain(matrix, {k: np.array(sorted(v), dtype=np.int64) for k, v in labels.items()})
