"""Atomic file output: a failure never leaves a half-written file behind.

Work is staged under a hidden name beside the output (``.NAME.XXXX.tmp``, ``.NAME.XXXX.partial``)
and renamed into place in one step. The hidden name is this module's business: an error names
the user's path, never the staged one. A staged folder goes onto a name that does not exist
(or is an empty folder) in one atomic ``rename``, so of two processes writing the same output
at once, the second fails instead of silently replacing the first's.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tlkit.errors import OutputExistsError
from tlkit.interrupts import deferred_interrupt

__all__ = ["atomic_write", "write_npz", "ensure_directory", "staged_directory"]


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
            try:
                fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
            except OSError as error:
                raise _naming(error, target, target) from None
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
        os.replace(temp, target)
    except BaseException as error:
        if temp is not None:
            Path(temp).unlink(missing_ok=True)
            if isinstance(error, OSError):
                raise _naming(error, Path(temp), target) from None
        raise
    return target


def write_npz(path: str | os.PathLike[str], **arrays: object) -> Path:
    """Write ``arrays`` as a compressed NPZ archive to ``path`` atomically: what
    ``numpy.savez_compressed`` writes (one ``NAME.npy`` member per array, deflated; ``numpy.load``
    reads it), at zlib's fastest level: half the time of numpy's default level for a run's
    histories at 1.7 times the size (a learner's float tables hardly compress at any level).

    Ctrl-C is held back while the archive is built and dropped: a ``KeyboardInterrupt`` raised inside
    a finalizer (``ZipFile.__del__``) is printed as "Exception ignored" with a traceback and then
    lost, so the program would go on as if nothing had been pressed. Held back, it is raised after
    the archive is built, before anything is on disk.

    Raises:
        ValueError: an array of Python objects (an archive holds numbers only).
    """
    with deferred_interrupt():
        payload = _npz_bytes(arrays)  # the archive's finalizer runs as this returns
    return atomic_write(path, payload)


def _npz_bytes(arrays: dict[str, object]) -> bytes:
    import io
    import zipfile

    import numpy as np

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for name, value in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return buffer.getvalue()


def _naming(error: OSError, staged: Path, target: Path) -> OSError:
    """``error`` as the user sees it: a path under the hidden ``staged`` name becomes the one under
    ``target``, and an error that names no path names ``target`` (same class and errno)."""
    def user_path(name) -> str | None:
        if name is None:
            return None
        text = os.fspath(name)
        if text == str(staged) or text.startswith(str(staged) + os.sep):
            return str(target) + text[len(str(staged)):]
        if Path(text).name.startswith(f".{target.name}.") and \
                os.path.abspath(Path(text).parent) == os.path.abspath(target.parent):  # mkstemp's names are absolute
            return str(target)  # a staged name mkstemp/mkdtemp made up
        return text

    filename = user_path(error.filename) or str(target)
    renamed = type(error)(error.errno, error.strerror or str(error), filename)
    renamed.__traceback__ = error.__traceback__
    return renamed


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
        force: replace an existing non-empty folder ``path`` as a whole (never merge into it,
            never replace a file).

    Raises:
        OutputExistsError: ``path`` is a file, or a non-empty folder and ``force`` is false
            (checked before the block runs); or, without ``force``, another process put
            something at ``path`` while the block ran (that is kept, this output dropped).
        OSError: the folder cannot be made; the error names ``path`` (or the file under it),
            never the hidden staging name.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        what = "non-empty file" if target.is_file() and target.stat().st_size else "file"
        raise OutputExistsError(f"{target} already exists (a {what}); choose another output: a folder is written "
                                "here, and --force replaces a folder, never a file")
    occupied = target.exists() and any(target.iterdir())
    if occupied and not force:
        raise OutputExistsError(f"{target} already exists (a non-empty folder); choose another output or pass "
                                "--force to replace it whole")
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    stage: Path | None = None
    try:
        # held back until the name is known, so that a Ctrl-C as the folder appears cannot leave it behind
        with deferred_interrupt():
            try:
                stage = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.", suffix=".partial"))
            except OSError as error:
                raise _naming(error, target, target) from None
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes it private; give it a plain mkdir's mode
        try:
            yield stage
        except OSError as error:
            if error.filename is None:
                raise
            raise _naming(error, stage, target) from None
        _replace(stage, target, force=force)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise


def _replace(stage: Path, target: Path, *, force: bool) -> None:
    """Rename ``stage`` to ``target``: onto a name that does not exist or an empty folder in one
    ``rename``, which fails, atomically, if another process put something there meanwhile (that
    is never replaced). With ``force``, an existing folder is put aside first and removed after."""
    if not (force and target.is_dir() and any(target.iterdir())):
        try:
            os.rename(stage, target)  # onto nothing or an empty folder; fails on anything else
        except OSError as error:
            if target.exists():
                raise OutputExistsError(
                    f"{target} appeared while this output was being made (another process wrote it); "
                    "it is left as it is and nothing was written") from None
            raise _naming(error, stage, target) from None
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
    shutil.rmtree(old, ignore_errors=True)
