"""The output folder of a study: one run directory per cell under ``DIR/runs/<cell-id>/``.

A cell's directory is built aside (``runs/.<id>.*.partial``, :func:`tlkit.files.staged_directory`)
and renamed into place when every file is written, so ``runs/<id>/`` is either absent or complete; its ``cell.json``, written
last, records the settings and each file's size and SHA-256. A cell is *complete* when that
record matches the cell's settings and every file is there with its recorded size, and the
training was not interrupted. Leftovers of a stopped sweep (``.partial``/``.old`` folders) are removed
when the next one starts.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

from learners.runs.sweep.cells import Cell
from learners.runs.sweep.tasks import CellOutput
from tlkit import jsonfile
from tlkit.files import atomic_write, ensure_directory, staged_directory

__all__ = ["Store", "CELL_FILE"]

#: The record of a complete cell, inside its run directory.
CELL_FILE = "cell.json"


class Store:
    """The cells of one output folder."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self.runs = self.folder / "runs"

    def open(self) -> Store:
        """Create the folders (if needed) and remove what a stopped sweep left half-built."""
        ensure_directory(self.runs)
        self.clean()
        return self

    def path(self, cell: Cell) -> Path:
        return self.runs / cell.id

    def clean(self) -> list[Path]:
        """Remove the half-built folders a stopped sweep left; return them."""
        removed = []
        for entry in self.runs.iterdir():
            if entry.name.startswith(".") and entry.name.endswith((".partial", ".old")):
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
        return removed

    def complete(self, cell: Cell) -> bool:
        """Whether ``runs/<id>/`` holds this cell's results, whole."""
        folder = self.path(cell)
        try:
            record = json.loads((folder / CELL_FILE).read_text(encoding="utf-8"))
            if record.get("settings") != cell.settings:
                return False
            for name, meta in record["files"].items():
                if (folder / name).stat().st_size != meta["bytes"]:
                    return False
            summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return False
        return not summary.get("interrupted", False)

    def load(self, cell: Cell) -> tuple[dict[str, Any], dict[str, Any] | None]:
        """The summary and the verification report (None if not verified) of a complete cell."""
        folder = self.path(cell)
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        report = folder / "verify" / "report.json"
        return summary, (json.loads(report.read_text(encoding="utf-8")) if report.is_file() else None)

    def commit(self, cell: Cell, output: CellOutput) -> Path:
        """Write the cell's run directory aside, then rename it into place; return its path."""
        with staged_directory(self.path(cell), force=True) as stage:
            files = {}
            for name, data in output.files.items():
                where = stage / name
                where.parent.mkdir(parents=True, exist_ok=True)
                where.write_bytes(data)
                files[name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
            record = {"format": "tlkit-sweep-cell", "version": 1, "id": cell.id, "label": cell.label,
                      "worker": output.worker, "seconds": round(output.seconds, 3), "files": files,
                      "settings": cell.settings}
            atomic_write(stage / CELL_FILE, jsonfile.dumps(record, indent=1, sort_keys=True) + "\n")
        return self.path(cell)
