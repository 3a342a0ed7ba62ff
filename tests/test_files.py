"""Atomic writes: all or nothing, with the permissions a plain write would give."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from tlkit.files import atomic_write, ensure_directory, staged_directory


def test_atomic_write_writes_text_and_bytes(tmp_path):
    atomic_write(tmp_path / "a.txt", "héllo\n")
    atomic_write(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "héllo\n"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_atomic_write_respects_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write(tmp_path / "report.md", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_atomic_write_replaces_an_existing_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "fsa.json"
    target.write_text("old")
    atomic_write(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fsa.json"]


def test_a_failed_write_leaves_nothing_behind(tmp_path):
    with pytest.raises(TypeError):
        atomic_write(tmp_path / "x.txt", 42)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_missing_folder_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        atomic_write(tmp_path / "missing" / "x.txt", "x")


def test_ensure_directory_creates_parents_and_refuses_a_file(tmp_path):
    assert ensure_directory(tmp_path / "a" / "b").is_dir()
    (tmp_path / "f").write_text("")
    with pytest.raises(FileExistsError):
        ensure_directory(tmp_path / "f")


def test_ctrl_c_between_the_two_renames_puts_the_old_folder_back(tmp_path, monkeypatch):
    target = tmp_path / "run"
    target.mkdir()
    (target / "old.txt").write_text("old")
    real_rename, calls = os.rename, []

    def rename(source, destination):
        calls.append((Path(source).name, Path(destination).name))
        if len(calls) == 2:  # the old folder is aside, the new one not yet in place
            raise KeyboardInterrupt
        real_rename(source, destination)

    with pytest.raises(KeyboardInterrupt):
        with staged_directory(target, force=True) as stage:
            (stage / "new.txt").write_text("new")
            monkeypatch.setattr(os, "rename", rename)
    monkeypatch.undo()
    assert [p.name for p in target.iterdir()] == ["old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no stage, nothing put aside
    assert calls[2][1] == "run"  # the third rename put the old folder back


def test_write_npz_writes_an_archive_that_loads(tmp_path):
    import numpy as np

    from tlkit.files import write_npz

    path = write_npz(tmp_path / "a.npz", x=np.arange(3), y=np.eye(2))
    with np.load(path) as data:
        assert data["x"].tolist() == [0, 1, 2] and data["y"].tolist() == [[1.0, 0.0], [0.0, 1.0]]
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]


def test_write_npz_deflates_each_array_as_numpys_savez_compressed_does(tmp_path):
    import io
    import zipfile

    import numpy as np

    from tlkit.files import write_npz

    arrays = {"steps": np.repeat(np.arange(50), 200), "rewards": np.full((20, 300), -0.05)}
    path = write_npz(tmp_path / "a.npz", **arrays)
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
    assert [i.filename for i in infos] == ["steps.npy", "rewards.npy"]
    assert all(i.compress_type == zipfile.ZIP_DEFLATED and i.compress_size < i.file_size / 10 for i in infos)
    reference = io.BytesIO()
    np.savez_compressed(reference, **arrays)
    with np.load(path) as ours, np.load(io.BytesIO(reference.getvalue())) as numpys:
        assert sorted(ours.files) == sorted(numpys.files)
        assert all(ours[k].dtype == numpys[k].dtype and np.array_equal(ours[k], numpys[k]) for k in numpys.files)


def test_write_npz_refuses_an_array_of_objects_and_writes_nothing(tmp_path):
    import numpy as np

    from tlkit.files import write_npz

    with pytest.raises(ValueError, match="[Oo]bject arrays cannot be saved"):
        write_npz(tmp_path / "a.npz", x=np.arange(3), y=np.array([{"a": 1}], dtype=object))
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_in_the_archives_finalizer_is_raised_not_dropped(tmp_path, monkeypatch):
    # a KeyboardInterrupt raised inside ZipFile.__del__ is printed ("Exception ignored") and dropped by Python;
    # write_npz holds Ctrl-C back while it builds (and drops) the archive, and raises it after: nothing written
    import os
    import signal
    import sys
    import zipfile

    import numpy as np

    from tlkit.files import write_npz

    ignored: list[object] = []
    monkeypatch.setattr(sys, "unraisablehook", ignored.append)
    finalize = zipfile.ZipFile.__del__

    def pressed_while_finalized(self):
        os.kill(os.getpid(), signal.SIGINT)
        finalize(self)

    monkeypatch.setattr(zipfile.ZipFile, "__del__", pressed_while_finalized)
    with pytest.raises(KeyboardInterrupt):
        write_npz(tmp_path / "a.npz", x=np.arange(3))
    assert ignored == [] and list(tmp_path.iterdir()) == []
