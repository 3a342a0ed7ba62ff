"""Atomic file output: a failure never leaves a half-written file behind."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tlkit.errors import OutputExistsError
from tlkit.interrupts import deferred_interrupt

__all__ = ["atomic_write", "ensure_directory", "staged_directory"]


def atomic_write(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Returns:
        The path written.

    Raises:
        OSError: the folder does not exist or is not writable (nothing is left behind).
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    temp: str | None = None
    try:
        # held back until the name is known, so that a Ctrl-C as the file appears cannot leave it behind
        with deferred_interrupt():
            fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
        os.replace(temp, target)
    except BaseException:
        if temp is not None:
            Path(temp).unlink(missing_ok=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)  # reading the umask means setting it; put it straight back
    os.umask(mask)
    return mask


def ensure_directory(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` (and parents) if needed and check it is a writable folder."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    if not os.access(folder, os.W_OK):
        raise PermissionError(13, "folder is not writable", str(folder))
    return folder


@contextmanager
def staged_directory(path: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Build an output folder aside and move it into place in one step when the block ends.

    The block writes into a hidden sibling folder; on success it is renamed to ``path``. On any
    exception, Ctrl-C included, the staged folder is removed and ``path`` is left as it was: a
    reader finds either the complete new folder or none (or the old one, untouched).

    Args:
        path: the folder to produce.
        force: replace an existing non-empty ``path`` as a whole (never merge into it).

    Raises:
        OutputExistsError: ``path`` exists, is not an empty folder, and ``force`` is false
            (checked before the block runs).
    """
    target = Path(path)
    occupied = target.exists() and (not target.is_dir() or any(target.iterdir()))
    if occupied and not force:
        what = "folder" if target.is_dir() else "file"
        raise OutputExistsError(f"{target} already exists (a non-empty {what}); choose another output or pass "
                                "--force to replace it whole")
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    stage: Path | None = None
    try:
        # held back until the name is known, so that a Ctrl-C as the folder appears cannot leave it behind
        with deferred_interrupt():
            stage = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.", suffix=".partial"))
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes it private; give it a plain mkdir's mode
        yield stage
        _replace(stage, target)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise


def _replace(stage: Path, target: Path) -> None:
    """Rename ``stage`` to ``target``, putting an existing ``target`` aside first and removing it after."""
    if not target.exists():
        os.rename(stage, target)
        return
    if target.is_dir() and not any(target.iterdir()):
        target.rmdir()
        os.rename(stage, target)
        return
    old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".old"))
    old.rmdir()
    os.rename(target, old)
    try:
        os.rename(stage, target)
    except BaseException:  # Ctrl-C (or a failure) between the two renames: put the old one back
        if not target.exists():
            os.rename(old, target)
        raise
    if old.is_dir():
        shutil.rmtree(old, ignore_errors=True)
    else:
        old.unlink(missing_ok=True)
